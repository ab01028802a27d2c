"""The scene's observations: [[probe]]s (pressure, velocity and density at points), [[gauge]]s (the free surface
along a line) and [forces] (on the objects), validated; simulator/sph/observe.py samples them during a run.
A file of these alone can be evaluated on a run's frames afterwards (`simulate probes --scene`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from foundation.errors import SceneError
from foundation.tables import NAME, POSITIVE, VEC3, section

#: points of one [[probe]]: each is a thread of the sampling kernel and a column of its HDF5 dataset
MAX_PROBE_POINTS = 100_000


@dataclasses.dataclass(frozen=True)
class Probe:
    """Points where pressure, velocity and density are sampled during a run (simulator/sph/observe.py).

    points: ((x, y, z), ...) [m]. rate: samples per simulated second, or None for every step (capped)."""

    name: str
    points: tuple
    rate: float | None = None


@dataclasses.dataclass(frozen=True)
class Gauge:
    """A line along which the free surface is found: from `start` (in the water) towards `end` [m]."""

    name: str
    start: tuple
    end: tuple
    rate: float | None = None


_POINTS = (lambda v: isinstance(v, list) and 0 < len(v) <= MAX_PROBE_POINTS and all(VEC3[0](p) for p in v),
           f"a list of 1 to {MAX_PROBE_POINTS:,} points [x, y, z]")
_LINE = (lambda v: isinstance(v, dict) and set(v) == {"start", "end", "count"} and VEC3[0](v["start"])
         and VEC3[0](v["end"]) and isinstance(v["count"], int) and not isinstance(v["count"], bool)
         and 2 <= v["count"] <= MAX_PROBE_POINTS,
         f"a table {{start = [x, y, z], end = [x, y, z], count = N}} with 2 ≤ N ≤ {MAX_PROBE_POINTS:,}")
# rate None = every step, capped
SCHEMA = {
    "probe": {"name": (NAME, None), "point": (VEC3, None), "points": (_POINTS, None), "line": (_LINE, None),
              "rate": (POSITIVE, None)},
    "gauge": {"name": (NAME, None), "start": (VEC3, None), "end": (VEC3, None), "rate": (POSITIVE, None)},
    "forces": {"rate": (POSITIVE, None), "about": (VEC3, None)},
}
REQUIRED = {"gauge": ("start", "end")}


def observations_from_dict(raw: dict, where: str) -> dict:
    """{"probes", "gauges", "forces"} of parsed scene TOML, validated. Raises SceneError."""
    for name in ("probe", "gauge"):
        if name in raw and not (isinstance(raw[name], list) and raw[name]):
            raise SceneError(f"{where}: '{name}' must be an array of tables, written [[{name}]]")
    probes = tuple(_probe(entry, n, where) for n, entry in enumerate(raw.get("probe", [])))
    gauges = tuple(_gauge(entry, n, where) for n, entry in enumerate(raw.get("gauge", [])))
    for kind, items in (("probe", probes), ("gauge", gauges)):
        names = [item.name for item in items]
        twice = sorted({name for name in names if names.count(name) > 1})
        if twice:
            raise SceneError(f"{where}: two [[{kind}]]s are named '{twice[0]}'; each needs its own name")
    forces = section(raw["forces"], "forces", SCHEMA["forces"], (), where) if "forces" in raw else None
    return {"probes": probes, "gauges": gauges, "forces": forces}


def _probe(entry, n: int, where: str) -> Probe:
    probe = section(entry, "probe", SCHEMA["probe"], (), f"{where}: probe {n + 1}")
    given = [key for key in ("point", "points", "line") if probe[key] is not None]
    if len(given) != 1:
        raise SceneError(f"{where}: probe {n + 1} needs exactly one of 'point', 'points', 'line' "
                         f"({'it has ' + ', '.join(given) if given else 'it has none'})")
    if probe["point"] is not None:
        points = [probe["point"]]
    elif probe["points"] is not None:
        points = probe["points"]
    else:
        line = probe["line"]
        points = np.linspace(line["start"], line["end"], line["count"]).tolist()
    return Probe(probe["name"] or f"probe{n + 1}", tuple(tuple(float(x) for x in p) for p in points), probe["rate"])


def _gauge(entry, n: int, where: str) -> Gauge:
    gauge = section(entry, "gauge", SCHEMA["gauge"], REQUIRED["gauge"], f"{where}: gauge {n + 1}")
    if gauge["start"] == gauge["end"]:
        raise SceneError(f"{where}: gauge {n + 1}: start and end are the same point {gauge['start']}; a gauge is "
                         "a line from a point in the water towards the air above it")
    return Gauge(gauge["name"] or f"gauge{n + 1}", tuple(map(float, gauge["start"])), tuple(map(float, gauge["end"])),
                 gauge["rate"])
