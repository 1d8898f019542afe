"""One process per run folder: an exclusive advisory lock on ``FOLDER/.lock``.

Two ``macronav train --resume`` (or ``pretrain``) processes on one folder would interleave their checkpoints, logs
and replay files, and a resume would then pair a state with another process's data. The lock is ``flock`` on a file
in the folder: the kernel drops it when its holder exits, however it exits, so a killed run never leaves a stale
lock behind and the next resume needs no clean-up. The holder's pid is written into the file only to name it in the
error. Where ``fcntl`` does not exist (Windows) the lock is a no-op.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

LOCK_NAME = ".lock"


class RunFolderBusy(BlockingIOError):
    """Another live process holds the run folder's lock."""


class RunLock:
    """Holds ``folder/.lock`` exclusively from construction until :meth:`release` (or the process ends).

    The folder must exist. A ``.lock`` that is not a regular file (a symlink, a folder) is refused rather than
    followed, so a planted link cannot make the run overwrite another file with its pid.
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self._fd: int | None = None
        self.acquire()

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> None:
        """Takes the lock (no-op when already held); raises :class:`RunFolderBusy` when another process has it."""
        if self._fd is not None or fcntl is None:
            return
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
        try:
            fd = os.open(self.path, flags, 0o644)
        except OSError as exc:
            raise OSError(exc.errno, f"cannot open the run folder's lock file ({exc.strerror}; it must be a "
                          "regular file)", str(self.path)) from None
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                raise OSError(f"{self.path}: the run folder's lock file must be a regular file")
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
                who = f" (pid {holder})" if holder.isdigit() else ""
                raise RunFolderBusy(f"{self.folder} is in use by another running process{who}: one run per folder; "
                                    "wait for it to stop, or choose another --out") from None
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        except BaseException:
            os.close(fd)
            raise
        self._fd = fd

    def release(self) -> None:
        """Drops the lock (no-op when not held). The file stays: removing it would race with the next holder."""
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)

    def __enter__(self) -> RunLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def __del__(self) -> None:
        try:
            self.release()
        except Exception:  # noqa: BLE001 - interpreter shutdown: the kernel drops the lock anyway
            pass
