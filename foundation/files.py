"""Files written so that no reader ever sees half of one, and locks that let processes share a folder."""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
from pathlib import Path


def _umask() -> int:
    umask = os.umask(0)  # the only way to read it is to set it: once, at import, before any thread writes files
    os.umask(umask)
    return umask


_UMASK = _umask()


def default_file_mode() -> int:
    """The mode a plain open() would give a new file (0o666 less the umask, as at import): mkstemp's 0o600 would
    hide results from the user's group and from other accounts reading a shared cache."""
    return 0o666 & ~_UMASK


def write_atomic(path: Path, data: bytes) -> None:
    """Write to a temporary file beside `path`, then rename: no partial file ever carries the final name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            os.fchmod(handle.fileno(), default_file_mode())
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def file_lock(directory: Path, key: str):
    """Exclusive lock on <directory>/<key>.lock: a second process asking for the same key waits until the first
    is done (a voxel file built once, a batch case run once)."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / f"{key}.lock", "a+") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
