"""One folder, reached by descriptor: files in it are opened relative to the folder's descriptor
with ``O_NOFOLLOW``, so a name that someone replaced by a symbolic link (or a FIFO, or a folder
where a file belongs) is refused by name, never followed, and a folder renamed or replaced by a
link while it is held keeps its writes in the original.  ``engine.io.folder`` builds the output
folders on it.
"""
from __future__ import annotations

import errno
import hashlib
import os
import secrets
import stat
from pathlib import Path

#: Kernel file systems: nothing of ours belongs there (but /dev/shm is a RAM disk for anyone).
FORBIDDEN_ROOTS = (Path("/proc"), Path("/sys"), Path("/dev"))
ALLOWED_ROOTS = (Path("/dev/shm"),)

# No link is followed, no FIFO can block an open, and no descriptor leaks into a child.
_SAFE = os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
_DIR = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC


class FolderError(RuntimeError):
    """The output folder cannot be used as asked: the message says why and what to do."""




_KINDS = {stat.S_IFREG: "file", stat.S_IFDIR: "folder", stat.S_IFLNK: "symbolic link", stat.S_IFIFO: "FIFO",
          stat.S_IFSOCK: "socket", stat.S_IFCHR: "character device", stat.S_IFBLK: "block device"}


def _kind(mode: int) -> str:
    return _KINDS.get(stat.S_IFMT(mode), "special file")


class Dir:
    """A folder opened once; every file in it is reached through the descriptor, and a name
    that is a symbolic link (or not the kind of entry expected) is refused, never followed.

    Holding the descriptor also means that a folder renamed or replaced by a link while a
    run holds it does not move the run's writes elsewhere.
    """

    def __init__(self, path: Path, fd: int):
        self.path = Path(path)
        self.fd = fd

    # -- opening
    @classmethod
    def open(cls, path, create: bool = False) -> "Dir":
        """The folder ``path`` (absolute and resolved: ``check_output_path``), made if ``create``."""
        path = Path(path)
        if create:
            path.mkdir(parents=True, exist_ok=True)
        try:
            return cls(path, os.open(path, _DIR))
        except OSError as exc:
            if exc.errno in (errno.ELOOP, errno.ENOTDIR):
                raise FolderError(_not_ours(path, "a folder", "a symbolic link or not a folder")) from None
            raise

    def sub(self, name: str, create: bool = False) -> "Dir":
        """The sub-folder ``name``, made if ``create``; a link or a file there is refused."""
        if create:
            try:
                os.mkdir(name, 0o777, dir_fd=self.fd)
            except FileExistsError:
                pass
        try:
            return Dir(self.path / name, os.open(name, _DIR, dir_fd=self.fd))
        except OSError as exc:
            if exc.errno in (errno.ELOOP, errno.ENOTDIR):
                raise FolderError(self.refusal(name, "a folder")) from None
            raise

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- what is there
    def lstat(self, name: str):
        """The entry's own status (a link's, not its target's); None if there is none."""
        try:
            return os.stat(name, dir_fd=self.fd, follow_symlinks=False)
        except FileNotFoundError:
            return None

    def kind(self, name: str) -> str | None:
        st = self.lstat(name)
        return None if st is None else _kind(st.st_mode)

    def entries(self) -> list[tuple[str, str]]:
        """(name, kind) of every entry, sorted; kinds as ``kind`` (an entry gone meanwhile is left out)."""
        found = []
        with os.scandir(self.fd) as scan:
            for e in scan:
                if e.is_symlink():
                    found.append((e.name, "symbolic link"))
                elif e.is_dir(follow_symlinks=False):
                    found.append((e.name, "folder"))
                elif e.is_file(follow_symlinks=False):
                    found.append((e.name, "file"))
                else:
                    st = self.lstat(e.name)
                    if st is not None:
                        found.append((e.name, _kind(st.st_mode)))
        return sorted(found)

    def describe(self, name: str) -> str:
        """What the entry ``name`` is, for a message: "a symbolic link (to '/etc/passwd')", "a FIFO"."""
        what = self.kind(name)
        if what is None:
            return "gone"
        if what == "symbolic link":
            try:
                return f"a symbolic link (to {os.readlink(name, dir_fd=self.fd)!r})"
            except OSError:
                return "a symbolic link"
        return f"a {what}"

    def refusal(self, name: str, expected: str = "a file") -> str:
        """Why the entry ``name`` is not one this engine would touch, for an error message."""
        return _not_ours(self.path / name, expected, self.describe(name))

    # -- files
    def open_file(self, name: str, flags: int, create: bool = False) -> int:
        """A descriptor of the regular file ``name``; ``FolderError`` for anything else there."""
        mode_flags = flags | _SAFE | (os.O_CREAT if create else 0)
        try:
            fd = os.open(name, mode_flags, 0o666, dir_fd=self.fd)
        except OSError as exc:
            if exc.errno in (errno.ELOOP, errno.EISDIR, errno.ENXIO, errno.EOPNOTSUPP):
                raise FolderError(self.refusal(name)) from None
            raise
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise FolderError(self.refusal(name))
        os.set_blocking(fd, True)
        return fd

    def read(self, name: str, limit: int | None = None) -> bytes | None:
        """The bytes of the regular file ``name``, None if there is none; ``FolderError`` if it is
        something else, or longer than ``limit``."""
        try:
            fd = self.open_file(name, os.O_RDONLY)
        except FileNotFoundError:
            return None
        try:
            size = os.fstat(fd).st_size
            if limit is not None and size > limit:
                raise FolderError(f"{self.path / name}: {size:,} bytes, more than the {limit:,} this engine writes")
            chunks = []
            while chunk := os.read(fd, 1 << 20):
                chunks.append(chunk)
            return b"".join(chunks)
        finally:
            os.close(fd)

    def sha256(self, name: str) -> str:
        fd = self.open_file(name, os.O_RDONLY)
        digest = hashlib.sha256()
        try:
            while chunk := os.read(fd, 1 << 20):
                digest.update(chunk)
        finally:
            os.close(fd)
        return digest.hexdigest()

    def write_new(self, name: str, data: bytes) -> None:
        """Create ``name`` (it must not exist: ``O_EXCL`` refuses a link there too), write, fsync."""
        fd = os.open(name, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _SAFE, 0o666, dir_fd=self.fd)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)

    def replace(self, data: bytes, name: str) -> None:
        """Write ``data`` under a temporary name, then rename it over ``name`` (which must be a
        regular file, or absent: a link there is refused, not replaced)."""
        if self.kind(name) not in (None, "file"):
            raise FolderError(self.refusal(name))
        tmp = temp_name(name)
        try:
            self.write_new(tmp, data)
            os.replace(tmp, name, src_dir_fd=self.fd, dst_dir_fd=self.fd)
        except BaseException:
            self.unlink_temp(tmp)
            raise
        self.fsync()

    def unlink(self, name: str) -> None:
        """Remove the regular file ``name`` (the engine's own); a link or folder is refused."""
        what = self.kind(name)
        if what is None:
            return
        if what != "file":
            raise FolderError(self.refusal(name))
        os.unlink(name, dir_fd=self.fd)

    def unlink_temp(self, name: str) -> None:
        try:
            self.unlink(name)
        except (OSError, FolderError):
            pass

    def fsync(self) -> None:
        os.fsync(self.fd)


def _not_ours(path: Path, expected: str, what: str = "a symbolic link") -> str:
    return (f"{path} is {what}, not {expected} this engine wrote: refusing to follow or touch it (whoever made "
            f"it could point a run at any file). Remove it if it is yours, or give another --out")


def temp_name(name: str) -> str:
    return f".{name}.{secrets.token_hex(8)}.tmp"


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


