"""Files that are whole or absent: shared permissions, the temporaries of killed processes, the claim
on a run folder and the one line of a write that failed.

The run folders (:mod:`llpmodel.coupling.run.output`), the mesh cache
(:mod:`llpmodel.coupling.llp.mesh`), the chemistry recordings and the checkpoints write under a
temporary name owned by this process and rename it into place; these helpers give the result the
user's permissions and clear what a killed process left.  A run folder is written by one run at a
time (:func:`claim`), and a write that fails (a full disk, a read-only folder) ends in one line
naming the path (:class:`WriteError`).  This module imports nothing of the package: every layer may
use it.
"""

from __future__ import annotations

import errno
import fcntl
import os
import shutil
import socket
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def umask() -> int:
    """The process's umask, read without changing it where Linux tells it (/proc), else by setting
    and restoring it."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def shared(path: Path | int, folder: bool = False) -> None:
    """Give ``path`` (or an open file descriptor) the permissions the user's umask gives a new file
    or folder. tempfile makes its files 0600 and folders 0700, so on a shared cluster no colleague
    could read a run folder, a cached mesh or a chemistry recording."""
    mode = (0o777 if folder else 0o666) & ~umask()
    if isinstance(path, int):
        os.fchmod(path, mode)
    else:
        os.chmod(path, mode)


def owned_prefix(target: Path) -> str:
    """The name prefix of a temporary beside ``target`` owned by this process (see :func:`remove_orphans`)."""
    return f".{target.name}.{socket.gethostname()}-{os.getpid()}."


def remove_orphans(target: Path, suffix: str) -> None:
    """Remove the temporaries of ``target`` (named ``owned_prefix(target) + ... + suffix``) left by
    processes of this host that were killed; a live process keeps its own."""
    mine = f".{target.name}.{socket.gethostname()}-"
    for tmp in target.parent.glob(f".{target.name}.*{suffix}"):
        pid = tmp.name[len(mine):].split(".")[0] if tmp.name.startswith(mine) else ""
        if not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            if tmp.is_dir():
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                tmp.unlink(missing_ok=True)
        except PermissionError:
            pass                     # alive, another user's


def remove_orphans_under(root: Path, suffix: str = ".partial") -> None:
    """:func:`remove_orphans` for every temporary of this host's processes anywhere under ``root``:
    what the workers of a stopped study, killed in their runs, left in its folders."""
    mine = f".{socket.gethostname()}-"
    for tmp in root.rglob(f".*{suffix}") if root.is_dir() else ():
        name, _, rest = tmp.name[1:].rpartition(mine)
        if name and rest.split(".")[0].isdigit():
            remove_orphans(tmp.with_name(name), suffix)


def unwritable(folder: Path) -> str | None:
    """Why ``folder`` cannot hold what llp writes (None if it can): it must be a writable folder, or one
    that can be made under a writable folder."""
    if folder.exists():
        if not folder.is_dir():
            return "exists and is not a folder"
        return None if os.access(folder, os.W_OK | os.X_OK) else "is not writable"
    parent = folder.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot be created ({parent} is not a writable folder)"
    return None


class WriteError(OSError):
    """A file or folder llp needs that it cannot have: a full disk, a read-only or missing folder, an I/O
    error, a run folder another run is writing.  Its text is the one line the command prints; it is an
    OSError, with the failure's errno, so that the API's callers may catch it as one."""

    def __str__(self) -> str:
        return self.strerror


def write_error(err: OSError, where: Path | str, outcome: str) -> WriteError:
    """``err`` (with an errno) as one line: ``where`` it happened, the errno's text and name, the path
    the system named if another, and ``outcome`` (what was kept and what was not)."""
    code = errno.errorcode.get(err.errno, str(err.errno))
    at = f" at {err.filename}" if err.filename is not None and str(err.filename) != str(where) else ""
    return WriteError(err.errno, f"{where}: {os.strerror(err.errno)} ({code}{at}); {outcome}")


def uncached(err: OSError, path: Path) -> None:
    """Say in one line on stderr that ``path`` (a cache entry) could not be written, for ``err``: a cache
    only saves time, so a run never fails for it (its temporary is removed, no torn entry is left)."""
    code = errno.errorcode.get(err.errno, str(err.errno))
    at = f" at {err.filename}" if err.filename is not None and str(err.filename) != str(path) else ""
    sys.stderr.write(f"llp: {path}: not cached: {os.strerror(err.errno)} ({code}{at}); the run goes on without it\n")


@contextmanager
def claim(target: Path) -> Iterator[None]:
    """Hold ``target`` (a run folder, written or not) for this run alone until leaving; a second run of
    it meanwhile, in this process or another, is refused at once (:class:`WriteError`, EBUSY).

    The claim is an exclusive ``flock`` on ``.<name>.lock`` beside ``target``, held on an open file
    for the whole run: the kernel releases it when the process ends, however it ends, so a killed
    run leaves no claim in the way (at most the empty file, which the next run takes).  The file is
    removed on leaving; a run that opened it just before is told by the file's inode that it locked a
    removed file, and claims anew.
    """
    lock = target.with_name(f".{target.name}.lock")
    target.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip()
            os.close(fd)
            raise WriteError(errno.EBUSY, f"{target} is being written by another run ({holder or 'starting'}); "
                                          "wait for it to end, or write this run elsewhere") from None
        except BaseException:
            os.close(fd)
            raise
        try:
            held = os.stat(lock)
        except FileNotFoundError:
            held = None
        mine = os.fstat(fd)
        if held is not None and (held.st_dev, held.st_ino) == (mine.st_dev, mine.st_ino):
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode())
        yield
    finally:
        lock.unlink(missing_ok=True)
        os.close(fd)
