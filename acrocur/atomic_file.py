"""Files written whole or not at all: into a hidden file beside the target, synced, renamed.

Every file acrocur writes into a run folder (batches, models, contexts, ``run.toml``) goes
through :func:`write_atomic`, so a reader, a kill or a reboot finds the old file or the new
one, never a part; a write that fails (a full disk, a read-only folder) leaves nothing behind
and raises :class:`WriteError` naming the file.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path


class WriteError(OSError):
    """A file of the run could not be written; nothing of it was left."""

    def __init__(self, path: Path, cause: OSError):
        super().__init__(cause.errno, cause.strerror or str(cause), str(path))
        self.path = path

    def __str__(self) -> str:
        # pyarrow's "Error writing bytes to file. Detail: [errno 28] No space left on device"
        # says less than the errno's own words
        reason = os.strerror(self.errno) if self.errno else self.strerror
        return f"cannot write {self.path}: {reason}"


def temporary_name(path: Path) -> Path:
    """Where ``path`` is written before its rename (log_files.TEMPORARY matches it)."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Have ``write`` write the file at the path it is given, then put it at ``path``."""
    path = Path(path)
    tmp = temporary_name(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _sync_folder(path.parent)  # the rename itself survives a power cut
    except OSError as e:
        raise WriteError(path, e) from None
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: Path, text: str) -> None:
    write_atomic(path, lambda tmp: tmp.write_text(text))


def _sync_folder(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
