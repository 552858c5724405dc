"""Output folders the engine owns: resolved on the client, locked, listed with checksums.

A run's folder holds only what the engine wrote::

    _manifest.json    who owns the folder: the command (``kind``), the config (text, its
                      SHA-256 and fingerprint), the engine (version, source fingerprint,
                      schema), counts
    _parts.jsonl      the manifest's list of committed files, one JSON line each: name, unit
                      (block, chain or round), rows, bytes, SHA-256; appended before the file
                      is renamed into place, so every data file present is listed
    _lock             while a run holds the folder: its host, PID, command and start
    part-00000.parquet ...
    _figures/         figures (``rubmap plot``)

The rules, each tested (``tests/test_folder.py``, ``tests/test_damage.py``):

* The path is resolved to an absolute one on the client, before any work is sent out, and
  every data file is written by the process that holds the lock (on a cluster the workers
  return Arrow tables), so no file lands where the user did not ask.
* The folder is opened once, and every file in it is reached through that descriptor with
  ``O_NOFOLLOW`` (``engine.io.safedir``): a bookkeeping file, a part or ``_figures`` that is a symbolic link (or
  anything but a regular file or folder) is refused and named, never followed, so whoever
  can write into a results folder cannot make a run write, truncate or delete elsewhere.
* A folder holding anything else (a file not in the list, another tool's ``part-*``) is
  refused, with the name of one such file; ``--force`` cannot override that.
* A damaged list (a corrupt line, a cut last line, emptied) is named as the cause; each part
  carries its engine, config and unit in its own metadata, so ``repair`` (or ``--force``)
  rebuilds the list from the parts that prove themselves and leaves any other file alone
  (``status``, ``verify`` and ``repair`` are ``engine.io.report``'s).
* A folder of another command, config or engine is refused; ``--force`` then removes only
  the files its list names, the list and the manifest, and starts over.
* Temporary files of killed writes (``.<name>.<16 hex>.tmp``) are removed, in the data
  folders alone; no other file is ever deleted.
* A listed file whose size or checksum differs from its entry is the engine's own and is
  recomputed; ``verify`` reports it.
* Files are created with mode 0666 less the umask, as any other program's are.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import functools
import hashlib
import json
import os
import re
import socket
import stat
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from .safedir import Dir, FolderError, check_output_path, temp_name

MANIFEST = "_manifest.json"
LEDGER = "_parts.jsonl"
LOCK = "_lock"
FIGURES = "_figures"
BOOKKEEPING = (MANIFEST, LEDGER, LOCK)
#: Sub-folders that hold data files of some kind of run (the boundary search's cases).
DATA_DIRS = ("_cases",)
_OWN_NAME = r"(?:part-\d{5,}\.parquet|crossings\.parquet|_manifest\.json)"
TEMP_PATTERN = re.compile(rf"\.{_OWN_NAME}\.[0-9a-f]{{16}}\.tmp")
_UNIT_IN_NAME = re.compile(r"part-(\d{5,})\.parquet")
#: The key of a part's own metadata (JSON): its command, unit, config and engine.
METADATA_KEY = b"rubmap"
MANIFEST_FORMAT = 2
#: A manifest holds one bounded config text; one larger than this is not the engine's.
MANIFEST_MAX_BYTES = 16 << 20


class DamagedFolder(FolderError):
    """The engine's own folder, damaged: its manifest or its list of parts cannot be read whole."""


def utc_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


# --------------------------------------------------------------------------- who wrote it


@functools.cache
def engine_identity() -> dict:
    """The engine a result comes from: version, source fingerprint and output schema.

    ``fingerprint`` hashes every source file that decides a row (kernels, parameter
    resolution, config, grid and ids, the Parquet writer, the run loops) and the Numba and
    NumPy versions that compile and run them; ``schema`` hashes the columns and types.
    """
    import numba
    import numpy

    from .. import __version__
    from .._jit import plugin_fingerprint, source_fingerprint
    from .parquet import RESULT_SOURCES, schema_fingerprint

    digest = hashlib.sha256(source_fingerprint(RESULT_SOURCES).encode())
    digest.update(plugin_fingerprint().encode())  # a plugin stator's source is the engine's too
    digest.update(f"numba {numba.__version__} numpy {numpy.__version__}".encode())
    return {"version": __version__, "fingerprint": digest.hexdigest()[:16], "schema": schema_fingerprint()}


@functools.cache
def software() -> dict:
    """The versions a run's results depend on, and the engine's git commit where its source is a
    checkout (``git_dirty``: with uncommitted changes): what a reader needs to reproduce it."""
    import importlib.metadata
    import platform
    import subprocess

    versions = {"python": platform.python_version()}
    for package in ("rubmap", "numba", "numpy", "pandas", "pyarrow", "dask", "distributed"):
        try:
            versions[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            versions[package] = None
    source = Path(__file__).resolve().parents[2]
    commit = dirty = None
    try:
        found = subprocess.run(["git", "-C", str(source), "rev-parse", "HEAD"], capture_output=True, text=True,
                               timeout=10, check=False)
        if found.returncode == 0:
            commit = found.stdout.strip()
            status = subprocess.run(["git", "-C", str(source), "status", "--porcelain", "--untracked-files=no"],
                                    capture_output=True, text=True, timeout=10, check=False)
            dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):  # no git on this machine
        pass
    return {**versions, "git_commit": commit, "git_dirty": dirty}


def this_run(**fields) -> dict:
    """One run's record in a manifest's ``runs``: when it started, where, by which command line,
    and ``fields`` (its workers or scheduler)."""
    argv = ["rubmap", *sys.argv[1:]] if sys.argv and sys.argv[0].endswith(("rubmap", "__main__.py")) else sys.argv
    return {"started_utc": utc_now(), "host": socket.gethostname(), "pid": os.getpid(), "command_line": argv,
            **fields, "software": software()}


def new_manifest(kind: str, header: dict) -> dict:
    """The manifest of a run of command ``kind`` that starts now: its ``header`` (the config and
    the counts, ``engine.io.parquet.header``) and this engine."""
    return {"format": MANIFEST_FORMAT, "kind": kind, **header, "engine": engine_identity(), "started_utc": utc_now()}


def identity_mismatch(recorded: dict | None, current: dict | None = None) -> str | None:
    """Why results recorded as ``recorded`` are another engine's; None if they are this one's."""
    current = current or engine_identity()
    recorded = recorded if isinstance(recorded, dict) else {}
    for key, what in (("version", "version"), ("fingerprint", "source fingerprint"), ("schema", "output schema")):
        if recorded.get(key) != current[key]:
            return f"another engine ({what} {recorded.get(key)} there, {current[key]} here)"
    return None


def table_bytes(table) -> bytes:
    """A table as the bytes of a Parquet file, with a CRC on every page, so that a part can prove
    its own data whole even where its list entry is lost (``repair``)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    # Dictionary pages only for the categorical columns: trying them on each float column costs
    # a tenth of a small part's write and saves nothing on columns of distinct values.
    categorical = [field.name for field in table.schema if pa.types.is_dictionary(field.type)]
    pq.write_table(table, sink, write_page_checksum=True, use_dictionary=categorical)
    return sink.getvalue().to_pybytes()


def io_message(exc: OSError) -> str:
    text = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        text += " (the disk is full: free space and rerun; the parts already written are kept)"
    elif exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        text += " (no permission to write there: give another --out)"
    return text


def write_outputs(folder, files: dict[str, bytes]) -> list[Path]:
    """Write each of ``files`` (name -> bytes) into ``folder``, whole or not at all, and return
    their paths.  ``folder`` is made if missing; a folder named ``_figures`` is the engine's own
    inside a results folder, so it is never followed through a link (nor is any file in it)."""
    folder = Path(folder)
    if folder.name == FIGURES:
        with Dir.open(check_output_path(folder.parent, "figures"), create=True) as parent:
            target = parent.sub(FIGURES, create=True)
    else:
        target = Dir.open(check_output_path(folder, "output"), create=True)
    with target:
        for name, data in files.items():
            target.replace(data, name)
    return [target.path / name for name in files]


# --------------------------------------------------------------------------- the lock


def _describe_holder(info: dict) -> str:
    return (f"pid {info.get('pid')} on {info.get('host')}, `{info.get('command', '?')}`, "
            f"since {info.get('started_utc', '?')}")


class FolderLock:
    """An exclusive ``flock`` on ``<folder>/_lock``, which names its holder.

    The kernel drops the lock when its process dies, however it dies, so a lock file left
    by a killed run is stale by construction: the next run takes it over and says so.
    """

    def __init__(self, folder: Dir, command: str, log):
        self.dir = folder
        self.command = command
        self.log = log
        self.fd: int | None = None

    @property
    def path(self) -> Path:
        return self.dir.path / LOCK

    def acquire(self) -> None:
        while True:
            fd = self.dir.open_file(LOCK, os.O_RDWR, create=True)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = self._read(fd)
                os.close(fd)
                raise FolderError(
                    f"{self.dir.path} is in use by another run ({_describe_holder(holder)}): wait for it to "
                    f"finish, or give another --out") from None
            now = self.dir.lstat(LOCK)
            if now is not None and now.st_ino == os.fstat(fd).st_ino:
                break
            os.close(fd)  # the holder removed the file as we opened it: try the new one
        previous = self._read(fd)
        if previous:
            self.log(f"note: took over the lock left in {self.dir.path} by {_describe_holder(previous)}: "
                     f"that process is gone")
        info = {"host": socket.gethostname(), "pid": os.getpid(), "command": self.command,
                "started_utc": utc_now()}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        os.fsync(fd)
        self.fd = fd

    @staticmethod
    def _read(fd: int) -> dict:
        try:
            raw = os.pread(fd, 4096, 0)
            holder = json.loads(raw) if raw.strip() else {}
            return holder if isinstance(holder, dict) else {"pid": "?", "host": "?"}
        except (OSError, ValueError):
            return {"pid": "?", "host": "?"}

    def release(self) -> None:
        if self.fd is not None:
            try:
                self.dir.unlink(LOCK)
            except (OSError, FolderError):
                pass  # someone replaced it: not ours to remove; the flock goes with the descriptor
            os.close(self.fd)
            self.fd = None


def lock_holder(folder) -> dict | None:
    """Who holds the folder's lock now (``folder`` a path or a ``Dir``), or None (also for a
    ``_lock`` that is not a file)."""
    if not isinstance(folder, Dir):
        with Dir.open(Path(folder).resolve()) as opened:
            return lock_holder(opened)
    try:
        fd = folder.open_file(LOCK, os.O_RDONLY)
    except (OSError, FolderError):
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return FolderLock._read(fd)
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


# --------------------------------------------------------------------------- manifest and list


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
            if not isinstance(name, str) or not _is_data_name(name):
                raise ValueError(f"not a data file name: {name!r}")
            for key, kind in _ENTRY_FIELDS.items():
                if not isinstance(entry.get(key), kind) or isinstance(entry.get(key), bool):
                    raise ValueError(f"no {key}")
        except (ValueError, KeyError, TypeError) as exc:
            corrupt.append(f"line {number} is corrupt ({exc})")
            continue
        entries[name] = entry
    return Ledger(entries, len(whole), corrupt, len(raw) - len(whole))


def _is_data_name(name: str) -> bool:
    parts = name.split("/")
    if len(parts) == 2 and parts[0] not in DATA_DIRS:
        return False
    return len(parts) <= 2 and re.fullmatch(_OWN_NAME, parts[-1]) is not None and parts[-1] != MANIFEST


def unit_of(name: str) -> int:
    """The unit a data file's name says it holds: N of ``part-0000N.parquet``, 0 of crossings."""
    match = _UNIT_IN_NAME.fullmatch(name.rsplit("/", 1)[-1])
    return int(match.group(1)) if match else 0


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
    elif _is_data_name(full):
        unlisted.append(full)
    else:
        foreign.append((full, "a file of another name than the engine's"))


@contextlib.contextmanager
def _located(folder: Dir, name: str):
    """(the folder that holds data file ``name``, its base name): ``folder`` itself, or its
    sub-folder, opened here and closed after; (None, None) where that sub-folder is not there
    as a folder."""
    if "/" not in name:
        yield folder, name
        return
    sub, base = name.split("/", 1)
    if folder.kind(sub) != "folder":
        yield None, None
        return
    with folder.sub(sub) as opened:
        yield opened, base


def check_entry(folder: Dir, entry: dict, verify: bool = True) -> str | None:
    """What is wrong with a listed file (missing, not a file, other size, other checksum), or None."""
    with _located(folder, entry["file"]) as (where, base):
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


# --------------------------------------------------------------------------- a part proves itself


def part_metadata(table) -> dict | None:
    """The JSON under ``METADATA_KEY`` in a table's schema; None where there is none."""
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        return None
    try:
        meta = json.loads(raw)
    except ValueError:
        return None
    return meta if isinstance(meta, dict) else None


def content_sha256(table) -> str:
    """A hash of a table's column names, types, values and descriptions, and of pandas' reading of
    them, the same for a table and its Parquet file read back: what a part's metadata records of
    its own rows, since a page's CRC leaves its header (and so the values it decodes to), and the
    footer's key-value metadata, unchecked."""
    import numpy as np
    import pyarrow as pa

    digest = hashlib.sha256()
    # pandas' reading of the columns (which are its nullable booleans) and each column's unit and
    # meaning: a flipped bit there gives the same values and another DataFrame, or another unit.
    digest.update((table.schema.metadata or {}).get(b"pandas", b""))
    for name, column, described in zip(table.column_names, table.columns, table.schema):
        # The type as stored, dictionary and all: a flipped bit that turns a categorical column into
        # a plain one gives the same values and another DataFrame.
        digest.update(f"{name}\0{column.type}\0".encode())
        for key, value in sorted((described.metadata or {}).items()):
            digest.update(key + b"\0" + value + b"\0")
        if pa.types.is_dictionary(column.type):
            column = column.cast(column.type.value_type)
        values = column.to_numpy(zero_copy_only=False) if column.null_count == 0 else None
        if values is not None and values.dtype != object:
            digest.update(np.ascontiguousarray(values).tobytes())
        else:
            digest.update(json.dumps(column.to_pylist(), default=str).encode())
    return digest.hexdigest()


def sealed(table):
    """``table`` with the hash of its rows (``content_sha256``) added to its own metadata."""
    meta = part_metadata(table)
    if meta is None:
        return table
    meta["content_sha256"] = content_sha256(table)
    return table.replace_schema_metadata({**(table.schema.metadata or {}), METADATA_KEY: json.dumps(meta).encode()})


def entry_for(name: str, data: bytes, table) -> dict:
    """A part's list entry, from its bytes and its own metadata: the same entry whether it is
    written now (``commit``) or rebuilt later from the file alone (``repair``)."""
    meta = part_metadata(table) or {}
    entry = {"file": name, "unit": int(meta.get("unit", unit_of(name))), "rows": table.num_rows,
             "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    for key in ("digest", "status_counts"):
        if key in meta:
            entry[key] = meta[key]
    entry["written_utc"] = meta.get("written_utc") or utc_now()
    return entry


def prove_part(folder: Dir, name: str, manifest: dict) -> tuple[dict | None, str]:
    """(its list entry, "") if the unlisted data file ``name`` proves itself this folder's part,
    else (None, why not).

    A part proves itself when it is a regular file, reads whole (every page's CRC checks), its
    rows hash to what its own metadata recorded when it was written, and that metadata names the
    folder's command, config (fingerprint and text SHA-256) and engine, and the unit and row
    count its name and table say.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        with _located(folder, name) as (where, base):
            data = where.read(base)
    except FolderError:
        return None, "not a regular file"
    try:
        table = pq.read_table(pa.BufferReader(data), page_checksum_verification=True)
        meta = part_metadata(table)
        rows_hash = content_sha256(table) if meta is not None else None
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds for a damaged file
        return None, f"does not read whole as Parquet ({type(exc).__name__})"
    if meta is None:
        return None, "has no rubmap metadata"
    wanted = {"command": manifest.get("kind"), "fingerprint": manifest.get("fingerprint"),
              "config_sha256": manifest.get("config_sha256")}
    for key, value in wanted.items():
        if meta.get(key) != value:
            return None, f"its metadata says {key} {meta.get(key)!r}, the folder {value!r}"
    reason = identity_mismatch(meta.get("engine"), manifest.get("engine"))
    if reason:
        return None, f"written by {reason}"
    if meta.get("unit") != unit_of(name) or meta.get("n_cases") != table.num_rows:
        return None, f"its metadata's unit {meta.get('unit')!r} or row count does not fit its name and table"
    if meta.get("content_sha256") != rows_hash:
        return None, "has rows that differ from the ones it was written with (their hash in its metadata)"
    return entry_for(name, data, table), ""


# --------------------------------------------------------------------------- holding a folder


@dataclass
class OutputFolder:
    """One run's hold on its output folder, from ``open`` to ``close``.

    Parameters
    ----------
    path : Path
        The folder, absolute (``check_output_path``).
    kind : str
        The command that owns it: ``sweep``, ``boundary`` or ``hysteresis``.
    header : dict
        What the manifest says of the run: name, config path, text, its SHA-256 and
        fingerprint, counts.
    force : bool
        Replace the results of another command, config or engine (only what they list).
    command : str
        Written into the lock, so a second run can name the holder.
    run : dict
        What the manifest's ``runs`` records of this run beyond ``this_run``'s own (its workers).
    """

    path: Path
    kind: str
    header: dict
    force: bool = False
    command: str = ""
    log: object = None
    run: dict = field(default_factory=dict)
    manifest: dict = field(default_factory=dict)
    entries: dict = field(default_factory=dict)

    def __post_init__(self):
        self.log = self.log or (lambda line: print(line, file=sys.stderr))
        self._ledger_lock = threading.Lock()
        self.dir: Dir | None = None
        self._lock: FolderLock | None = None
        self._subs: dict[str, Dir] = {}

    # -- claiming
    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc):
        self.close()

    def open(self) -> None:
        try:
            self.dir = Dir.open(self.path, create=True)
            self._lock = FolderLock(self.dir, self.command or self.kind, self.log)
            self._lock.acquire()
        except OSError as exc:
            self.close()
            raise FolderError(f"cannot use {self.path}: {io_message(exc)}") from None
        except BaseException:
            self.close()
            raise
        try:
            self._claim()
        except OSError as exc:
            self.close()
            raise FolderError(f"cannot use {self.path}: {io_message(exc)}") from None
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        if self._lock is not None:
            self._lock.release()
            self._lock = None
        for sub in self._subs.values():
            sub.close()
        self._subs.clear()
        if self.dir is not None:
            self.dir.close()
            self.dir = None

    def _claim(self) -> None:
        problem = None
        try:
            manifest = read_manifest(self.dir)
        except DamagedFolder as exc:
            manifest, problem = None, str(exc)
        if manifest is not None and manifest.get("format") != MANIFEST_FORMAT:
            raise FolderError(
                f"{self.path} holds results of rubmap {_version_of(manifest)}, written before output folders listed "
                f"their parts, so this engine cannot tell its files from others' and will not delete them: move the "
                f"folder away, or give another --out")
        ledger = read_ledger(self.dir)
        found = survey(self.dir, ledger.entries)
        _refuse_foreign(self.path, found.foreign)
        if found.unlisted or ledger.corrupt:
            # Proved against the folder's owner, or, where its manifest is lost, against this run.
            owner = manifest or new_manifest(self.kind, self.header)
            plan = plan_rebuild(self.dir, owner, ledger, found)
            _refuse_foreign(self.path, plan.refused, proved=True)
            if not self.force:
                raise DamagedFolder(_damage_message(self.path, ledger, found, manifest is None, problem))
            write_rebuilt(self.dir, plan)
            self.log(f"--force: {plan.summary()}")
            ledger = read_ledger(self.dir)
        if problem is None:
            if manifest is None and ledger.entries:
                problem = f"{self.path / LEDGER} lists results, but the manifest is missing"
            elif manifest is not None:
                problem = self._mismatch(manifest)
        if problem and not self.force and manifest is None and self.dir.kind(MANIFEST) == "file":
            raise DamagedFolder(
                f"{problem}. `rubmap repair {self.path} --config {self.header.get('config_path', 'CONFIG')}` writes "
                f"it anew from the config and keeps the parts that prove themselves; --force starts over")
        if problem and not self.force:
            raise FolderError(
                f"{self.path} holds {problem}. Refusing to mix or replace them: rerun with --force to replace "
                f"them (only the files its manifest lists are removed), or give another --out")
        entries, whole = ledger.entries, ledger.whole
        if self.force and (manifest is not None or entries or problem):
            self._clear(entries)
            manifest, entries, whole = None, {}, 0
        self._clean_temps()
        if ledger.cut and self.dir.kind(LEDGER) == "file":
            # A line cut short by a kill between the append and the rename: ours, and no entry.
            fd = self.dir.open_file(LEDGER, os.O_WRONLY)
            try:
                os.ftruncate(fd, whole)
            finally:
                os.close(fd)
        if manifest is None:
            manifest = new_manifest(self.kind, self.header)
        # Every run that worked on the folder, a resumed one too: who, where, with what, and when.
        manifest.setdefault("runs", []).append(this_run(**self.run))
        self._write_manifest(manifest)
        self.manifest = manifest
        self.entries = entries

    def _mismatch(self, manifest: dict) -> str | None:
        if manifest.get("kind") != self.kind:
            return f"the results of a `{manifest.get('kind', 'unknown')}` run, not of `{self.kind}`"
        fingerprint = self.header.get("fingerprint")
        if manifest.get("fingerprint") != fingerprint:
            return (f"results of another config (fingerprint {manifest.get('fingerprint')} from "
                    f"{manifest.get('config_path')}, this one {fingerprint})")
        reason = identity_mismatch(manifest.get("engine"))
        return f"results of {reason}" if reason else None

    def _clear(self, entries: dict) -> None:
        """``--force``: remove what the list names, the list and the manifest; nothing else."""
        for name in entries:
            with _located(self.dir, name) as (where, base):
                if where is not None:
                    where.unlink(base)
        for name in (LEDGER, MANIFEST):
            self.dir.unlink(name)
        self.dir.fsync()
        self.log(f"--force: removed {len(entries)} listed file(s) and the manifest of {self.path}")

    def _clean_temps(self) -> None:
        folders = [self.dir] + [self.dir.sub(d) for d in DATA_DIRS if self.dir.kind(d) == "folder"]
        for folder in folders:
            for name, kind in folder.entries():
                if TEMP_PATTERN.fullmatch(name) and kind == "file":
                    folder.unlink(name)
            if folder is not self.dir:
                folder.close()

    def _write_manifest(self, manifest: dict) -> None:
        self.dir.replace(json.dumps(manifest, indent=2).encode(), MANIFEST)

    def _data_dir(self, name: str) -> tuple[Dir, str]:
        """(the folder that holds data file ``name``, its base name), sub-folders made and kept open."""
        if "/" not in name:
            return self.dir, name
        sub, base = name.split("/", 1)
        if sub not in self._subs:
            self._subs[sub] = self.dir.sub(sub, create=True)
        return self._subs[sub], base

    # -- what is there
    def committed(self, valid=None) -> dict[str, dict]:
        """The listed files that are whole (size and SHA-256 as listed) and, where ``valid``
        is given, that ``valid(entry)`` accepts; any other listed file is removed (it is the
        engine's own) so that it is recomputed."""
        good = {}
        for name, entry in self.entries.items():
            problem = check_entry(self.dir, entry)
            if problem == "missing":
                continue
            if problem is None and valid is not None and not valid(entry):
                problem = "not one of this run's units"
            if problem:
                self.log(f"note: {self.path / name}: {problem}; it is recomputed")
                where, base = self._data_dir(name)
                where.unlink(base)
                continue
            good[name] = entry
        return good

    def read_table(self, name: str, columns=None):
        """A committed data file as an Arrow table, read through the folder's descriptor."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        where, base = self._data_dir(name)
        return pq.read_table(pa.BufferReader(where.read(base)), columns=columns)

    # -- writing
    def commit(self, table, name: str) -> dict:
        """Write ``table`` as data file ``name`` (``part-00003.parquet``): into a temporary file,
        listed with its checksum, then renamed into place.  Its unit, digest and status counts
        come from the table's own metadata (``engine.io.parquet.part_metadata``), so that the
        entry can be rebuilt from the file alone.  Thread-safe.

        Raises
        ------
        FolderError
            If the write fails (a full disk): the files committed before stay valid.
        """
        try:
            return self._commit(table, name)
        except OSError as exc:
            raise FolderError(f"writing {self.path}: {io_message(exc)}") from None

    def _commit(self, table, name: str) -> dict:
        table = sealed(table)
        data = table_bytes(table)
        entry = entry_for(name, data, table)
        with self._ledger_lock:
            where, base = self._data_dir(name)
        tmp = temp_name(base)
        try:
            where.write_new(tmp, data)
            with self._ledger_lock:
                if where.kind(base) not in (None, "file"):
                    raise FolderError(where.refusal(base))
                self._append(entry)
                os.replace(tmp, base, src_dir_fd=where.fd, dst_dir_fd=where.fd)
                self.entries[name] = entry
        except BaseException:
            where.unlink_temp(tmp)
            raise
        where.fsync()
        return entry

    def _append(self, entry: dict) -> None:
        fd = self.dir.open_file(LEDGER, os.O_WRONLY | os.O_APPEND, create=True)
        try:
            os.write(fd, (json.dumps(entry, separators=(",", ":")) + "\n").encode())
            os.fsync(fd)
        finally:
            os.close(fd)

    def status_counts(self) -> dict[str, int]:
        """How many cases of the listed files ended with each status (from their entries, so no
        data file is read)."""
        counts: dict[str, int] = {}
        for entry in self.entries.values():
            for name, n in entry.get("status_counts", {}).items():
                counts[name] = counts.get(name, 0) + n
        return counts

    def finish(self, **fields) -> None:
        """Record the end of the run (and ``fields``) in the manifest."""
        self.manifest.update(fields, finished_utc=utc_now())
        if self.manifest.get("runs"):
            self.manifest["runs"][-1]["finished_utc"] = self.manifest["finished_utc"]
        try:
            self._write_manifest(self.manifest)
        except OSError as exc:
            raise FolderError(f"writing {self.path}: {io_message(exc)}") from None


def _version_of(manifest: dict) -> str:
    engine = manifest.get("engine")
    return (engine.get("version") if isinstance(engine, dict) else None) or manifest.get("engine_version", "< 0.2")


# --------------------------------------------------------------------------- repair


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


def _refuse_foreign(path: Path, foreign: list, proved: bool = False) -> None:
    """``FolderError`` naming the first of ``foreign`` ((name, what it is, or, where ``proved``,
    why it does not prove itself)), if there is any."""
    if not foreign:
        return
    name, why = foreign[0]
    raise FolderError(
        f"{path} holds {name!r}, which is not this engine's output ({'it ' if proved else ''}{why}; "
        f"{len(foreign)} such file(s)). Refusing to use a folder that "
        f"holds other files, even with --force: move them away, or give another --out")


def _damage_message(path: Path, ledger: Ledger, found: Survey, no_manifest: bool, problem) -> str:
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


