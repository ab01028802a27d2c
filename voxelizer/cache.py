"""Where voxel files are cached, and the lock that lets concurrent processes build each one once.

Location, first that is set: the `cache_dir` argument (`--cache-dir`), $VOXSPH_CACHE, $XDG_CACHE_HOME/voxsph,
~/.cache/voxsph. Files are named by their scene key: <key>.vox.
"""

from __future__ import annotations

import os
from pathlib import Path

from foundation.files import file_lock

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


def build_lock(directory: Path, key: str):
    """Exclusive lock per key: a second process voxelizing the same scene waits, then finds the file."""
    return file_lock(directory, key)
