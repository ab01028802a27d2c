"""Statistics of a run's sampled series (peak, time of peak, mean over a window, ...), read from its HDF5 file.

A *series* is a group under /observables holding value (S, ...), time (S,) [s] and step (S,), named by its path
there: a per-frame diagnostic ("max_speed": value (S,)), a probe's quantity ("probes/S1/pressure": value (S, P),
"probes/S1/velocity": (S, P, 3)), a gauge's ("gauges/G1/level": (S,), "gauges/G1/surface": (S, 3)) or the force
of the fluid on an object ("forces/wall/force": (S, 3)). A statistic reduces one scalar sequence of a series (one
point of a probe, one component of a vector) over a time window to one number.

Only files are read here, nothing of the solver: the sweep summary (simulator/batch/runner.py) and any reader of runs
can use it alike.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import h5py
import numpy as np

from foundation.errors import OptionError

from .writer import OBSERVABLES as DIAGNOSTICS

#: the quantities of each kind of series under /observables/<kind>/<name>/, True where the value is a vector
KINDS = {
    "probes": {"pressure": False, "velocity": True, "density": False, "kernel_sum": False},
    "gauges": {"level": False, "surface": True},
    "forces": {"force": True, "moment": True},
}
#: kinds whose value has an axis of points after the sample axis (the probe's /position rows)
POINTED = ("probes",)
COMPONENTS = ("x", "y", "z", "magnitude")
#: samples this close to a window's end [s] belong to it: sample times are sums of time steps, 0.2 may be 0.2000000001
WINDOW_TOLERANCE = 1e-9


class SeriesError(OptionError):
    """A statistic asks for what the run does not hold: a series it lacks, a point its probe does not have."""


@dataclasses.dataclass(frozen=True)
class Statistic:
    """One number from one series of a run.

    name: its column in a sweep summary. series: its path under /observables ("probes/S1/pressure", "max_speed").
    stat: a key of STATS. point: the probe point (from 0), None for a series without points. component: "x", "y",
    "z" or "magnitude" for a vector series, None for a scalar one. window: (t0, t1) [s], both ends included, or
    None for every sample.
    """

    name: str
    series: str
    stat: str
    point: int | None = None
    component: str | None = None
    window: tuple | None = None

    def spec(self) -> dict:
        """What its value depends on (everything but the name), JSON-ready: a record keeps a value while this holds."""
        # an open end (t1 = inf) as null: JSON has no infinity
        window = None if self.window is None else [t if math.isfinite(t) else None for t in self.window]
        return {"series": self.series, "stat": self.stat, "point": self.point, "component": self.component,
                "window": window}


def layout(series: str) -> tuple:
    """(has points, is a vector) of a series path. Raises ValueError naming the allowed forms."""
    parts = series.split("/")
    if len(parts) == 1 and parts[0] in DIAGNOSTICS:
        return False, False
    if len(parts) == 3 and parts[0] in KINDS and parts[1] and parts[2] in KINDS[parts[0]]:
        return parts[0] in POINTED, KINDS[parts[0]][parts[2]]
    if len(parts) == 3 and parts[0] in KINDS and parts[1]:
        raise ValueError(f"{parts[0]} have the quantities {', '.join(KINDS[parts[0]])}, not '{parts[2]}'")
    forms = ", ".join(f"{kind}/<name>/{'|'.join(quantities)}" for kind, quantities in KINDS.items())
    raise ValueError(f"a series is a path under /observables: {forms}, or a per-frame diagnostic "
                     f"({', '.join(DIAGNOSTICS)})")


def default_name(series: str, stat: str, point=None, component=None, window=None) -> str:
    """The column name of a statistic without one: "S1.pressure.peak", "S1[2].pressure.peak" (point 2),
    "wall.force.x.peak", "max_speed.mean@0.2-0.6" (a window). Point 0 and the magnitude are the defaults, unnamed."""
    parts = series.split("/")
    target, quantity = (parts[1], parts[2]) if len(parts) == 3 else (None, parts[0])
    if point:
        target = f"{target}[{point}]"
    name = f"{target}.{quantity}" if target else quantity
    if component and component != "magnitude":
        name += f".{component}"
    name += f".{stat}"
    if window is not None:
        name += f"@{window[0]:g}-{window[1]:g}"
    return name


def _in_window(time: np.ndarray, window) -> np.ndarray:
    if window is None:
        return np.ones(time.shape, bool)
    return (time >= window[0] - WINDOW_TOLERANCE) & (time <= window[1] + WINDOW_TOLERANCE)


def _peak(time, values):
    finite = np.isfinite(values)
    return float(np.max(values[finite])) if finite.any() else None


def _min(time, values):
    finite = np.isfinite(values)
    return float(np.min(values[finite])) if finite.any() else None


def _time_of_peak(time, values):
    finite = np.isfinite(values)
    if not finite.any():
        return None
    return float(time[np.flatnonzero(finite)[np.argmax(values[finite])]])  # the first sample reaching the peak


def _mean(time, values):
    """Time-weighted: the trapezoid rule over consecutive samples both finite, divided by the time they span, so
    uneven sampling does not weight a period by how densely it was sampled, and a stretch without fluid (NaN)
    counts neither in the integral nor in the duration. One finite sample (or all at one time): their plain mean."""
    finite = np.isfinite(values)
    if not finite.any():
        return None
    pairs = finite[:-1] & finite[1:]
    dt = np.diff(time)[pairs]
    if dt.sum() > 0:
        return float(np.sum(0.5 * (values[:-1][pairs] + values[1:][pairs]) * dt) / dt.sum())
    return float(np.mean(values[finite]))


def _final(time, values):
    value = float(values[-1])  # the state at the end, as it is: NaN (no fluid near the probe) is no value
    return value if math.isfinite(value) else None


#: name → reduction of (time (S,), values (S,)) of the samples in the window to a number, None without one
STATS = {"peak": _peak, "min": _min, "time_of_peak": _time_of_peak, "mean": _mean, "final": _final}


def apply(stat: str, time, values, window=None) -> float | None:
    """The statistic `stat` of the samples (time (S,) [s], values (S,)) inside `window` (t0, t1) [s] (both ends
    included; None: all), NaN-aware. None where no finite sample is in the window."""
    time, values = np.asarray(time, np.float64), np.asarray(values, np.float64)
    inside = _in_window(time, window)
    return STATS[stat](time[inside], values[inside]) if inside.any() else None


def read_series(f: h5py.File, series: str, point=None, component=None) -> tuple:
    """(time (S,) [s], values (S,), unit or None) of one scalar sequence of a series in an open run file: the
    probe's `point` (index from 0) for a series with points, the `component` ("x", "y", "z", "magnitude") for a
    vector. Raises SeriesError when the file lacks the series or the point, ValueError for a path `layout` refuses."""
    pointed, vector = layout(series)
    group = f.get(f"observables/{series}")
    if not isinstance(group, h5py.Group) or "value" not in group or "time" not in group:
        raise SeriesError(f"the run has no series /observables/{series}{_nearby(f, series)}")
    dataset = group["value"]
    values, time = dataset[()].astype(np.float64), group["time"][()].astype(np.float64)
    unit = dataset.attrs.get("unit")
    unit = unit.decode() if isinstance(unit, bytes) else (str(unit) if unit is not None else None)
    expected = 1 + int(pointed) + int(vector)
    if values.ndim != expected or (vector and values.shape[-1] != 3) or len(time) != len(values):
        kind = f"{'vector' if vector else 'scalar'} series{' with points' if pointed else ''}"
        raise SeriesError(f"/observables/{series}: value of shape {values.shape} with {len(time)} times is not "
                          f"the layout of a {kind}")
    if pointed:
        index = 0 if point is None else point
        if not 0 <= index < values.shape[1]:
            raise SeriesError(f"/observables/{series} has points 0-{values.shape[1] - 1}, not point {index}")
        values = values[:, index]
    if vector:
        axis = component or "magnitude"
        values = np.linalg.norm(values, axis=-1) if axis == "magnitude" else values[:, COMPONENTS.index(axis)]
    return time, values, unit


def _nearby(f: h5py.File, series: str) -> str:
    """What the file holds where the path first goes astray (the probes it has, when the one named is missing)."""
    node = f
    for part in ["observables", *series.split("/")]:
        if not isinstance(node, h5py.Group) or part not in node:
            break
        node = node[part]
    has = sorted(node) if isinstance(node, h5py.Group) and node is not f else []
    return f" ({node.name} holds {', '.join(has)})" if has else ""


def _why_empty(time, values, window) -> str:
    inside = _in_window(time, window)
    if not inside.any():
        span = f"{time[0]:g}-{time[-1]:g} s" if len(time) else "none"
        return f"no sample in the window {list(window)} s (the run's samples: {span})" if window is not None \
            else "the series has no samples"
    return "no finite sample in the window (NaN: no fluid within the kernel's reach)"


def evaluate(path, statistics) -> dict:
    """{name: {"spec": Statistic.spec(), "value": number or None, "unit": str or None, "note": why the value is
    None, or None}} of each statistic over the run file at `path`. Never raises for what a run lacks: a missing
    series, a missing point, an unreadable file are notes."""
    path = Path(path)
    results = {s.name: {"spec": s.spec(), "value": None, "unit": None, "note": None} for s in statistics}
    try:
        f = h5py.File(path, "r", locking=False)
    except (OSError, ValueError) as exc:
        for entry in results.values():
            entry["note"] = f"cannot read {path.name}: {exc}"
        return results
    with f:
        for s in statistics:
            entry = results[s.name]
            try:
                time, values, unit = read_series(f, s.series, s.point, s.component)
            except (SeriesError, ValueError) as exc:
                entry["note"] = str(exc)
                continue
            except Exception as exc:  # noqa: BLE001  a damaged dataset: a note, never the loss of a finished run
                entry["note"] = f"cannot read /observables/{s.series}: {type(exc).__name__}: {exc}"
                continue
            entry["value"] = apply(s.stat, time, values, s.window)
            entry["unit"] = "s" if s.stat == "time_of_peak" else unit
            if entry["value"] is None:
                entry["note"] = _why_empty(time, values, s.window)
    return results
