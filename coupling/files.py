"""Files that are whole or absent: shared permissions and the temporaries of killed processes.

The run folders (:mod:`llpmodel.coupling.run.output`), the mesh cache
(:mod:`llpmodel.coupling.llp.mesh`), the chemistry recordings and the checkpoints write under a
temporary name owned by this process and rename it into place; these helpers give the result the
user's permissions and clear what a killed process left.  This module imports nothing of the
package: every layer may use it.
"""

from __future__ import annotations

import os
import shutil
import socket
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
