"""One writer per run folder: ``acrocur learn`` holds ``RUN/.lock`` while it runs.

The lock is a POSIX record lock (``fcntl.lockf``) on that file. The kernel drops it when the
process ends, however it ends (SIGKILL, a reboot), so a killed run never leaves a stale lock to
clear by hand; and it belongs to the process, not to the worker processes forked from it, so
an orphaned worker cannot keep a run locked. Readers (``sql``, ``report``, ``query``,
``replay``) take no lock: every file they read is written whole and renamed into place.
"""

from __future__ import annotations

import datetime as dt
import fcntl
import os
import socket
from pathlib import Path

from acrocur.atomic_file import WriteError
from acrocur.run_folder import RunError

LOCK_FILE = ".lock"


class RunLocked(RunError):
    """Another process is writing this run."""


class RunLock:
    """Held for the life of a ``with`` block; raises :class:`RunLocked` if another has it."""

    def __init__(self, run_dir: Path):
        self.path = Path(run_dir) / LOCK_FILE
        self._fd: int | None = None

    def __enter__(self) -> RunLock:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as e:
            raise WriteError(self.path, e) from None
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise RunLocked(
                f"{self.path.parent} is being written by {holder}; wait for it to end (sql, "
                f"report, query and replay work meanwhile), or stop it: it resumes later"
            ) from None
        # Who holds it, for the message above. Closing another descriptor of this file would
        # drop a POSIX lock, so this one descriptor is the only one used.
        now = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
        note = f"acrocur learn (pid {os.getpid()} on {socket.gethostname()}, since {now})"
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, note.encode(), 0)
        except OSError as e:  # a full disk: nothing of the run is written yet
            os.close(fd)
            raise WriteError(self.path, e) from None
        self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            os.ftruncate(self._fd, 0)
            os.close(self._fd)  # closing drops the lock
            self._fd = None
