"""A folder's manifest and its list of parts, as read, and what else the folder holds."""
from __future__ import annotations

import json
import stat
from dataclasses import dataclass, field

from .identity import engine_identity, utc_now
from .names import BOOKKEEPING, DATA_DIRS, FIGURES, LEDGER, MANIFEST, TEMP_PATTERN, is_data_name, located
from .safedir import Dir, FolderError

MANIFEST_FORMAT = 2
#: A manifest holds one bounded config text; one larger than this is not the engine's.
MANIFEST_MAX_BYTES = 16 << 20


class DamagedFolder(FolderError):
    """The engine's own folder, damaged: its manifest or its list of parts cannot be read whole."""


def new_manifest(kind: str, header: dict) -> dict:
    """The manifest of a run of command ``kind`` that starts now: its ``header`` (the config and
    the counts, ``engine.io.parquet.header``) and this engine."""
    return {"format": MANIFEST_FORMAT, "kind": kind, **header, "engine": engine_identity(), "started_utc": utc_now()}


def read_manifest(folder) -> dict | None:
    """The manifest of ``folder`` (a path or a ``Dir``); None if there is none.

    Raises
    ------
    DamagedFolder
        If it is cut short, not JSON or not a manifest.
    FolderError
        If it is not a regular file (a link is never followed).
    """
    if not isinstance(folder, Dir):
        with Dir.open(folder) as opened:
            return read_manifest(opened)
    path = folder.path / MANIFEST
    try:
        raw = folder.read(MANIFEST, MANIFEST_MAX_BYTES)
    except OSError as exc:
        raise FolderError(f"{path}: unreadable ({exc.strerror or exc})") from None
    if raw is None:
        return None
    try:
        manifest = json.loads(raw)
    except ValueError as exc:
        raise DamagedFolder(f"{path}: truncated or not JSON ({exc}); the folder's owner cannot be told") from None
    if not isinstance(manifest, dict):
        raise DamagedFolder(f"{path}: not a manifest (a JSON object was expected)")
    return manifest


@dataclass
class Ledger:
    """The list of parts as read: its entries (name -> newest entry), the byte length of its whole
    lines, its corrupt lines, and how many bytes its last line has without a line end."""

    entries: dict
    whole: int
    corrupt: list = field(default_factory=list)  # "line 3 is corrupt (...)"
    cut_bytes: int = 0  # a kill during an append leaves a cut last line, and so does damage
    present: bool = True

    @property
    def cut(self) -> bool:
        return self.cut_bytes > 0

    @property
    def damage(self) -> list:
        """What is wrong with it, for a message."""
        cut = [f"its last line is cut short ({self.cut_bytes} bytes with no line end)"] if self.cut else []
        return cut + self.corrupt


_ENTRY_FIELDS = {"unit": int, "rows": int, "bytes": int, "sha256": str}


def read_ledger(folder: Dir) -> Ledger:
    """The committed files of ``folder`` and what is wrong with the list.  A corrupt line is no
    entry; a last line cut short (by a kill between the append and the rename, or by damage)
    is none either.  Neither raises: the caller says what it means for the folder."""
    try:
        raw = folder.read(LEDGER)
    except OSError as exc:
        raise FolderError(f"{folder.path / LEDGER}: unreadable ({exc.strerror or exc})") from None
    if raw is None:
        return Ledger({}, 0, present=False)
    whole = raw[: raw.rfind(b"\n") + 1]
    corrupt = []
    entries: dict[str, dict] = {}
    for number, line in enumerate(whole.splitlines(), 1):
        try:
            entry = json.loads(line)
            name = entry["file"]
            if not isinstance(name, str) or not is_data_name(name):
                raise ValueError(f"not a data file name: {name!r}")
            for key, kind in _ENTRY_FIELDS.items():
                if not isinstance(entry.get(key), kind) or isinstance(entry.get(key), bool):
                    raise ValueError(f"no {key}")
        except (ValueError, KeyError, TypeError) as exc:
            corrupt.append(f"line {number} is corrupt ({exc})")
            continue
        entries[name] = entry
    return Ledger(entries, len(whole), corrupt, len(raw) - len(whole))


@dataclass
class Survey:
    """What a folder holds besides its listed files: files it must refuse (``foreign``, with why),
    and data files of the engine's own names that its list does not name (``unlisted``)."""

    foreign: list  # (name, why)
    unlisted: list  # names


def survey(folder: Dir, entries: dict) -> Survey:
    """Every entry of ``folder`` that is neither its bookkeeping (as a regular file), a listed data
    file, an engine temporary file nor ``_figures/`` (as a real folder)."""
    listed = set(entries)
    foreign, unlisted = [], []
    for name, kind in folder.entries():
        if name in BOOKKEEPING:
            if kind != "file":
                foreign.append((name, folder.describe(name)))
            continue
        if TEMP_PATTERN.fullmatch(name) and kind == "file":
            continue
        if name == FIGURES and kind == "folder":
            continue
        if name in DATA_DIRS and kind == "folder":
            with folder.sub(name) as sub:
                for sub_name, sub_kind in sub.entries():
                    full = f"{name}/{sub_name}"
                    if TEMP_PATTERN.fullmatch(sub_name) and sub_kind == "file":
                        continue
                    _sort_entry(full, sub_kind, listed, foreign, unlisted, sub, sub_name)
            continue
        _sort_entry(name, kind, listed, foreign, unlisted, folder, name)
    return Survey(foreign, unlisted)


def _sort_entry(full, kind, listed, foreign, unlisted, folder: Dir, name):
    if kind != "file":
        foreign.append((full, folder.describe(name)))
    elif full in listed:
        pass
    elif is_data_name(full):
        unlisted.append(full)
    else:
        foreign.append((full, "a file of another name than the engine's"))


def status_counts(entries) -> dict[str, int]:
    """How many cases of the listed ``entries`` ended with each status, from the entries alone (no
    data file is read)."""
    counts: dict[str, int] = {}
    for entry in entries:
        for name, n in entry.get("status_counts", {}).items():
            counts[name] = counts.get(name, 0) + n
    return counts


def check_entry(folder: Dir, entry: dict, verify: bool = True) -> str | None:
    """What is wrong with a listed file (missing, not a file, other size, other checksum), or None."""
    with located(folder, entry["file"]) as (where, base):
        st = where.lstat(base) if where is not None else None
        if st is None:
            return "missing"
        if not stat.S_ISREG(st.st_mode):
            return f"{where.describe(base)}, not the file listed"
        if st.st_size != entry.get("bytes"):
            return f"{st.st_size} bytes where its entry says {entry.get('bytes')}"
        if verify and where.sha256(base) != entry.get("sha256"):
            return "its SHA-256 differs from its entry: corrupted since it was written"
        return None


def version_of(manifest: dict) -> str:
    engine = manifest.get("engine")
    return (engine.get("version") if isinstance(engine, dict) else None) or manifest.get("engine_version", "< 0.2")
