"""Rebuilding a damaged folder's list of parts from the parts that prove themselves
(``rubmap repair``, ``--force``), and the refusals that name what is wrong."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from .ledger import Ledger, Survey, check_entry
from .names import LEDGER
from .parts import prove_part
from .safedir import Dir, FolderError


@dataclass
class Rebuild:
    """A list rebuilt from what is there, before it is written: the old list's entries whose files
    still stand, the unlisted data files that prove themselves, and those that do not."""

    path: Path
    kept: dict
    proved: dict
    refused: list  # (name, why): data files that do not prove themselves, left alone
    dropped: list  # names the old list had whose files are gone
    manifest_rebuilt: bool = False
    foreign: list = field(default_factory=list)  # (name, why): other entries, left alone

    @property
    def left(self) -> list:
        """What the user must still move away before a run can use the folder."""
        return [*self.foreign, *self.refused]

    def summary(self) -> str:
        n = len(self.kept)
        text = (f"rebuilt the list of {self.path}: {n} entr{'y' if n == 1 else 'ies'} kept, "
                f"{len(self.proved)} part(s) listed again from their own metadata")
        if self.dropped:
            text += f", {len(self.dropped)} entr{'y' if len(self.dropped) == 1 else 'ies'} of missing files dropped"
        if self.manifest_rebuilt:
            text += ", the manifest written anew from the config"
        if self.left:
            name, why = self.left[0]
            text += (f"; {len(self.left)} file(s) left alone, not provably this engine's ({name}: {why}): move "
                     f"them away before rerunning")
        return text


def plan_rebuild(folder: Dir, manifest: dict, ledger: Ledger, found: Survey) -> Rebuild:
    """Prove every unlisted data file against ``manifest`` (``prove_part``); nothing is written."""
    kept, dropped = {}, []
    for name, entry in ledger.entries.items():
        if check_entry(folder, entry, verify=False) == "missing":
            dropped.append(name)
        else:
            kept[name] = entry
    proved, refused = {}, []
    for name in found.unlisted:
        entry, why = prove_part(folder, name, manifest)
        if entry is None:
            refused.append((name, why))
        else:
            proved[name] = entry
    return Rebuild(folder.path, kept, proved, refused, dropped)


def write_rebuilt(folder: Dir, plan: Rebuild) -> None:
    lines = [json.dumps(e, separators=(",", ":")) + "\n" for e in (*plan.kept.values(), *plan.proved.values())]
    folder.replace("".join(lines).encode(), LEDGER)


def refuse_foreign(path: Path, foreign: list) -> None:
    """``FolderError`` naming the first of ``foreign`` ((name, what it is, or why it does not prove
    itself)), if there is any."""
    if not foreign:
        return
    name, why = foreign[0]
    raise FolderError(
        f"{path} holds {name!r}, which is not this engine's output ({why}; "
        f"{len(foreign)} such file(s)). Refusing to use a folder that "
        f"holds other files, even with --force: move them away, or give another --out")


def damage_message(path: Path, ledger: Ledger, found: Survey, no_manifest: bool, problem) -> str:
    damage = "; ".join(ledger.damage) or ("it is missing" if not ledger.present else "it is empty"
                                          if not ledger.whole else "it does not name them")
    text = f"{path / LEDGER}, the list of this folder's parts, is damaged ({damage})"
    if found.unlisted:
        more = ", ..." if len(found.unlisted) > 1 else ""
        text += f": {len(found.unlisted)} part(s) there are not in it ({found.unlisted[0]!r}{more})"
    if no_manifest:
        return (text + f", and {problem or 'the manifest is missing'}. `rubmap repair {path} --config CONFIG` "
                       f"rebuilds both from the config and the parts that prove themselves")
    return (text + f". `rubmap repair {path}` rebuilds the list from the parts that prove themselves (their own "
                   f"metadata names this folder's config and engine) and keeps them; --force rebuilds it and then "
                   f"starts over")
