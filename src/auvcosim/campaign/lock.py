"""One client per campaign folder: an exclusive lock on ``DIR/.lock`` naming its holder.

The lock is ``fcntl.flock`` on ``DIR/.lock``, held for as long as the client
runs; the file says who holds it (host, PID, start time) so that a second
client can be refused with a message naming them. The kernel releases a flock
when its process ends, however it ends, so the lock of a killed client is
stale the moment it dies and the next client takes it over; the holder line
it left behind is then overwritten.

Network file systems: on Linux, ``flock`` on NFS is sent to the server as a
POSIX byte-range lock (NFSv4 natively, NFSv3 through ``lockd``), so two clients
on two hosts exclude each other as long as the mount supports locking. A
mount with ``nolock`` (or a server without a lock manager) makes ``flock``
purely local or fails it with ``ENOLCK``; the latter is refused with a message
(use a local folder or a mount with locking). A lock held by a host that
crashed is released by the NFS server when that host's lease expires
(NFSv4: about 90 s).
"""

from __future__ import annotations

import errno
import json
import os
import socket
import time
from pathlib import Path

__all__ = ["FolderLock", "FolderLocked", "LOCK_NAME", "in_use"]

LOCK_NAME = ".lock"


class FolderLocked(RuntimeError):
    """Another client holds the folder's lock (or the folder's file system cannot lock)."""


def _holder(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        info = json.loads(os.read(fd, 4096).decode("utf-8"))
        return f"host {info.get('host', '?')}, PID {info.get('pid', '?')} (since {info.get('since', '?')})"
    except (OSError, ValueError, AttributeError):
        return "a client that has not yet written its host and PID"


class FolderLock:
    """Exclusive lock of a campaign folder; a context manager.

    Parameters
    ----------
    folder : path-like
        An existing folder.
    what : str
        What the holder is doing, written into the lock file (e.g. ``"campaign run"``).

    Raises
    ------
    FolderLocked
        If another process holds it: the message names its host and PID.
    """

    def __init__(self, folder, what: str = "campaign"):
        import fcntl

        self.path = Path(folder) / LOCK_NAME
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
        try:
            self.fd: int | None = os.open(self.path, flags, 0o644)
        except OSError as exc:
            raise FolderLocked(f"{self.path}: cannot open the folder's lock file ({exc.strerror})") from None
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = _holder(self.fd)
            os.close(self.fd)
            self.fd = None
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise FolderLocked(
                    f"{Path(folder)}: another client is using this campaign folder ({holder}); "
                    "wait for it to finish or stop it, then run the command again"
                ) from None
            raise FolderLocked(
                f"{self.path}: the folder's file system cannot lock files ({exc.strerror}); "
                "use a local folder or a mount with locking"
            ) from None
        info = {"host": socket.gethostname(), "pid": os.getpid(), "what": what,
                "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}  # fmt: skip
        data = (json.dumps(info) + "\n").encode("utf-8")
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, data, 0)

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.ftruncate(self.fd, 0)  # a released lock names nobody
        except OSError:
            pass
        os.close(self.fd)  # closing the descriptor releases the flock
        self.fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


def in_use(folder) -> bool:
    """True if a client holds the lock of ``folder`` now (readers use it to tell a write in progress)."""
    import fcntl

    try:
        fd = os.open(Path(folder) / LOCK_NAME, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False
