"""What a results folder holds, read without changing it (``rubmap status | verify``), and the way
back into a damaged one (``rubmap repair``)."""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

from .identity import identity_mismatch, utc_now
from .ledger import (
    MANIFEST_FORMAT,
    DamagedFolder,
    Ledger,
    check_entry,
    new_manifest,
    read_ledger,
    read_manifest,
    status_counts,
    survey,
    version_of,
)
from .lock import FolderLock, describe_holder, lock_holder
from .names import LEDGER, MANIFEST
from .rebuild import Rebuild, plan_rebuild, write_rebuilt
from .safedir import Dir, FolderError, check_output_path


def repair_folder(path, header: tuple[str, dict] | None = None, log=None) -> Rebuild:
    """``rubmap repair``: rebuild a damaged folder's list of parts (and, given the config's
    ``(kind, header)``, its manifest) from what can be proven, holding the folder's lock.

    Raises
    ------
    FolderError
        If the folder is held by a run, holds files that are not the engine's, or its manifest
        is damaged and no config was given to rebuild it from.
    """
    log = log or (lambda line: print(line, file=sys.stderr))
    path = check_output_path(path, "repair")
    if not path.is_dir():
        raise FolderError(f"{path}: no such folder")
    with Dir.open(path) as folder:
        lock = FolderLock(folder, "repair", log)
        lock.acquire()
        try:
            return _repair(folder, header)
        finally:
            lock.release()


def _repair(folder: Dir, header) -> Rebuild:
    try:
        manifest, damage = read_manifest(folder), None
    except DamagedFolder as exc:
        manifest, damage = None, str(exc)
    fresh = None
    if header is not None:
        kind, fields = header
        fresh = new_manifest(kind, fields)
        if manifest is not None:
            for key in ("kind", "fingerprint", "config_sha256"):
                if manifest.get(key) != fresh.get(key):
                    raise FolderError(f"{folder.path / MANIFEST}: its {key} {manifest.get(key)!r} is not the config's "
                                      f"{fresh.get(key)!r}: give the config this folder was run with")
            fresh = None
    if manifest is None and fresh is None:
        why = damage or f"{folder.path / MANIFEST} is missing"
        raise DamagedFolder(f"{why}: give the config it was run with (`rubmap repair {folder.path} --config "
                            f"CONFIG`) to write the manifest anew; the parts are proved against it")
    owner = manifest or fresh
    if owner.get("format") != MANIFEST_FORMAT:
        raise FolderError(f"{folder.path} holds results of rubmap {version_of(owner)}, written before output "
                          f"folders listed their parts: this engine cannot repair it")
    # A manifest written anew vouches for no part: every one, listed or not, proves itself against it
    # (its config, and the engine that computed it), or is left alone.
    ledger = read_ledger(folder) if fresh is None else Ledger({}, 0, present=False)
    found = survey(folder, ledger.entries)
    plan = plan_rebuild(folder, owner, ledger, found)
    plan.foreign = found.foreign
    if fresh is not None:
        if not plan.proved and not plan.kept:
            first = f" ({plan.refused[0][0]} {plan.refused[0][1]}{', ...' if len(plan.refused) > 1 else ''})" \
                if plan.refused else ""
            raise FolderError(f"{folder.path}: no part proves itself a part of this config's `{fresh['kind']}` run"
                              f"{first}: give the config it was run with, and run this engine's repair on parts this "
                              f"engine computed; nothing was changed")
        _finished_if_whole(fresh, plan)
        folder.replace(json.dumps(fresh, indent=2).encode(), MANIFEST)
        plan.manifest_rebuilt = True
    write_rebuilt(folder, plan)
    return plan


def _finished_if_whole(manifest: dict, plan: Rebuild) -> None:
    """A manifest written anew whose parts hold every case of the run: finished, as the run that wrote
    them had recorded (its status counts summed from the parts' own, the time the repair's), so that
    ``status`` calls the folder complete and a rerun has nothing to do."""
    parts = [e for e in (*plan.kept.values(), *plan.proved.values()) if _counts_as_case_file(e["file"])]
    if manifest.get("n_cases") and sum(e["rows"] for e in parts) == manifest["n_cases"]:
        now = utc_now()
        manifest.update(status_counts=status_counts(parts), finished_utc=now, repaired_utc=now)


# --------------------------------------------------------------------------- status and verify


@dataclass
class FolderReport:
    path: Path
    manifest: dict
    entries: dict
    problems: list[str]  # corrupt, missing or foreign files
    holder: dict | None
    verified: bool
    damage: list[str] = field(default_factory=list)  # the manifest's or the list's own
    readable: list[str] = field(default_factory=list)  # what pandas.read_parquet(path) reads
    links: dict[str, str] = field(default_factory=dict)  # those of them that are links, and what they are
    engine_problem: str | None = None  # another engine wrote it: among ``problems``, but no file is at fault

    @property
    def n_rows(self) -> int:
        return sum(e["rows"] for e in self.entries.values() if _counts_as_case_file(e["file"]))

    @property
    def n_expected(self) -> int | None:
        n = self.manifest.get("n_cases")
        return int(n) if isinstance(n, int) and n else None

    @property
    def damaged(self) -> bool:
        return bool(self.damage)

    @property
    def whole(self) -> bool:
        """Every case is there, the run finished, and no run holds the folder."""
        n = self.n_expected
        return (not self.damaged and n is not None and self.n_rows == n and "finished_utc" in self.manifest
                and self.holder is None)

    @property
    def case_files(self) -> list[Path]:
        """The listed parts that hold cases, as paths: what a reader of the map's rows reads, and
        nothing else in the folder (an unlisted or foreign file is not this run's).  In the order of
        their names, as pandas reads a folder (the list's order is the order they were finished in)."""
        return sorted(self.path / e["file"] for e in self.entries.values() if _counts_as_case_file(e["file"]))

    def read_cases(self, columns=None):
        """The map's rows as pandas reads them, from the listed parts alone (``case_files``): one
        DataFrame (of ``columns`` only, where given), its labels categorical as in each part."""
        import pyarrow.dataset as ds

        return ds.dataset([str(f) for f in self.case_files], format="parquet").to_table(columns=columns).to_pandas()

    @property
    def platforms(self) -> dict[str, int]:
        """The numeric platforms the listed parts were computed on (``identity.numeric_platform``'s
        label), and how many parts each: "not recorded" for a part written before parts said it."""
        counts: dict[str, int] = {}
        for entry in self.entries.values():
            if _counts_as_case_file(entry["file"]):
                label = (entry.get("platform") or {}).get("label", "not recorded")
                counts[label] = counts.get(label, 0) + 1
        return counts

    def damage_text(self) -> str:
        """The folder's damage and the way back (``repair``, with ``--config`` where the manifest is
        lost), in one line; "" where it is not damaged."""
        if not self.damaged:
            return ""
        way = (f"`rubmap repair {self.path}` rebuilds the list from the parts that prove themselves" if self.manifest
               else f"`rubmap repair {self.path} --config CONFIG` (the config it was run with) writes the manifest "
                    f"anew and rebuilds the list from the parts that prove themselves")
        return f"damaged: {'; '.join(self.damage)}. {way}"

    @property
    def complete(self) -> bool:
        """Whole, and nothing wrong with any file."""
        return self.whole and not self.problems

    def lines(self) -> list[str]:
        m = self.manifest
        engine = m.get("engine") if isinstance(m.get("engine"), dict) else {}
        out = [f"{self.path}: {m.get('kind')} {m.get('name')!r} from {m.get('config_path')} "
               f"(config {m.get('fingerprint')}, engine {engine.get('version')} / {engine.get('fingerprint')})"
               if m else f"{self.path}: a folder with this engine's bookkeeping, its manifest "
                         f"{'missing' if any(d == f'{MANIFEST} is missing' for d in self.damage) else 'unreadable'}"]
        n = self.n_expected
        files = len(self.case_files)
        if self.holder:
            out.append(f"running: held by {describe_holder(self.holder)}")
        if self.damaged:
            out.append(self.damage_text())
        elif n is None:
            state = "finished" if "finished_utc" in m else "unfinished"
            out.append(f"{state}: {self.n_rows} cases in {files} files")
        elif self.whole:
            out.append(f"complete: {self.n_rows} of {n} cases in {files} files, finished {m['finished_utc']}")
        else:
            out.append(f"partial: {self.n_rows} of {n} cases in {files} whole files. Rerun the same command to "
                       f"finish")
        out.append(self._pandas_line())
        if self.platforms:
            out.append(platform_line(self.platforms))
        if self.verified:
            bad = len(self.problems)
            out.append(f"checksums: {len(self.entries)} files verified, {bad} problem(s)")
        else:
            out.append(f"checksums: not checked (`rubmap verify {self.path}` hashes every listed file)")
        out += [f"problem: {p}" for p in self.problems]
        return out

    def _pandas_line(self) -> str:
        whole = {e["file"] for e in self.entries.values()}
        odd = [name for name in self.readable if name not in whole or name in self.links]
        text = f"pandas.read_parquet({str(self.path)!r}) reads {len(self.readable)} file(s) here"
        if not self.readable:
            return text + ": no rows"
        if not odd:
            return text + f", all whole listed parts ({self.n_rows} cases)"
        first = odd[0] + (f", {self.links[odd[0]]}, which pandas follows" if odd[0] in self.links else "")
        return (text + f", of which {len(odd)} not whole listed part(s) ({first}{', ...' if len(odd) > 1 else ''}):"
                       f" it may fail or mix in rows that are not this run's; repair or rerun first")


def platform_line(platforms: dict[str, int]) -> str:
    """Where a folder's parts were computed (label -> parts), in one line: the engine computes the same
    bits on each (``engine.model.same_math``), and the record lets a reader check it."""
    listed = "; ".join(f"{label} ({n} file{'s' if n != 1 else ''})" for label, n in platforms.items())
    if len(platforms) == 1:
        return f"computed on: {listed}"
    return (f"computed on {len(platforms)} numeric platforms: {listed} (the engine computes the same bits on each: "
            f"docs/reliability.md)")


def _counts_as_case_file(name: str) -> bool:
    return name.rsplit("/", 1)[-1].startswith("part-")


def _pandas_reads(folder: Dir) -> tuple[list[str], dict[str, str]]:
    """The files ``pandas.read_parquet`` reads in a folder, and those of them that are links (name ->
    what the link is): pyarrow's dataset discovery takes every file, in any sub-folder, whose name
    does not start with ``_`` or ``.``, and follows a link to read what it points at.  This engine
    follows none: a link is named, not read."""
    found, links = [], {}

    def walk(where: Dir, prefix: str):
        for name, kind in where.entries():
            if name.startswith(("_", ".")):
                continue
            if kind == "folder":
                with where.sub(name) as sub:
                    walk(sub, f"{prefix}{name}/")
            elif kind in ("file", "symbolic link"):
                found.append(prefix + name)
                if kind == "symbolic link":
                    links[prefix + name] = where.describe(name)

    try:
        walk(folder, "")
    except (OSError, FolderError):
        pass
    return found, links


def read_map(folder, columns=None):
    """A results folder's rows as every command reads them: its listed parts alone, as ``rubmap status``
    counts them (an unlisted or foreign file in the folder is not its run's), as one DataFrame.

    Raises
    ------
    FolderError
        If ``folder`` is not a folder the engine wrote.
    """
    return inspect_folder(folder, verify=False).read_cases(columns)


def inspect_folder(folder, verify: bool = True) -> FolderReport:
    """What a results folder holds, without changing it: ``rubmap status | verify``.

    A folder the engine wrote whose manifest or list is damaged is reported (``damaged``), not
    refused.

    Raises
    ------
    FolderError
        If ``folder`` is not a folder the engine wrote (neither manifest nor list there).
    """
    path = Path(folder)
    if not path.is_dir():
        raise FolderError(f"{path}: no such folder")
    with Dir.open(path.resolve()) as opened:
        return _inspect(opened, path, verify)


def _inspect(opened: Dir, path: Path, verify: bool) -> FolderReport:
    damage = []
    kinds = {name: opened.kind(name) for name in (MANIFEST, LEDGER)}
    if "file" not in kinds.values():
        raise FolderError(f"{path}: no {MANIFEST}, so not a folder this engine wrote")
    for name, kind in kinds.items():
        if kind not in (None, "file"):
            damage.append(f"{name} is {opened.describe(name)}, not a file this engine wrote: it is not followed")
    manifest = {}
    if kinds[MANIFEST] == "file":
        try:
            manifest = read_manifest(opened) or {}
        except DamagedFolder as exc:
            damage.append(f"{MANIFEST}: {str(exc).split(': ', 1)[-1]}")
    elif kinds[MANIFEST] is None:
        damage.append(f"{MANIFEST} is missing")
    ledger = read_ledger(opened) if kinds[LEDGER] == "file" else Ledger({}, 0, present=False)
    found = survey(opened, ledger.entries)
    if found.unlisted and kinds[LEDGER] == "file":  # a run may have listed and renamed a part since
        ledger = read_ledger(opened)
        found.unlisted = [name for name in found.unlisted if name not in ledger.entries]
    damage += [f"{LEDGER}: {d}" for d in ledger.corrupt]
    if found.unlisted:
        damage.append(f"{LEDGER} does not list {len(found.unlisted)} data file(s) of the engine's names "
                      f"({found.unlisted[0]}{', ...' if len(found.unlisted) > 1 else ''})")
    problems, whole = [], {}
    for name, entry in ledger.entries.items():
        problem = check_entry(opened, entry, verify)
        if problem:
            problems.append(f"{name}: {problem}")
        else:
            whole[name] = entry
    problems += [f"{name}: not this engine's output ({why})" for name, why in found.foreign]
    reason = identity_mismatch(manifest.get("engine")) if manifest else None
    engine_problem = f"written by {reason}: a rerun here refuses to resume" if reason else None
    if engine_problem:
        problems.append(engine_problem)
    readable, links = _pandas_reads(opened)
    return FolderReport(path, manifest, whole, problems, lock_holder(opened), verify, damage, readable, links,
                        engine_problem)
