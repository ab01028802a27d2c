"""Where fluid enters and leaves a scene (issue 19): the [[emitter]] and [[sink]] sections, validated.

An emitter is a nozzle, a disc (radius) or a rectangle (size = [a, b]), at `centre`, facing along `normal` (the
inflow's direction), that lets water in at `speed` [m/s] or at a volume `rate` [m³/s] from `start` to `stop`
[s]. kind = "nozzle" (the default) lets the layers appear on the nozzle's plane, skipping points where water
already is; kind = "inlet" keeps a buffer zone one support radius deep behind the plane, where the inlet's own
particles move at the inflow velocity and no other water may enter, so the inflow pushes the water ahead of it (a
nozzle under water, a channel's inflow: DualSPHysics' buffer zones). A rectangle's side a lies along the scene axis nearest the nozzle's plane among x, then z (for a normal
along x: z), projected into the plane; b along normal × a. A sink is a box (min, max) or a face of the
domain (`face` = "x-", ..., "z+": the slab one support radius deep inside that wall) where particles leave.
What the simulator makes of them (the nozzle's lattice, the layers' times, the capacity) is simulator/sph/emitters.py.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from foundation.errors import SceneError
from foundation.tables import NAME, NONNEG, POSITIVE, VEC3, one_of, section

FACES = ("x-", "x+", "y-", "y+", "z-", "z+")
KINDS = ("nozzle", "inlet")
_PAIR = (lambda v: isinstance(v, list) and len(v) == 2 and all(POSITIVE[0](x) for x in v),
         "a list of 2 positive numbers [a, b]")
SCHEMA = {
    # a nozzle, a box or a domain face
    "emitter": {"name": (NAME, None), "centre": (VEC3, None), "normal": (VEC3, None), "radius": (POSITIVE, None),
                "size": (_PAIR, None), "speed": (POSITIVE, None), "rate": (POSITIVE, None),
                "start": (NONNEG, 0.0), "stop": (POSITIVE, None), "kind": (one_of(*KINDS), "nozzle")},
    "sink": {"name": (NAME, None), "min": (VEC3, None), "max": (VEC3, None), "face": (one_of(*FACES), None)},
}
REQUIRED = {"emitter": ("centre", "normal")}


@dataclasses.dataclass(frozen=True)
class Emitter:
    """A nozzle. centre [m]; normal: unit inflow direction; radius [m] (a disc) or size (a, b) [m] (a rectangle),
    the other None; speed [m/s] or rate [m³/s], the other None; start, stop [s] (stop None: the run's end);
    kind: "nozzle" or "inlet" (a buffer zone behind the plane pushes the water ahead)."""

    name: str
    centre: tuple
    normal: tuple
    radius: float | None
    size: tuple | None
    speed: float | None
    rate: float | None
    start: float
    stop: float | None
    kind: str = "nozzle"

    def bounds(self) -> tuple[tuple, tuple]:
        """(lower, upper) [m] of a box holding the nozzle (a grid fitted to the scene must include it)."""
        reach = self.radius if self.radius is not None else 0.5 * float(np.hypot(*self.size))
        centre = np.asarray(self.centre, float)
        return tuple((centre - reach).tolist()), tuple((centre + reach).tolist())

    def axes(self) -> tuple[np.ndarray, np.ndarray]:
        """Two unit vectors spanning the nozzle's plane: (a, b), b = normal × a (the rectangle's sides)."""
        n = np.asarray(self.normal, float)
        for axis in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])):
            a = axis - axis.dot(n) * n
            if np.linalg.norm(a) > 1e-6:
                a /= np.linalg.norm(a)
                return a, np.cross(n, a)
        raise AssertionError("unreachable: x and z cannot both be parallel to a unit normal")


@dataclasses.dataclass(frozen=True)
class Sink:
    """A box (lower, upper) [m] where particles are removed, or a domain face ("x-", ...; box None until the
    domain is known, `box_in`)."""

    name: str
    lower: tuple | None
    upper: tuple | None
    face: str | None

    def box_in(self, domain_lower, domain_upper, depth: float) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) [m]: the sink's own box, or its face's slab `depth` deep inside the domain."""
        if self.face is None:
            return np.asarray(self.lower, float), np.asarray(self.upper, float)
        lower, upper = np.array(domain_lower, float), np.array(domain_upper, float)
        axis = "xyz".index(self.face[0])
        if self.face[1] == "-":
            upper[axis] = lower[axis] + depth
        else:
            lower[axis] = upper[axis] - depth
        return lower, upper


def emitters_from(raw: dict, where: str) -> tuple:
    """The [[emitter]] sections of parsed scene TOML, validated (also what a run file's stored scene declares)."""
    return tuple(emitter_from(entry, n, where) for n, entry in enumerate(raw.get("emitter", [])))


def sinks_from(raw: dict, where: str) -> tuple:
    """The [[sink]] sections of parsed scene TOML, validated."""
    return tuple(sink_from(entry, n, where) for n, entry in enumerate(raw.get("sink", [])))


def emitter_from(raw_entry, n: int, where: str) -> Emitter:
    """raw_entry: the [[emitter]] table n (from 0) as parsed. Raises SceneError."""
    at = f"{where}: emitter {n + 1}"
    entry = section(raw_entry, "emitter", SCHEMA["emitter"], REQUIRED["emitter"], at)
    shapes = [key for key in ("radius", "size") if entry[key] is not None]
    if len(shapes) != 1:
        raise SceneError(f"{at} needs exactly one of 'radius' (a disc) or 'size' (a rectangle, [a, b]) "
                         f"({'it has both' if shapes else 'it has neither'})")
    flows = [key for key in ("speed", "rate") if entry[key] is not None]
    if len(flows) != 1:
        raise SceneError(f"{at} needs exactly one of 'speed' [m/s] or 'rate' [m³/s] "
                         f"({'it has both' if flows else 'it has neither'})")
    normal = np.asarray(entry["normal"], float)
    if np.linalg.norm(normal) < 1e-12:
        raise SceneError(f"{at}: normal = {entry['normal']} has no direction; it is the inflow's, e.g. [0, -1, 0]")
    if entry["stop"] is not None and entry["stop"] <= entry["start"]:
        raise SceneError(f"{at}: stop = {entry['stop']} s must come after start = {entry['start']} s")
    return Emitter(entry["name"] or f"emitter{n + 1}", tuple(map(float, entry["centre"])),
                   tuple((normal / np.linalg.norm(normal)).tolist()), entry["radius"],
                   tuple(map(float, entry["size"])) if entry["size"] is not None else None,
                   entry["speed"], entry["rate"], float(entry["start"]), entry["stop"], entry["kind"])


def sink_from(raw_entry, n: int, where: str) -> Sink:
    """raw_entry: the [[sink]] table n (from 0) as parsed. Raises SceneError."""
    at = f"{where}: sink {n + 1}"
    entry = section(raw_entry, "sink", SCHEMA["sink"], (), at)
    box = entry["min"] is not None or entry["max"] is not None
    if box == (entry["face"] is not None):
        raise SceneError(f"{at} needs either min and max (a box) or face (one of {', '.join(FACES)}), not "
                         + ("both" if box else "neither"))
    if box:
        if entry["min"] is None or entry["max"] is None:
            raise SceneError(f"{at}: a box needs both min and max")
        if not all(a < b for a, b in zip(entry["min"], entry["max"])):
            raise SceneError(f"{at}: min {entry['min']} must be below max {entry['max']} on every axis")
        return Sink(entry["name"] or f"sink{n + 1}", tuple(entry["min"]), tuple(entry["max"]), None)
    return Sink(entry["name"] or f"sink{n + 1}", None, None, entry["face"])
