"""Output folders the engine owns: resolved on the client, locked, listed with checksums.

A run's folder holds only what the engine wrote::

    _manifest.json    who owns the folder: the command (``kind``), the config (text and
                      fingerprint), the engine (version, source fingerprint, schema), counts
    _parts.jsonl      the manifest's list of committed files, one JSON line each: name, unit
                      (block, chain or round), rows, bytes, SHA-256; appended before the file
                      is renamed into place, so every data file present is listed
    _lock             while a run holds the folder: its host, PID, command and start
    part-00000.parquet ...
    _figures/         figures (``python -m engine plot``)

The rules, each tested (``tests/test_folder.py``):

* The path is resolved to an absolute one on the client, before any work is sent out, and
  every data file is written by the process that holds the lock (on a cluster the workers
  return Arrow tables), so no file lands where the user did not ask.
* A folder holding anything else (a file not in the list, another tool's ``part-*``) is
  refused, with the name of one such file; ``--force`` cannot override that.
* A folder of another command, config or engine is refused; ``--force`` then removes only
  the files its list names, the list and the manifest, and starts over.
* Temporary files of killed writes (``.<name>.<16 hex>.tmp``) are removed, in the data
  folders alone; no other file is ever deleted.
* A listed file whose size or checksum differs from its entry is the engine's own and is
  recomputed; ``verify`` reports it.
* Files are created with mode 0666 less the umask, as any other program's are.
"""
from __future__ import annotations

import errno
import fcntl
import functools
import hashlib
import json
import os
import re
import secrets
import socket
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

MANIFEST = "_manifest.json"
LEDGER = "_parts.jsonl"
LOCK = "_lock"
FIGURES = "_figures"
#: Sub-folders that hold data files of some kind of run (the boundary search's cases).
DATA_DIRS = ("_cases",)
_OWN_NAME = r"(?:part-\d{5,}\.parquet|crossings\.parquet|_manifest\.json)"
TEMP_PATTERN = re.compile(rf"\.{_OWN_NAME}\.[0-9a-f]{{16}}\.tmp")
#: Kernel file systems: nothing of ours belongs there (but /dev/shm is a RAM disk for anyone).
FORBIDDEN_ROOTS = (Path("/proc"), Path("/sys"), Path("/dev"))
ALLOWED_ROOTS = (Path("/dev/shm"),)
MANIFEST_FORMAT = 2


class FolderError(RuntimeError):
    """The output folder cannot be used as asked: the message says why and what to do."""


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
    from .._jit import source_fingerprint
    from .parquet import RESULT_SOURCES, schema_fingerprint

    digest = hashlib.sha256(source_fingerprint(RESULT_SOURCES).encode())
    digest.update(f"numba {numba.__version__} numpy {numpy.__version__}".encode())
    return {"version": __version__, "fingerprint": digest.hexdigest()[:16], "schema": schema_fingerprint()}


def identity_mismatch(recorded: dict | None, current: dict | None = None) -> str | None:
    """Why results recorded as ``recorded`` are another engine's; None if they are this one's."""
    current = current or engine_identity()
    recorded = recorded or {}
    for key, what in (("version", "version"), ("fingerprint", "source fingerprint"), ("schema", "output schema")):
        if recorded.get(key) != current[key]:
            return f"another engine ({what} {recorded.get(key)} there, {current[key]} here)"
    return None


# --------------------------------------------------------------------------- small file tools


def _write_new(path: Path, data: bytes) -> None:
    """Create ``path`` (it must not exist) with mode 0666 less the umask, write, fsync."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def temp_path(target: Path) -> Path:
    return target.parent / f".{target.name}.{secrets.token_hex(8)}.tmp"


def replace_atomic(data: bytes, target: Path) -> None:
    """Write ``data`` under a temporary name beside ``target``, then rename it over ``target``."""
    tmp = temp_path(target)
    try:
        _write_new(tmp, data)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(target.parent)


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def table_bytes(table) -> bytes:
    """A table as the bytes of a Parquet file."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


def io_message(exc: OSError) -> str:
    text = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        text += " (the disk is full: free space and rerun; the parts already written are kept)"
    elif exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        text += " (no permission to write there: give another --out)"
    return text


# --------------------------------------------------------------------------- the path


def check_output_path(path, label: str) -> Path:
    """The absolute folder ``path`` names, or ``FolderError`` if no results can live there.

    ``label`` says where the path came from (``"--out"``, ``"<config>: output"``).
    Relative paths are resolved against this process's working folder, here on the
    client, so that a cluster's workers never see them.
    """
    text = str(path)
    if not text or "\0" in text:
        raise FolderError(f"{label}: not a usable folder path: {text!r}")
    try:
        resolved = Path(text).expanduser().resolve()
    except (OSError, RuntimeError) as exc:  # a symlink loop
        raise FolderError(f"{label}: cannot resolve {text!r}: {exc}") from None
    allowed = any(resolved == root or root in resolved.parents for root in ALLOWED_ROOTS)
    for root in FORBIDDEN_ROOTS:
        if not allowed and (resolved == root or root in resolved.parents):
            raise FolderError(f"{label}: {text!r} lies in {root}, a kernel file system, not a place for results")
    for component in resolved.parts:
        if len(os.fsencode(component)) > 255:
            raise FolderError(f"{label}: a folder name in {text!r} is longer than 255 bytes")
    if resolved.exists() and not resolved.is_dir():
        raise FolderError(f"{label}: {text!r} is a file, not a folder")
    for parent in resolved.parents:
        if parent.exists():
            if not parent.is_dir():
                raise FolderError(f"{label}: {text!r} lies under {str(parent)!r}, which is a file")
            break
    return resolved


# --------------------------------------------------------------------------- the lock


def _describe_holder(info: dict) -> str:
    return (f"pid {info.get('pid')} on {info.get('host')}, `{info.get('command', '?')}`, "
            f"since {info.get('started_utc', '?')}")


class FolderLock:
    """An exclusive ``flock`` on ``<folder>/_lock``, which names its holder.

    The kernel drops the lock when its process dies, however it dies, so a lock file left
    by a killed run is stale by construction: the next run takes it over and says so.
    """

    def __init__(self, folder: Path, command: str, log):
        self.path = folder / LOCK
        self.command = command
        self.log = log
        self.fd: int | None = None

    def acquire(self) -> None:
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = self._read(fd)
                os.close(fd)
                raise FolderError(
                    f"{self.path.parent} is in use by another run ({_describe_holder(holder)}): wait for it to "
                    f"finish, or give another --out") from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the holder removed the file as we opened it: try the new one
        previous = self._read(fd)
        if previous:
            self.log(f"note: took over the lock left in {self.path.parent} by {_describe_holder(previous)}: "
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
            return json.loads(raw) if raw.strip() else {}
        except (OSError, ValueError):
            return {"pid": "?", "host": "?"}

    def release(self) -> None:
        if self.fd is not None:
            self.path.unlink(missing_ok=True)
            os.close(self.fd)
            self.fd = None


def lock_holder(folder: Path) -> dict | None:
    """Who holds ``folder``'s lock now, or None."""
    path = Path(folder) / LOCK
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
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
    """The manifest of ``folder``; None if there is none.  ``FolderError`` if it is unreadable."""
    path = Path(folder) / MANIFEST
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as exc:
        raise FolderError(f"{path}: unreadable ({exc})") from None
    try:
        manifest = json.loads(text)
    except ValueError as exc:
        raise FolderError(f"{path}: truncated or not JSON ({exc}); the folder's owner cannot be told") from None
    if not isinstance(manifest, dict):
        raise FolderError(f"{path}: not a manifest (a JSON object was expected)")
    return manifest


def read_ledger(folder) -> tuple[dict[str, dict], int]:
    """The committed files of ``folder`` (name -> its newest entry) and the byte length of the
    list's whole lines.  A last line cut short by a kill is not an entry: the file it would
    have listed was never renamed into place."""
    path = Path(folder) / LEDGER
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        return {}, 0
    except OSError as exc:
        raise FolderError(f"{path}: unreadable ({exc})") from None
    whole = raw[: raw.rfind(b"\n") + 1]
    entries: dict[str, dict] = {}
    for number, line in enumerate(whole.splitlines(), 1):
        try:
            entry = json.loads(line)
            name = entry["file"]
            if not isinstance(name, str) or not _is_data_name(name):
                raise ValueError(f"not a data file name: {name!r}")
        except (ValueError, KeyError, TypeError) as exc:
            raise FolderError(f"{path}: line {number} is corrupt ({exc})") from None
        entries[name] = entry
    return entries, len(whole)


def _is_data_name(name: str) -> bool:
    parts = name.split("/")
    if len(parts) == 2 and parts[0] not in DATA_DIRS:
        return False
    return len(parts) <= 2 and re.fullmatch(_OWN_NAME, parts[-1]) is not None and parts[-1] != MANIFEST


def foreign_files(folder: Path, entries: dict) -> list[str]:
    """Every file in ``folder`` that is neither the engine's bookkeeping, a listed data file,
    an engine temporary file nor inside ``_figures/``."""
    listed = set(entries)
    foreign = []
    for item in sorted(folder.iterdir()):
        name = item.name
        if name in (MANIFEST, LEDGER, LOCK) or TEMP_PATTERN.fullmatch(name):
            continue
        if name == FIGURES and item.is_dir():
            continue
        if name in DATA_DIRS and item.is_dir() and not item.is_symlink():
            for sub in sorted(item.iterdir()):
                if f"{name}/{sub.name}" not in listed and not TEMP_PATTERN.fullmatch(sub.name):
                    foreign.append(f"{name}/{sub.name}")
            continue
        if name not in listed or not item.is_file() or item.is_symlink():
            foreign.append(name)
    return foreign


def check_entry(folder: Path, entry: dict, verify: bool = True) -> str | None:
    """What is wrong with a listed file (missing, other size, other checksum), or None."""
    path = folder / entry["file"]
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        return "missing"
    if size != entry.get("bytes"):
        return f"{size} bytes where its entry says {entry.get('bytes')}"
    if verify and file_sha256(path) != entry.get("sha256"):
        return "its SHA-256 differs from its entry: corrupted since it was written"
    return None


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
        What the manifest says of the run: name, config path, text and fingerprint, counts.
    force : bool
        Replace the results of another command, config or engine (only what they list).
    command : str
        Written into the lock, so a second run can name the holder.
    """

    path: Path
    kind: str
    header: dict
    force: bool = False
    command: str = ""
    log: object = None
    manifest: dict = field(default_factory=dict)
    entries: dict = field(default_factory=dict)

    def __post_init__(self):
        self.log = self.log or (lambda line: print(line, file=sys.stderr))
        self._lock = FolderLock(self.path, self.command or self.kind, self.log)
        self._ledger_lock = threading.Lock()

    # -- claiming
    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc):
        self.close()

    def open(self) -> None:
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            self._lock.acquire()
        except OSError as exc:
            raise FolderError(f"cannot use {self.path}: {io_message(exc)}") from None
        try:
            self._claim()
        except OSError as exc:
            self.close()
            raise FolderError(f"cannot use {self.path}: {io_message(exc)}") from None
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        self._lock.release()

    def _claim(self) -> None:
        problem = None
        try:
            manifest = read_manifest(self.path)
        except FolderError as exc:
            manifest, problem = None, str(exc)
        try:
            entries, whole = read_ledger(self.path)
        except FolderError as exc:  # then every data file looks foreign, and is refused below
            entries, whole, problem = {}, 0, problem or str(exc)
        if manifest is not None and manifest.get("format") != MANIFEST_FORMAT:
            raise FolderError(
                f"{self.path} holds results of rubmap {manifest.get('engine_version', '< 0.2')}, written before "
                f"output folders listed their parts, so this engine cannot tell its files from others' and "
                f"will not delete them: move the folder away, or give another --out")
        foreign = foreign_files(self.path, entries)
        if foreign:
            raise FolderError(
                f"{self.path} holds {foreign[0]!r}, which is not this engine's output ({len(foreign)} such file(s)). "
                f"Refusing to use a folder that holds other files, even with --force: move them away, or give "
                f"another --out")
        if problem is None:
            if manifest is None and entries:
                problem = f"{self.path / LEDGER} lists results, but the manifest is missing"
            elif manifest is not None:
                problem = self._mismatch(manifest)
        if problem and not self.force:
            raise FolderError(
                f"{self.path} holds {problem}. Refusing to mix or replace them: rerun with --force to replace "
                f"them (only the files its manifest lists are removed), or give another --out")
        if self.force and (manifest is not None or entries or problem):
            self._clear(entries)
            manifest, entries, whole = None, {}, 0
        self._clean_temps()
        if whole != _size(self.path / LEDGER):
            os.truncate(self.path / LEDGER, whole)  # a line cut short by a kill: ours, and no entry
        if manifest is None:
            manifest = {"format": MANIFEST_FORMAT, "kind": self.kind, **self.header, "engine": engine_identity(),
                        "started_utc": utc_now()}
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
            (self.path / name).unlink(missing_ok=True)
        for name in (LEDGER, MANIFEST):
            (self.path / name).unlink(missing_ok=True)
        self.log(f"--force: removed {len(entries)} listed file(s) and the manifest of {self.path}")

    def _clean_temps(self) -> None:
        for folder in (self.path, *(self.path / d for d in DATA_DIRS)):
            if folder.is_dir():
                for item in folder.iterdir():
                    if TEMP_PATTERN.fullmatch(item.name) and item.is_file():
                        item.unlink()

    def _write_manifest(self, manifest: dict) -> None:
        replace_atomic(json.dumps(manifest, indent=2).encode(), self.path / MANIFEST)

    # -- what is there
    def committed(self, valid=None) -> dict[str, dict]:
        """The listed files that are whole (size and SHA-256 as listed) and, where ``valid``
        is given, that ``valid(entry)`` accepts; any other listed file is removed (it is the
        engine's own) so that it is recomputed."""
        good = {}
        for name, entry in self.entries.items():
            problem = check_entry(self.path, entry)
            if problem == "missing":
                continue
            if problem is None and valid is not None and not valid(entry):
                problem = "not one of this run's units"
            if problem:
                self.log(f"note: {self.path / name}: {problem}; it is recomputed")
                (self.path / name).unlink()
                continue
            good[name] = entry
        return good

    # -- writing
    def commit(self, table, name: str, unit: int, **extra) -> dict:
        """Write ``table`` as data file ``name`` (``part-00003.parquet``): into a temporary file,
        listed with its checksum, then renamed into place.  Thread-safe.

        Raises
        ------
        FolderError
            If the write fails (a full disk): the files committed before stay valid.
        """
        try:
            return self._commit(table, name, unit, extra)
        except OSError as exc:
            raise FolderError(f"writing {self.path}: {io_message(exc)}") from None

    def _commit(self, table, name: str, unit: int, extra: dict) -> dict:
        data = table_bytes(table)
        target = self.path / name
        entry = {"file": name, "unit": int(unit), "rows": table.num_rows, "bytes": len(data),
                 "sha256": hashlib.sha256(data).hexdigest(), **extra, "written_utc": utc_now()}
        target.parent.mkdir(exist_ok=True)
        tmp = temp_path(target)
        try:
            _write_new(tmp, data)
            with self._ledger_lock:
                self._append(entry)
                os.replace(tmp, target)
                self.entries[name] = entry
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        _fsync_dir(target.parent)
        return entry

    def _append(self, entry: dict) -> None:
        fd = os.open(self.path / LEDGER, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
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
        try:
            self._write_manifest(self.manifest)
        except OSError as exc:
            raise FolderError(f"writing {self.path}: {io_message(exc)}") from None


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except FileNotFoundError:
        return 0


# --------------------------------------------------------------------------- status and verify


@dataclass
class FolderReport:
    path: Path
    manifest: dict
    entries: dict
    problems: list[str]  # corrupt, missing or foreign files
    holder: dict | None
    verified: bool

    @property
    def n_rows(self) -> int:
        return sum(e["rows"] for e in self.entries.values() if _counts_as_case_file(e["file"]))

    @property
    def n_expected(self) -> int | None:
        n = self.manifest.get("n_cases")
        return int(n) if n else None

    @property
    def whole(self) -> bool:
        """Every case is there, the run finished, and no run holds the folder."""
        n = self.n_expected
        return n is not None and self.n_rows == n and "finished_utc" in self.manifest and self.holder is None

    @property
    def complete(self) -> bool:
        """Whole, and nothing wrong with any file."""
        return self.whole and not self.problems

    def lines(self) -> list[str]:
        m = self.manifest
        engine = m.get("engine", {})
        out = [f"{self.path}: {m.get('kind')} {m.get('name')!r} from {m.get('config_path')} "
               f"(config {m.get('fingerprint')}, engine {engine.get('version')} / {engine.get('fingerprint')})"]
        n = self.n_expected
        files = sum(1 for e in self.entries.values() if _counts_as_case_file(e["file"]))
        if self.holder:
            out.append(f"running: held by {_describe_holder(self.holder)}")
        if n is None:
            state = "finished" if "finished_utc" in m else "unfinished"
            out.append(f"{state}: {self.n_rows} cases in {files} files")
        elif self.whole:
            out.append(f"complete: {self.n_rows} of {n} cases in {files} files, finished {m['finished_utc']}")
        else:
            out.append(f"partial: {self.n_rows} of {n} cases in {files} files; pandas reads only these. "
                       f"Rerun the same command to finish")
        if self.verified:
            bad = len(self.problems)
            out.append(f"checksums: {len(self.entries)} files verified, {bad} problem(s)")
        out += [f"problem: {p}" for p in self.problems]
        return out


def _counts_as_case_file(name: str) -> bool:
    return name.rsplit("/", 1)[-1].startswith("part-")


def inspect_folder(folder, verify: bool = True) -> FolderReport:
    """What a results folder holds, without changing it: ``python -m engine status | verify``.

    Raises
    ------
    FolderError
        If ``folder`` is not a folder the engine wrote (no manifest), or its manifest or
        list is unreadable.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FolderError(f"{folder}: no such folder")
    manifest = read_manifest(folder)
    if manifest is None:
        raise FolderError(f"{folder}: no {MANIFEST}, so not a folder this engine wrote")
    entries, _ = read_ledger(folder)
    problems, whole = [], {}
    for name, entry in entries.items():
        problem = check_entry(folder, entry, verify)
        if problem:
            problems.append(f"{name}: {problem}")
        else:
            whole[name] = entry
    problems += [f"{name}: not this engine's output" for name in foreign_files(folder, entries)]
    reason = identity_mismatch(manifest.get("engine"))
    if reason:
        problems.append(f"written by {reason}: a rerun here refuses to resume")
    return FolderReport(folder, manifest, whole, problems, lock_holder(folder), verify)
