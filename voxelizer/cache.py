"""Where voxel files are cached, and the lock that lets concurrent processes build each one once.

Location, first that is set: the `cache_dir` argument (`--cache-dir`), $VOXSPH_CACHE, $XDG_CACHE_HOME/voxsph,
~/.cache/voxsph. Files are named by their scene key: <key>.vox.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path

ENV_VAR = "VOXSPH_CACHE"


def cache_dir(explicit=None) -> Path:
    if explicit:
        return Path(explicit)
    if os.environ.get(ENV_VAR):
        return Path(os.environ[ENV_VAR])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "voxsph"


def cached_path(directory: Path, key: str) -> Path:
    return Path(directory) / f"{key}.vox"


@contextlib.contextmanager
def build_lock(directory: Path, key: str):
    """Exclusive lock per key: a second process voxelizing the same scene waits, then finds the file."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / f"{key}.lock", "a+") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
