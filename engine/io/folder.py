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

import errno
import json
import os
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path

from .identity import identity_mismatch, this_run, utc_now
from .ledger import (
    DamagedFolder,
    MANIFEST_FORMAT,
    check_entry,
    new_manifest,
    read_ledger,
    read_manifest,
    status_counts,
    survey,
    version_of,
)
from .lock import FolderLock
from .names import DATA_DIRS, FIGURES, LEDGER, MANIFEST, TEMP_PATTERN, located
from .parts import entry_for, sealed, table_bytes
from .rebuild import damage_message, plan_rebuild, refuse_foreign, write_rebuilt
from .safedir import Dir, FolderError, check_output_path, temp_name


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
                f"{self.path} holds results of rubmap {version_of(manifest)}, written before output folders listed "
                f"their parts, so this engine cannot tell its files from others' and will not delete them: move the "
                f"folder away, or give another --out")
        ledger = read_ledger(self.dir)
        found = survey(self.dir, ledger.entries)
        refuse_foreign(self.path, found.foreign)
        if found.unlisted or ledger.corrupt:
            # Proved against the folder's owner, or, where its manifest is lost, against this run.
            owner = manifest or new_manifest(self.kind, self.header)
            plan = plan_rebuild(self.dir, owner, ledger, found)
            refuse_foreign(self.path, plan.refused)
            if not self.force:
                raise DamagedFolder(damage_message(self.path, ledger, found, manifest is None, problem))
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
            with located(self.dir, name) as (where, base):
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
        come from the table's own metadata (``engine.io.parts.part_metadata``), so that the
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
        return status_counts(self.entries.values())

    def finish(self, **fields) -> None:
        """Record the end of the run (and ``fields``) in the manifest."""
        self.manifest.update(fields, finished_utc=utc_now())
        if self.manifest.get("runs"):
            self.manifest["runs"][-1]["finished_utc"] = self.manifest["finished_utc"]
        try:
            self._write_manifest(self.manifest)
        except OSError as exc:
            raise FolderError(f"writing {self.path}: {io_message(exc)}") from None
