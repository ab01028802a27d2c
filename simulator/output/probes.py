"""`simulate probes`: a run's probes, gauges and forces read back (or evaluated afterwards on its stored frames),
summarised, exported as CSV and plotted.

A series is {"value": (S, ...), "time": (S,) [s], "step": (S,), "unit": str}, keyed by its path under
/observables ("probes/S1/pressure", "gauges/G1/level", "forces/block/force"; writer.py, sph/observe.py).
"""

from __future__ import annotations

import csv
import io
import math
import tomllib

import h5py
import numpy as np

from foundation import picture
from foundation.errors import InputFileError
from voxelizer.scene import object_names

from ..config import load_observations
from ..config.numerics import NEIGHBORS
from ..sph import observe
from ..sph.params import SimParams
from ..sph.solver import Solver
from . import runfile, statistics

KINDS = ("probes", "gauges", "forces")
#: the quantities `summarise` shows per kind (the CSV holds every one), and whether it shows a vector's components
SHOWN = {"probes": {"pressure": False, "velocity": False}, "gauges": {"level": False},
         "forces": {"force": True, "moment": False}}
PLOTTED = ("pressure", "level", "force")
AXES = "xyz"


def read_series(path) -> dict:
    """Every sampled series of a run file ({} when it has none). Raises InputFileError for a file that is not a
    run."""
    run = runfile.open_run(path)
    out = {}
    with h5py.File(run.path, "r", locking=False) as f:
        for kind in KINDS:
            if f"observables/{kind}" not in f:
                continue
            for name, group in f[f"observables/{kind}"].items():
                for quantity, series in group.items():
                    if isinstance(series, h5py.Group) and "value" in series:
                        out[f"{kind}/{name}/{quantity}"] = {
                            "value": series["value"][:], "time": series["time"][:], "step": series["step"][:],
                            "unit": str(series["value"].attrs.get("unit", ""))}
    return out


def evaluate_on_frames(path, probes_path, *, device=None, cache_directory=None) -> dict:
    """The [[probe]], [[gauge]] and [forces] sections of `probes_path` evaluated on every stored frame of the run
    `path` (one sample per frame, whatever their rate says), with the run's own parameters, voxel file and
    neighbour method: the kernels a run samples with. Raises InputFileError (run or voxel file missing) or
    SceneError (a bad section, a probe in a solid)."""
    run = runfile.open_run(path)
    sections = load_observations(probes_path)
    grid, vox_path, note = runfile.find_voxel_file(run, cache_directory)
    if grid is None:
        raise InputFileError(f"{run.path}: evaluating probes needs the run's voxel file: {note}")
    try:
        params = SimParams(**run.attributes["parameters"])
        raw_scene = tomllib.loads(run.attributes.get("scene_text", ""))
    except (KeyError, TypeError, tomllib.TOMLDecodeError) as exc:
        raise InputFileError(f"{run.path}: the run's parameters cannot be read back ({exc})") from None
    plan = observe.plan(sections["probes"], sections["gauges"], sections["forces"], object_names(raw_scene),
                        params.spacing, grid, params.dt, 1, str(probes_path), every=1)
    with h5py.File(run.path, "r", locking=False) as f:
        steps = f["particles/fluid/position/step"][:]
    first = run.frame(0)
    live = runfile.live_rows(first["position"])
    upper = grid.upper
    solver = Solver(params, first["position"][live], first["velocity"][live],
                    grid.solid_packed(), grid.shape, grid.origin,
                    grid.voxel_size, (np.asarray(grid.origin), upper), neighbors=run.attributes.get("neighbors", NEIGHBORS[0]),
                    collision="none", device=device, capacity=run.particles)
    solver.observers = observe.Observers(plan, solver, labels=grid.labels, grid=grid)
    collected = {}
    for index in range(run.frames):
        frame = run.frame(index)
        order = np.flatnonzero(runfile.live_rows(frame["position"])).astype(np.int32)
        solver.load_state(frame["position"], frame["velocity"], frame["density"], int(steps[index]),
                          order=None if len(order) == run.particles else order)
        solver.sample_now()
        for key, (values, _) in solver.observers.collect(solver.steps_done, solver.steps_done + 1).items():
            collected.setdefault(key, []).append(values[0])
    units = {item.path: item.unit for item in solver.observers.series()}
    return {key: {"value": np.asarray(values), "time": run.times.copy(), "step": steps.copy(), "unit": units[key]}
            for key, values in collected.items()}


def _columns(key: str, series: dict, components: bool = True):
    """(label, values (S,)) per point and component of a series: scalars per point, vectors as their components
    (when `components`) and magnitude."""
    value = series["value"]
    points = value.shape[1] if key.startswith("probes/") else None
    flat = value if points is not None else value[:, None, ...]
    for p in range(flat.shape[1]):
        where = f"[{p}]" if points and points > 1 else ""
        column = flat[:, p]
        if column.ndim == 1:
            yield where, column
        else:
            for a in range(3 if components else 0):
                yield f"{where}.{AXES[a]}", column[:, a]
            yield f"{where}.magnitude", np.linalg.norm(column, axis=1)


def summarise(series: dict) -> list:
    """Rows {series, unit, samples, min, max, time_of_max, mean, last} of the shown quantities (NaN-aware:
    a dry probe's NaN velocity is left out): pressures, speeds, gauge levels, forces and moment magnitudes. The
    mean is time-weighted, as a sweep's statistic (statistics.py)."""
    rows = []
    for key, s in series.items():
        kind, _, quantity = key.split("/")
        if quantity not in SHOWN[kind]:
            continue
        for where, column in _columns(key, s, SHOWN[kind][quantity]):
            finite = np.isfinite(column)
            row = {"series": key + where, "unit": s["unit"], "samples": int(len(column))}
            if finite.any():
                peak = int(np.nanargmax(np.where(finite, column, -np.inf)))
                row.update(min=float(np.nanmin(column)), max=float(column[peak]),
                           time_of_max=float(s["time"][peak]), mean=statistics.apply("mean", s["time"], column),
                           last=float(column[-1]))
            rows.append(row)
    return rows


def to_csv(series: dict) -> str:
    """Long form, one row per sample and column: series, point, component, time, step, value (a series of any
    rate or point count fits one file; pandas' pivot makes it wide)."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(["series", "unit", "point", "component", "time", "step", "value"])
    for key, s in series.items():
        value = s["value"]
        flat = value if key.startswith("probes/") else value[:, None, ...]
        for p in range(flat.shape[1]):
            column = flat[:, p]
            components = [("", column)] if column.ndim == 1 else [(AXES[a], column[:, a]) for a in range(3)]
            for component, values in components:
                for t, step, v in zip(s["time"], s["step"], values):
                    writer.writerow([key, s["unit"], p, component, repr(float(t)), int(step), repr(float(v))])
    return text.getvalue()


def plot(series: dict, size=(1200, 800)):
    """A figure: one panel per plotted quantity (pressure, level, force) that the run has, a line per point or
    component."""
    chosen = {q: {k: s for k, s in series.items() if k.split("/")[2] == q} for q in PLOTTED}
    chosen = {q: items for q, items in chosen.items() if items}
    if not chosen:
        raise InputFileError("the run holds no pressure, gauge level or force to plot")
    fig = picture.figure(size)
    axes = fig.subplots(len(chosen), 1, squeeze=False, sharex=True)[:, 0]
    for ax, (quantity, items) in zip(axes, chosen.items()):
        for key, s in items.items():
            name = key.split("/")[1]
            for where, column in _columns(key, s):
                if where.endswith("magnitude"):
                    continue
                ax.plot(s["time"], column, lw=1.0, label=f"{name}{where}")
            unit = s["unit"]
        ax.set_ylabel(f"{quantity} [{unit}]")
        ax.grid(alpha=0.3)
        lines = len(ax.get_lines())
        ax.legend(fontsize=8, ncol=max(1, math.ceil(lines / 8)), loc="best")
    axes[-1].set_xlabel("time [s]")
    return fig
