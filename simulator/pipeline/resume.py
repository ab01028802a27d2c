"""Continuing a run from its last complete frame (`simulate scene --resume`): what the file must hold, cutting a
torn frame off, and the summary's running totals rebuilt from the observables.

Each frame stores the state in the original particle order (positions, velocities, densities), the solver's slot
order and the gradient correction its next step uses (output/writer.py). Loaded back into the solver's slots, the next
steps repeat the uninterrupted run's, bit for bit on the CPU: the counting sort keeps the slot order within a
cell, and that order sets the order of every sum. On CUDA the sort's atomics order each cell anew in every run,
so a resumed run differs from an uninterrupted one as two uninterrupted runs differ from each other.

Nothing is changed in the file until every check has passed: a refused resume loses nothing.
"""

from __future__ import annotations

import dataclasses
import difflib
from pathlib import Path

import h5py
import numpy as np

from foundation.errors import InputFileError, OptionError

from ..output.runfile import live_rows, open_run, whole_frames
from ..output.writer import FLOW_OBSERVABLES, OBSERVABLES

FLUID = "particles/fluid"
#: the groups holding one row per frame; every other group with a step dataset holds samples (sph/observe.py)
FRAME_GROUPS = tuple(f"{FLUID}/{name}" for name in ("position", "velocity", "density", "pressure", "solver_order")) \
    + tuple(f"observables/{name}" for name in OBSERVABLES)
#: those of a run with emitters or sinks (writer.FLOW_OBSERVABLES), per frame as well
FLOW_GROUPS = tuple(f"observables/{name}" for name in FLOW_OBSERVABLES)


@dataclasses.dataclass
class Checkpoint:
    """The last complete frame of a run (index frames − 1) and what continuing from it needs."""

    path: Path
    frames: int
    time: float
    step: int
    position: np.ndarray
    velocity: np.ndarray
    density: np.ndarray
    order: np.ndarray
    gradient_scale: float
    start: dict  # frame 0's diagnostics: the energy budget's reference
    last: dict  # the last complete frame's diagnostics
    worst: dict  # the summary's maxima and sums over frames 1 … frames − 1
    attributes: dict

    @property
    def last_frame(self) -> int:
        return self.frames - 1


def check_run(path: Path, scene) -> Checkpoint:
    """The checkpoint of the run at `path` made from `scene` (with the same --set), read without changing the file.
    Raises OptionError (no run there, another scene, a file from before resume) or InputFileError (not a run)."""
    path = Path(path)
    if not path.exists():
        raise OptionError(f"--resume: {path} does not exist (no run to continue); leave out --resume to start it")
    run = open_run(path)
    stored = run.attributes.get("scene_text", "")
    if _resolved(stored) != _resolved(scene.text):
        raise OptionError(f"--resume: {path} was made from another scene: {_first_difference(stored, scene.text)}; "
                          "resume with the scene and --set the run started with, or pass --overwrite to start again")
    try:
        with h5py.File(path, "r", locking=False) as f:
            missing = [g for g in FRAME_GROUPS if g not in f]
            if missing:
                raise OptionError(f"--resume: {path} cannot be continued: it lacks /{missing[0]} (written by a "
                                  "voxsph before runs stored their solver state); pass --overwrite to start again")
            flows = all(g in f for g in FLOW_GROUPS)
            frames = complete_frames(f)
            if frames == 0:
                raise OptionError(f"--resume: {path} holds no complete frame; pass --overwrite to start again")
            k = frames - 1
            fluid = f[FLUID]
            names = OBSERVABLES + (FLOW_OBSERVABLES if flows else ())
            diag = {name: f[f"observables/{name}/value"][:frames] for name in names}
            checkpoint = Checkpoint(
                path=path, frames=frames, time=float(fluid["position/time"][k]), step=int(fluid["position/step"][k]),
                position=fluid["position/value"][k], velocity=fluid["velocity/value"][k],
                density=fluid["density/value"][k], order=fluid["solver_order/value"][k],
                gradient_scale=float(diag["gradient_scale"][k]),
                start={name: float(values[0]) for name, values in diag.items()},
                last={name: float(values[k]) for name, values in diag.items()},
                worst=running_totals(diag), attributes=run.attributes)
    except (OSError, KeyError, IndexError) as exc:
        raise InputFileError(f"{path}: the run's frames cannot be read ({exc}); pass --overwrite to start again") \
            from None
    live = checkpoint.order[checkpoint.order >= 0]  # emitters: the slots beyond the live particles hold -1
    if not (len(np.unique(live)) == len(live) and np.all(live < run.particles)
            and np.array_equal(np.sort(live), np.flatnonzero(live_rows(checkpoint.position)))):
        raise InputFileError(f"{path}: frame {k}'s solver_order is not a permutation of its "
                             f"{len(live):,} particles (a damaged file); pass --overwrite to start again")
    checkpoint.order = live
    return checkpoint


def check_setup(checkpoint: Checkpoint, vox_key: str, particles: int, dt: float, options: dict) -> None:
    """Refuse (OptionError) a continuation whose voxel boundary, particle count, time step or run options
    (options: {"neighbors": …, "collision": …}) differ from the run's."""
    attrs = checkpoint.attributes
    where = f"--resume: {checkpoint.path}"
    for name, value in options.items():
        if attrs.get(name) not in (None, value):
            raise OptionError(f"{where} ran with --{name} {attrs[name]}, not {value}: give --{name} {attrs[name]} "
                              "to continue it")
    if attrs.get("vox_key") and attrs["vox_key"] != vox_key:
        raise OptionError(f"{where} ran against another voxel boundary (key {attrs['vox_key']}, now {vox_key}: a "
                          "mesh of the scene changed); pass --overwrite to start again")
    if int(checkpoint.position.shape[0]) != particles:
        raise OptionError(f"{where} holds {checkpoint.position.shape[0]:,} particles, the scene needs room for "
                          f"{particles:,} now (its [[fluid]] blocks, and what its emitters let in by the end time); "
                          "pass --overwrite to start again")
    if attrs.get("dt") is not None and float(attrs["dt"]) != dt:
        raise OptionError(f"{where} stepped dt = {float(attrs['dt']):.6g} s, the scene gives {dt:.6g} s now; "
                          "pass --overwrite to start again")


def complete_frames(f: h5py.File) -> int:
    """Frames written whole: the writer's mark, and no more than every per-frame dataset holds."""
    groups = FRAME_GROUPS + tuple(g for g in FLOW_GROUPS if g in f)
    return whole_frames(f, [f[f"{group}/{key}"].shape[0] for group in groups for key in ("value", "time", "step")])


def running_totals(diag: dict) -> dict:
    """The summary's maxima and sums over frames 1 … (run.py's `worst`), from the stored per-frame diagnostics."""
    later = {name: values[1:] for name, values in diag.items()}

    def peak(name):  # as run.py's totals, which start at 0
        return max(0.0, float(np.max(later[name]))) if len(later[name]) else 0.0

    return {"max_density_error": peak("max_density_error"), "max_compression": peak("max_compression"),
            "max_expansion": peak("max_expansion"), "inside_solid": int(peak("inside_solid")),
            "wall_contacts": int(np.sum(later["wall_contacts"])), "rescued": int(np.sum(later["rescued"])),
            "energy_gain": peak("energy_change"),
            "energy_change": float(later["energy_change"][-1]) if len(later["energy_change"]) else 0.0}


def cut(checkpoint: Checkpoint) -> None:
    """Drop everything after the checkpoint: per-frame rows beyond it, samples from its step on (the continued
    run takes them again: a frame's samples are those of the steps it advanced over, the last state's sample is
    taken at the end)."""
    with h5py.File(checkpoint.path, "a", locking=False) as f:
        groups = []
        f.visititems(lambda name, item: groups.append(name) if isinstance(item, h5py.Group) and "step" in item
                     and isinstance(item["step"], h5py.Dataset) else None)
        for group in groups:
            steps = f[f"{group}/step"]
            per_frame = group in FRAME_GROUPS or group in FLOW_GROUPS
            keep = checkpoint.frames if per_frame else int(np.searchsorted(steps[:], checkpoint.step))
            for key in ("value", "time", "step"):
                if key in f[group] and f[group][key].shape[0] > keep:
                    f[group][key].resize(keep, axis=0)
        f.attrs["frames_complete"] = checkpoint.frames


def _resolved(text: str) -> str:
    """A scene's text without the line naming its --set overrides (load_scene writes it first, in the order they
    were given; the resolved scene below it holds their values): the same overrides in another order are the same
    run."""
    first, _, rest = text.partition("\n")
    return rest if first.startswith("# ") and " with " in first else text


def _first_difference(stored: str, current: str) -> str:
    for line in difflib.unified_diff(stored.splitlines(), current.splitlines(), lineterm="", n=0):
        if line[:1] in "+-" and not line.startswith(("+++", "---")) and line[1:].strip():
            return f"the run has {line[1:].strip()!r}" if line[0] == "-" else f"the scene now has {line[1:].strip()!r}"
    return "the stored scene text differs"
