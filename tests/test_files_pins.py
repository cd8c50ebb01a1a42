"""Pins of coupling/files.py's issue-36 code on hand-made folders in ``tmp_path``: the claim on a run
folder (a second run of it refused in one line naming the holder, the races with a run leaving),
the cleanup of a stopped study's orphans, why a folder cannot be written, and the one line of a
failed write or cache entry."""

from __future__ import annotations

import errno
import fcntl
import os
import socket
import subprocess
from pathlib import Path

import pytest

from llpmodel.coupling.files import WriteError, claim, remove_orphans_under, uncached, unwritable, write_error

HOST = socket.gethostname()


@pytest.fixture(autouse=True)
def bounded_locks(monkeypatch) -> list[int]:
    """The descriptors locked in a test, which fails past a dozen: a claim locks once, twice if a run
    leaving raced it, and one that retried without end would hold the suite until its timeout."""
    real, locked = fcntl.flock, []

    def flock(fd: int, operation: int) -> None:
        locked.append(fd)
        if len(locked) > 12:
            raise AssertionError("the claim retries without end")
        real(fd, operation)

    monkeypatch.setattr(fcntl, "flock", flock)
    return locked


def holder_line() -> str:
    return f"pid {os.getpid()} on {HOST}\n"


def refusal(target: Path, holder: str) -> str:
    return (f"{target} is being written by another run ({holder}); "
            "wait for it to end, or write this run elsewhere")


def test_a_run_folder_is_claimed_at_the_first_lock_and_a_second_claim_is_refused(tmp_path: Path,
                                                                                 bounded_locks: list[int]) -> None:
    """The claim is a lock file beside the target holding the run's pid and host; a second claim of
    the target meanwhile, even from this process, is refused naming that holder; on leaving the
    lock file is removed and the target can be claimed again."""
    target, lock = tmp_path / "wt", tmp_path / ".wt.lock"
    with claim(target):
        assert lock.read_text() == holder_line() and len(bounded_locks) == 1
        with pytest.raises(WriteError) as refused:
            with claim(target):
                pass
        assert refused.value.errno == errno.EBUSY
        assert str(refused.value) == refusal(target, holder_line().strip())
        assert lock.read_text() == holder_line()            # the refused run touched nothing
    assert not lock.exists() and not target.exists()
    with claim(target):
        assert lock.read_text() == holder_line()


def test_a_claim_makes_the_folders_its_target_lies_in(tmp_path: Path) -> None:
    target = tmp_path / "new" / "out" / "wt"
    with claim(target):
        assert (tmp_path / "new" / "out" / ".wt.lock").read_text() == holder_line()
    assert [p.name for p in target.parent.iterdir()] == []


def refused_by_a_lock_holding(tmp_path: Path, line: bytes) -> WriteError:
    """The refusal of a claim of ``wt`` while another holds its lock file, which holds ``line``."""
    fd = os.open(tmp_path / ".wt.lock", os.O_RDWR | os.O_CREAT, 0o666)
    try:
        os.write(fd, line)
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(WriteError) as refused:
            with claim(tmp_path / "wt"):
                pass
    finally:
        os.close(fd)
    return refused.value


def test_a_lock_held_before_its_holder_wrote_its_line_is_refused_as_starting(tmp_path: Path) -> None:
    assert str(refused_by_a_lock_holding(tmp_path, b"")) == refusal(tmp_path / "wt", "starting")


def test_a_refusal_shows_at_most_200_bytes_of_what_the_lock_file_holds(tmp_path: Path) -> None:
    """The holder enters the refusal as the lock file holds it, cut at 200 bytes: a host name longer
    than Linux allows (another system's, over a shared folder) or a file that is no llp lock keeps
    the refusal a short line."""
    refused = refused_by_a_lock_holding(tmp_path, b"pid 7 on " + b"h" * 300 + b"\n")
    assert str(refused) == refusal(tmp_path / "wt", "pid 7 on " + "h" * 191)


def test_the_line_a_killed_run_left_is_emptied_before_this_run_writes_its_own(tmp_path: Path, monkeypatch) -> None:
    """A killed run's lock file keeps its line (the kernel drops only its lock): the next run empties
    it before writing its own, so that a run refused in between is told the holder is starting, not
    a piece of the dead run's line."""
    target, lock = tmp_path / "wt", tmp_path / ".wt.lock"
    lock.write_text("pid 4194304 on a-host-that-ran-here-before\n")
    real_write, refusals = os.write, []

    def write(fd: int, data: bytes) -> int:
        if data.startswith(b"pid ") and not refusals:         # another run tries just now
            with pytest.raises(WriteError) as refused:
                with claim(target):
                    pass
            refusals.append(str(refused.value))
        return real_write(fd, data)

    monkeypatch.setattr(os, "write", write)
    with claim(target):
        assert lock.read_text() == holder_line()
    assert refusals == [refusal(target, "starting")]


def test_the_lock_file_has_the_umasks_permissions_and_is_never_executable(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        with claim(tmp_path / "wt"):
            mode = (tmp_path / ".wt.lock").stat().st_mode & 0o777
    finally:
        os.umask(old)
    assert mode == 0o644


def test_a_lock_file_removed_by_the_run_before_leaving_is_claimed_anew(tmp_path: Path, monkeypatch,
                                                                       bounded_locks: list[int]) -> None:
    """The run before removes its lock file on leaving, possibly just after this run opened it: this
    run's lock is then on a removed file, which keeps out no one, so it claims a new one."""
    target, lock = tmp_path / "wt", tmp_path / ".wt.lock"
    lock.write_text("pid 1 on leaving\n")
    locked = fcntl.flock

    def flock(fd: int, operation: int) -> None:
        locked(fd, operation)
        if len(bounded_locks) == 1:
            lock.unlink()                                      # the run before leaves

    monkeypatch.setattr(fcntl, "flock", flock)
    with claim(target):
        assert lock.read_text() == holder_line() and len(bounded_locks) == 2
        with pytest.raises(WriteError) as refused:
            with claim(target):
                pass
    assert str(refused.value) == refusal(target, holder_line().strip())


def test_a_lock_file_replaced_by_a_third_run_meanwhile_refuses_this_one(tmp_path: Path, monkeypatch,
                                                                        bounded_locks: list[int]) -> None:
    """The run before leaves just after this run opened its lock file, and a third run claims anew
    first: this run, locked on the removed file, must see the file it locked is no longer the claim,
    and be refused by the third run's."""
    target, lock = tmp_path / "wt", tmp_path / ".wt.lock"
    lock.write_text("pid 1 on leaving\n")
    locked, third = fcntl.flock, []

    def flock(fd: int, operation: int) -> None:
        locked(fd, operation)
        if len(bounded_locks) == 1:
            lock.unlink()                                      # the run before leaves
            third.append(os.open(lock, os.O_RDWR | os.O_CREAT, 0o666))
            os.write(third[0], b"pid 3 on third\n")
            locked(third[0], fcntl.LOCK_EX | fcntl.LOCK_NB)

    monkeypatch.setattr(fcntl, "flock", flock)
    try:
        with pytest.raises(WriteError) as refused:
            with claim(target):
                pass
    finally:
        os.close(third[0])
    assert str(refused.value) == refusal(target, "pid 3 on third")
    assert lock.read_text() == "pid 3 on third\n"             # the third run's claim stays


def test_a_lock_file_removed_during_the_run_does_not_fail_its_end(tmp_path: Path) -> None:
    """Someone clearing the folder's dot files meanwhile must not turn a finished run into an error."""
    with claim(tmp_path / "wt"):
        (tmp_path / ".wt.lock").unlink()
    assert list(tmp_path.iterdir()) == []


def dead_pid() -> int:
    child = subprocess.Popen(["true"])
    child.wait()
    return child.pid


def test_a_stopped_studys_orphans_are_removed_anywhere_under_it_and_nothing_else(tmp_path: Path) -> None:
    """The temporaries ``.<name>.<host>-<pid>.<random>.partial`` of dead pids of this host go, at any
    depth; a live pid's, another host's, and a hidden ``.partial`` of no pid (replaced_together's of
    a file named 7) stay, and none of them is an error."""
    dead = dead_pid()
    runs = tmp_path / "study" / "runs"
    runs.mkdir(parents=True)
    orphans = [runs / f".wt.{HOST}-{dead}.abc.partial", tmp_path / f".study.{HOST}-{dead}.def.partial"]
    orphans[0].mkdir()
    (orphans[0] / "fields.h5").write_text("half")
    orphans[1].write_text("half")
    kept = [runs / f".wt.{HOST}-{os.getpid()}.ghi.partial",        # this live process's own
            runs / f".wt.elsewhere-{dead}.jkl.partial",              # another host's
            runs / ".7.partial"]
    for k in kept:
        k.write_text("keep")
    remove_orphans_under(tmp_path)
    assert not any(o.exists() for o in orphans) and all(k.exists() for k in kept)


@pytest.fixture
def as_owner(monkeypatch) -> None:
    """os.access answered from the owner's permission bits, as a user sees them: root passes every
    permission check, and the suite may run as root."""
    def access(path: Path, mode: int) -> bool:
        try:
            bits = (os.stat(path).st_mode >> 6) & 0o7
        except OSError:
            return False
        return bits & mode == mode

    monkeypatch.setattr(os, "access", access)


def test_why_a_folder_cannot_be_written_or_none(tmp_path: Path, as_owner) -> None:
    """Each answer of unwritable(), on folders as the command line gets them: existing or not, and
    missing at more than one level, under a writable folder, a read-only one or a file."""
    (tmp_path / "file").write_text("")
    (tmp_path / "ro").mkdir()
    (tmp_path / "ro").chmod(0o555)
    try:
        assert unwritable(tmp_path) is None
        assert unwritable(tmp_path / "file") == "exists and is not a folder"
        assert unwritable(tmp_path / "ro") == "is not writable"
        assert unwritable(tmp_path / "new" / "out" / "runs") is None
        ro, file = tmp_path / "ro", tmp_path / "file"
        assert unwritable(ro / "new" / "runs") == f"cannot be created ({ro} is not a writable folder)"
        assert unwritable(file / "new" / "runs") == f"cannot be created ({file} is not a writable folder)"
    finally:
        (tmp_path / "ro").chmod(0o755)


def test_a_folder_that_can_be_read_but_not_entered_is_not_writable(tmp_path: Path, as_owner) -> None:
    """Writing in a folder takes both write and search permission."""
    (tmp_path / "noexec").mkdir()
    (tmp_path / "noexec").chmod(0o666)
    try:
        assert unwritable(tmp_path / "noexec") == "is not writable"
        noexec = tmp_path / "noexec"
        assert unwritable(noexec / "new" / "runs") == f"cannot be created ({noexec} is not a writable folder)"
    finally:
        (tmp_path / "noexec").chmod(0o755)


def test_a_failed_write_is_one_line_naming_the_path_the_error_and_what_was_kept() -> None:
    """The path the system named is added only if it is another than the one the line is about."""
    where = Path("/data/out/wt")
    full = write_error(OSError(errno.ENOSPC, "ignored", "/data/out/.wt.partial/fields.h5"), where, "the run was not written")
    assert isinstance(full, OSError) and full.errno == errno.ENOSPC
    assert str(full) == (f"/data/out/wt: {os.strerror(errno.ENOSPC)} (ENOSPC at /data/out/.wt.partial/fields.h5); "
                         "the run was not written")
    assert str(write_error(OSError(errno.EIO, "ignored"), where, "kept")) == f"/data/out/wt: {os.strerror(errno.EIO)} (EIO); kept"
    assert str(write_error(OSError(errno.EROFS, "ignored", str(where)), where, "kept")) == (
        f"/data/out/wt: {os.strerror(errno.EROFS)} (EROFS); kept")
    assert str(write_error(OSError(9999, "ignored"), str(where), "kept")) == f"/data/out/wt: {os.strerror(9999)} (9999); kept"


def test_a_cache_entry_not_written_is_one_line_on_stderr(capsys) -> None:
    path = Path("/cache/mesh-abc.npz")
    uncached(OSError(errno.ENOSPC, "ignored", "/cache/.mesh-abc.npz.tmp"), path)
    uncached(OSError(errno.EIO, "ignored"), path)
    uncached(OSError(errno.EROFS, "ignored", str(path)), path)
    assert capsys.readouterr().err == (
        f"llp: /cache/mesh-abc.npz: not cached: {os.strerror(errno.ENOSPC)} (ENOSPC at /cache/.mesh-abc.npz.tmp); "
        "the run goes on without it\n"
        f"llp: /cache/mesh-abc.npz: not cached: {os.strerror(errno.EIO)} (EIO); the run goes on without it\n"
        f"llp: /cache/mesh-abc.npz: not cached: {os.strerror(errno.EROFS)} (EROFS); the run goes on without it\n")
