"""Output files put in place atomically, exclusively, and never through a link.

Every file cbtools writes for a user (logs, exported tables, .rrd recordings, the pipeline
cache) goes through here, so one set of rules holds everywhere (docs/architecture.md §1, §6):

* While it is written, the data lives in a temporary file of its own,
  `OUT.<16 hex digits>.partial`, created with O_CREAT|O_EXCL|O_NOFOLLOW: two writers of the
  same OUT never share it, and a file or link planted under that name (or the old fixed
  name `OUT.partial`) is never written through nor deleted.
* The writer holds an advisory lock (flock) on its temporary file, so the next writer of
  OUT can tell a dead writer's leftover (killed with -9, power cut) from a live one's and
  removes only the former.
* On success the temporary file is moved into place. Without `force` with link(2), which
  fails if OUT appeared meanwhile, so the file another process wrote while this one ran is
  never overwritten (this writer then fails with a BadInput saying so). With `force` with
  rename(2), and only onto a regular file or onto nothing.
* An output that exists and is not a regular file (a directory, device, FIFO, socket or
  symbolic link) is refused up front, force or not.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from cbtools.errors import BadInput

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_CLOEXEC = getattr(os, "O_CLOEXEC", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)
_TOKEN = r"[0-9a-f]{16}"


def partial_path(path: str | os.PathLike, token: str | None = None) -> Path:
    """The temporary name `OUT.<token>.partial` (a fresh random token when none is given).

    Only the name: `AtomicFile` is what creates such a file safely.
    """
    path = Path(path)
    return path.with_name(f"{path.name}.{token or secrets.token_hex(8)}.partial")


def partials(path: str | os.PathLike) -> list[Path]:
    """The temporary files of writers of `path` that are still on disk (live or dead)."""
    path = Path(path)
    pattern = re.compile(re.escape(path.name) + rf"\.{_TOKEN}\.partial")
    parent = path.parent if str(path.parent) else Path(".")
    try:
        names = os.listdir(parent)
    except OSError:
        return []
    return sorted(parent / n for n in names if pattern.fullmatch(n))


def check_target(path: str | os.PathLike, force: bool, *, flag: str = "--force") -> None:
    """BadInput unless `path` is absent, or a regular file and `force` is set."""
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except NotADirectoryError:
        raise BadInput(f"{path}: output directory {path.parent} is not a directory") from None
    except OSError as exc:
        raise BadInput(f"{path}: cannot use this output path ({exc.strerror})") from None
    if stat.S_ISLNK(st.st_mode):
        raise BadInput(f"{path}: output is a symbolic link, and cbtools never writes through "
                       "links; remove the link or choose another output path")
    if stat.S_ISDIR(st.st_mode):
        raise BadInput(f"{path}: is a directory, expected an output file path")
    if not stat.S_ISREG(st.st_mode):
        raise BadInput(f"{path}: output exists and is not a regular file (a device, FIFO or "
                       "socket), so it is never replaced; choose another output path")
    if not force:
        raise BadInput(f"{path}: output exists; pass {flag} to overwrite it")


def remove_stale_partials(path: str | os.PathLike) -> list[Path]:
    """Delete the temporary files of dead writers of `path`; returns what was removed.

    Only regular files named `OUT.<16 hex>.partial`, owned by this user, that no live writer
    holds locked. Links, other people's files and other names are left alone.
    """
    if fcntl is None:
        return []
    removed = []
    for p in partials(path):
        try:
            st = os.lstat(p)
            if not stat.S_ISREG(st.st_mode) or st.st_uid != os.getuid():
                continue
            fd = os.open(p, os.O_RDONLY | _NOFOLLOW | _NONBLOCK | _CLOEXEC)
        except OSError:
            continue
        try:
            fst = os.fstat(fd)
            if (fst.st_dev, fst.st_ino) != (st.st_dev, st.st_ino) or not stat.S_ISREG(fst.st_mode):
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue  # a live writer holds it (or locks are unsupported: keep it)
            now = os.lstat(p)
            if (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino):
                os.unlink(p)
                removed.append(p)
        except OSError:
            continue
        finally:
            os.close(fd)
    return removed


def _create_partial(path: Path) -> tuple[Path, int]:
    """A new, exclusively created, locked temporary file next to `path`: (its path, fd)."""
    for _ in range(64):
        tmp = partial_path(path)
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _NOFOLLOW | _CLOEXEC, 0o644)
        except FileExistsError:
            continue
        except OSError as exc:
            raise BadInput(f"{path}: cannot write the output ({exc.strerror})") from None
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)  # a cleaner took it for a dead writer's and is removing it
                continue
            except OSError:
                pass  # no locks on this filesystem: the file is still ours alone
        try:
            same = os.path.samestat(os.lstat(tmp), os.fstat(fd))
        except OSError:
            same = False
        if same:
            return tmp, fd
        os.close(fd)  # removed by a cleaner between create and lock: take another name
    raise BadInput(f"{path}: cannot create a temporary file next to the output")


def _fsync_dir(directory: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY | _CLOEXEC)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def publish(tmp: str | os.PathLike, path: str | os.PathLike, force: bool) -> None:
    """Move the finished `tmp` to `path` by the rules above; `tmp` is gone afterwards."""
    tmp, path = Path(tmp), Path(path)
    lost = BadInput(f"{path}: another process wrote this output while this one ran; "
                    "nothing was overwritten")
    try:
        if not force:
            try:
                os.link(tmp, path)
            except FileExistsError:
                raise lost from None
            except OSError as exc:
                if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP,
                                     errno.ENOSYS, errno.EMLINK):
                    raise BadInput(f"{path}: cannot write the output ({exc.strerror})") from None
                # no hard links on this filesystem (some FUSE/FAT mounts): check, then rename
                if os.path.lexists(path):
                    raise lost from None
                os.rename(tmp, path)
        else:
            try:
                st = os.lstat(path)
            except FileNotFoundError:
                st = None
            if st is not None and not stat.S_ISREG(st.st_mode):
                raise BadInput(f"{path}: something that is not a regular file appeared there "
                               "while this process ran; nothing was overwritten")
            os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
    _fsync_dir(path.parent if str(path.parent) else Path("."))


class AtomicFile:
    """A binary file object for `path` that appears there whole on `commit()`, or not at all.

    >>> with AtomicFile("table.csv", force=False) as f:   # commit on success, abort on error
    ...     f.write(b"a,b\\n")
    """

    def __init__(self, path: str | os.PathLike, *, force: bool = False):
        self.path = Path(path)
        self.force = force
        check_target(self.path, force)
        parent = self.path.parent if str(self.path.parent) else Path(".")
        if not parent.is_dir():
            raise BadInput(f"{self.path}: output directory {parent} does not exist")
        remove_stale_partials(self.path)
        self.partial, fd = _create_partial(self.path)
        self.file: BinaryIO = os.fdopen(fd, "wb")
        self.done = False

    def commit(self) -> Path:
        """Flush to disk and move into place (BadInput if another writer won meanwhile)."""
        if self.done:
            return self.path
        self.done = True
        try:
            self.file.flush()
            os.fsync(self.file.fileno())
        except BaseException as exc:
            self._drop()
            if isinstance(exc, OSError):  # e.g. the disk is full
                raise BadInput(f"{self.path}: cannot write the output ({exc.strerror})") from None
            raise
        try:
            publish(self.partial, self.path, self.force)
        finally:
            self.file.close()  # the lock is held until the name is gone
        return self.path

    def abort(self) -> None:
        """Drop what was written: no output, no temporary file."""
        if not self.done:
            self.done = True
            self._drop()

    def _drop(self) -> None:
        """Remove the temporary file (only if the name still is ours), then close it."""
        try:
            with contextlib.suppress(OSError, ValueError):
                if os.path.samestat(os.lstat(self.partial), os.fstat(self.file.fileno())):
                    os.unlink(self.partial)
        finally:
            with contextlib.suppress(OSError):
                self.file.close()

    def __enter__(self) -> BinaryIO:
        return self.file

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()


@contextlib.contextmanager
def staged_path(path: str | os.PathLike, *, force: bool = False) -> Iterator[Path]:
    """A path for a library that opens its output by name itself (rerun's .rrd writer).

    The path lies in a new private directory (mode 0700) next to `path`, so nothing can be
    planted there; on a clean exit the file is published by the rules above.
    """
    path = Path(path)
    check_target(path, force)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise BadInput(f"{path}: output directory {parent} does not exist")
    try:
        folder = Path(tempfile.mkdtemp(prefix=f"{path.name}.", suffix=".partial", dir=parent))
    except OSError as exc:
        raise BadInput(f"{path}: cannot write the output ({exc.strerror})") from None
    try:
        tmp = folder / path.name
        yield tmp
        if not tmp.is_file() or tmp.is_symlink():
            raise RuntimeError(f"nothing was written to {tmp}")
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        publish(tmp, path, force)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def write_bytes(path: str | os.PathLike, data: bytes, *, force: bool = True) -> None:
    """Replace `path` with `data` atomically (used for small records such as cache entries)."""
    with AtomicFile(path, force=force) as f:
        f.write(data)
