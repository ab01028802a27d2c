"""Reading a trajectory file back (the layout writer.py writes): its frames, its scene, and its voxel file.

Every reader of runs (render, export) goes through `open_run`, so a missing file, a file that is not HDF5 and
an HDF5 file that is not a voxsph run are told apart in one place, and frame ranges mean the same everywhere.
"""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib
from pathlib import Path

import h5py
import numpy as np

import voxelizer
from foundation.errors import InputFileError, OptionError, RunFileError, VoxFileError
from voxelizer import cache

POSITION = "particles/fluid/position"
#: the per-particle series every run holds: name → the shape of one particle's value
FIELDS = {"position": (3,), "velocity": (3,), "density": ()}


@dataclasses.dataclass(frozen=True)
class Run:
    """A trajectory file's metadata (frames are read on demand by `frame`).

    times: (F,) frame times [s]. attributes: /parameters attributes, JSON values decoded.
    """

    path: Path
    particles: int
    times: np.ndarray
    attributes: dict

    @property
    def frames(self) -> int:
        return len(self.times)

    @property
    def name(self) -> str:
        return self.scene().get("scene", {}).get("name") or self.path.stem

    def scene(self) -> dict:
        """The scene the run was made from, parsed ({} when the file does not hold it)."""
        try:
            return tomllib.loads(self.attributes.get("scene_text", ""))
        except tomllib.TOMLDecodeError:
            return {}

    def frame(self, index: int, fields=("position", "velocity", "density")) -> dict:
        """Frame `index`: position, velocity (N, 3) [m, m/s], density (N,) [kg/m³], float32 (those of `fields`);
        time [s]."""
        try:
            with h5py.File(self.path, "r", locking=False) as f:
                group = f["particles/fluid"]
                values = {name: group[f"{name}/value"][index] for name in fields}
        except (OSError, KeyError) as exc:  # a damaged chunk, a dataset gone since the file was opened
            raise RunFileError(f"{self.path}: frame {index} cannot be read ({exc}); the file is damaged") from None
        return {**values, "time": float(self.times[index]), "index": index}

    def rest_density(self) -> float:
        return float(self.attributes.get("parameters", {}).get("rest_density", 1000.0))


def live_rows(positions: np.ndarray) -> np.ndarray:
    """(N,) bool: the rows of a frame's positions (N, 3) that hold a particle. A run with emitters or sinks stores
    one row per slot of its capacity, NaN for a particle not emitted yet or removed (writer.py)."""
    return np.all(np.isfinite(positions), axis=1)


def open_run(path) -> Run:
    """Open a trajectory file. Raises InputFileError naming what is wrong: missing, not HDF5, not a run, empty."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: no such file" if not path.exists() else f"{path}: is not a file")
    if not h5py.is_hdf5(path):
        raise InputFileError(f"{path}: not an HDF5 file (simulate scene writes runs as .h5)")
    try:
        with h5py.File(path, "r", locking=False) as f:
            if POSITION not in f:
                raise InputFileError(f"{path}: an HDF5 file but not a voxsph run (no /{POSITION})")
            frames, particles = _layout(f, path)
            times = f[f"{POSITION}/time"][:frames]
            attributes = {key: _decode(value) for key, value in f["parameters"].attrs.items()} \
                if "parameters" in f else {}
    except OSError as exc:
        raise InputFileError(f"{path}: cannot read the HDF5 file ({exc})") from None
    if len(times) == 0:
        raise InputFileError(f"{path}: the run holds no frame yet")
    if not np.all(np.isfinite(times)):
        raise RunFileError(f"{path}: /{POSITION}/time holds non-finite times; the file is damaged")
    return Run(path, particles, times, attributes)


def _layout(f: h5py.File, path: Path) -> tuple[int, int]:
    """(frames, particles) of a run whose datasets have the shapes writer.py gives them; RunFileError naming the
    first that does not. Frames: those every series holds whole (a run killed mid-frame holds a torn one more)."""
    lengths = []
    particles = None
    for name, tail in FIELDS.items():
        group = f"particles/fluid/{name}"
        for key in ("value", "time"):
            item = f.get(f"{group}/{key}")
            if not isinstance(item, h5py.Dataset):
                raise RunFileError(f"{path}: /{group}/{key} is missing; a run stores position, velocity and "
                                   "density, each with value and time (the file is damaged or not written by voxsph)")
        value, time = f[f"{group}/value"], f[f"{group}/time"]
        particles = value.shape[1] if particles is None and value.ndim >= 2 else particles
        if value.ndim != 2 + len(tail) or value.shape[2:] != tail or value.shape[1] != particles:
            expected = f"(frames, {particles}{', 3' if tail else ''})"
            raise RunFileError(f"{path}: /{group}/value has shape {value.shape}, expected {expected}; the file is "
                               "damaged")
        if time.ndim != 1:
            raise RunFileError(f"{path}: /{group}/time has shape {time.shape}, expected (frames,)")
        lengths += [value.shape[0], time.shape[0]]
    return whole_frames(f, lengths), int(particles)


def whole_frames(f: h5py.File, lengths: list) -> int:
    """Frames written whole: no more than the writer's mark (`frames_complete`, set last in each append) nor any
    per-frame dataset's length in `lengths` holds."""
    return int(min(lengths + [int(f.attrs.get("frames_complete", min(lengths)))]))


def _decode(value):
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, str) and value[:1] in "{[":
        try:
            return json.loads(value)
        except json.JSONDecodeError:
            return value
    return value.item() if isinstance(value, np.generic) else value


def select_frames(frame: int | None, frames: str | None, count: int, default: str = "last") -> list[int]:
    """Frame indices from --frame N or --frames A:B[:STEP] (Python slice rules: B excluded, negatives count from
    the end, empty parts mean the ends). default: "last" or "all" when neither is given. Raises OptionError."""
    allowed = f"the run has {count} frames (0-{count - 1}; negative counts from the end)"
    if frame is not None and frames is not None:
        raise OptionError("give --frame or --frames, not both")
    if frame is not None:
        if not -count <= frame < count:
            raise OptionError(f"--frame {frame} is out of range: {allowed}")
        return [frame % count]
    if frames is None:
        return [count - 1] if default == "last" else list(range(count))
    match = re.fullmatch(r"\s*(-?\d*)\s*:\s*(-?\d*)\s*(?::\s*(\d*)\s*)?", frames)
    if not match:
        raise OptionError(f"--frames {frames!r}: expected A:B or A:B:STEP (e.g. 0:25, 10:, ::2)")
    start, stop, step = (int(g) if g else None for g in match.groups())
    if step == 0:
        raise OptionError(f"--frames {frames}: STEP must be at least 1")
    for bound in (start, stop):
        if bound is not None and not -count <= bound <= count:
            raise OptionError(f"--frames {frames} is out of range: {allowed}")
    chosen = list(range(count))[slice(start, stop, step)]
    if not chosen:
        raise OptionError(f"--frames {frames} selects no frame: {allowed}")
    return chosen


def find_voxel_file(run: Run, cache_directory=None):
    """The run's voxel grid: the file it names, else the cache entry of its key.

    Returns (grid or None, the file's path or None, a one-line note for the picture)."""
    key = run.attributes.get("vox_key")
    candidates = [Path(run.attributes["vox_path"])] if run.attributes.get("vox_path") else []
    if key:
        candidates.append(cache.cached_path(cache.cache_dir(cache_directory), key))
    for candidate in candidates:
        if candidate.is_file():
            try:
                return voxelizer.load(candidate), candidate, f"boundary: voxel file {candidate.name}"
            except (InputFileError, VoxFileError) as exc:
                return None, candidate, f"voxel file unusable ({exc}); domain box only"
    where = f"key {key}" if key else "the run names none"
    return None, None, f"voxel file not found ({where}); domain box only"


def domain_box(run: Run, grid, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """(lower, upper) [m] of the walls: the voxel grid's, else the scene's domain, else the particles' bounds."""
    if grid is not None:
        lower = np.asarray(grid.origin)
        return lower, grid.upper, "grid"
    domain = run.scene().get("scene", {}).get("domain")
    if domain:
        return np.asarray(domain["min"], float), np.asarray(domain["max"], float), "scene"
    return positions.min(axis=0), positions.max(axis=0), "particles"
