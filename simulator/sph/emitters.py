"""Emitters at the scene's spacing (issue 19): each nozzle's lattice, the times its layers enter, and the
particle capacity a run allocates once for all it will emit.

The column stays continuous because layers enter one spacing apart along the flow: layer k is due at
t_k = start + k s / speed, and when it enters at the first step at or after t_k it is placed where it would be
had it entered exactly then (advanced by speed · (t − t_k) along the normal), so the gap to the layer before is
one spacing, whatever the time step. The volume rate is then exactly points · s² · speed (a particle stands for
s³ of water); a `rate` sets the speed from the nozzle's actual point count, not its nominal area.

An inlet (kind = "inlet") is the same nozzle with its layers entering one buffer depth behind its plane (the
support radius rounded up to whole spacings), depth / speed earlier (start and stop both; one open at the run's
end is fed to the end), so that the water crosses the plane from `start` to `stop` as a nozzle's would; while it is open its own particles in its buffer
zone move at the inflow velocity and other water is kept out (inflow_kernels.impose_inflow), so the layers push
the water ahead instead of being blocked by it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from foundation.errors import SceneError

from ..config.flows import Emitter

#: a layer larger than this is a typo (a radius in mm, a size in the wrong unit), not a nozzle
MAX_NOZZLE_POINTS = 10_000_000


@dataclasses.dataclass(frozen=True)
class BufferZone:
    """An inlet's buffer: the prism from `back` [m] (its back plane's centre) `depth` [m] along `normal`, across
    the nozzle's shape, half a spacing wider than its lattice: a disc of radius half_a (half_b < 0) or a
    rectangle of half sides half_a, half_b along the unit axes a, b. Open while start ≤ t < stop [s]."""

    back: np.ndarray
    normal: np.ndarray
    a: np.ndarray
    b: np.ndarray
    half_a: float
    half_b: float
    depth: float
    velocity: np.ndarray
    start: float
    stop: float

    def open_at(self, t: float) -> bool:
        return self.start <= t < self.stop

    def contains(self, x: np.ndarray, margin: float, beyond: float = 0.0) -> np.ndarray:
        """(K,) bool: which of the points x (K, 3) [m] lie in the zone, from `margin` [m] behind its back plane
        (where its layers enter) to its plane (as inflow_kernels.in_zone), or `beyond` [m] past it."""
        r = np.asarray(x, float) - self.back
        u, w, along = r @ self.a, r @ self.b, r @ self.normal
        across = u * u + w * w <= self.half_a**2 if self.half_b < 0 else \
            (np.abs(u) <= self.half_a) & (np.abs(w) <= self.half_b)
        return across & (along >= -margin) & (along < self.depth + beyond)


@dataclasses.dataclass(frozen=True)
class Nozzle:
    """An emitter resolved at spacing s: points (P, 3) [m] of one layer where it enters (on the nozzle's plane;
    an inlet's, on its buffer's back plane), velocity (3,) [m/s], interval s / speed [s] between layers, start and
    stop [s] (layers due before stop enter), buffer: an inlet's BufferZone (None for a nozzle)."""

    name: str
    points: np.ndarray
    velocity: np.ndarray
    interval: float
    start: float
    stop: float
    spacing: float
    buffer: BufferZone | None = None

    @property
    def speed(self) -> float:
        return float(np.linalg.norm(self.velocity))

    @property
    def volume_rate(self) -> float:
        """[m³/s] the nozzle lets in while open."""
        return len(self.points) * self.spacing**2 * self.speed

    def layers_due(self, t: float) -> int:
        """How many layers have entered by time t (those due at t_k ≤ t, t_k < stop)."""
        if t < self.start:
            return 0
        before_stop = max(int(math.ceil((self.stop - self.start) / self.interval - 1e-9)), 0)  # t_k < stop
        if t >= self.stop:
            return before_stop
        return min(int(math.floor((t - self.start) / self.interval + 1e-9)) + 1, before_stop)

    def layer(self, k: int, t: float) -> np.ndarray:
        """Positions (P, 3) [m] of layer k entering at time t ≥ t_k: where it would be had it entered at t_k."""
        due = self.start + k * self.interval
        return self.points + self.velocity * max(t - due, 0.0)


def nozzle_points(emitter: Emitter, spacing: float, where: str = "") -> np.ndarray:
    """The lattice of one layer (P, 3) [m]: a square lattice of pitch `spacing` in the nozzle's plane about its
    centre, the points inside the disc (radius) or filling the rectangle (size, rounded to whole spacings)."""
    a, b = emitter.axes()
    area = math.pi * emitter.radius**2 if emitter.radius is not None else emitter.size[0] * emitter.size[1]
    if area / spacing**2 > MAX_NOZZLE_POINTS:
        raise SceneError(f"{where}emitter '{emitter.name}': its nozzle holds about {area / spacing**2:.3g} lattice points at "
                         f"spacing {spacing:g} m, more than {MAX_NOZZLE_POINTS:,} a layer; check its radius or size")
    if emitter.radius is not None:
        reach = int(math.floor(emitter.radius / spacing))
        i, j = np.meshgrid(np.arange(-reach, reach + 1), np.arange(-reach, reach + 1), indexing="ij")
        keep = (i * i + j * j) * spacing**2 <= emitter.radius**2 * (1 + 1e-9)
        u, v = i[keep] * spacing, j[keep] * spacing
    else:
        counts = [max(int(round(side / spacing)), 1) for side in emitter.size]
        i, j = np.meshgrid(np.arange(counts[0]), np.arange(counts[1]), indexing="ij")
        u = (i.ravel() - (counts[0] - 1) / 2) * spacing
        v = (j.ravel() - (counts[1] - 1) / 2) * spacing
    return np.asarray(emitter.centre, float) + np.outer(u, a) + np.outer(v, b)


def buffer_depth(spacing: float, support: float) -> float:
    """An inlet buffer's depth [m]: the support radius in whole spacings, so that a particle just past the plane
    has a full neighbourhood behind it."""
    return math.ceil(support / spacing - 1e-9) * spacing


def resolve(emitter: Emitter, spacing: float, end: float, where: str = "", support: float | None = None) -> Nozzle:
    """The emitter at `spacing` for a run ending at `end` [s]; an inlet's buffer is `support` (the kernel's support
    radius h [m]) deep. Raises SceneError when it lets nothing in."""
    points = nozzle_points(emitter, spacing, where)
    if len(points) == 0:  # a disc narrower than half a spacing holds only its centre, so never: kept as a guard
        raise SceneError(f"{where}emitter '{emitter.name}' holds no lattice point at spacing {spacing:g} m")
    speed = emitter.speed if emitter.speed is not None else emitter.rate / (len(points) * spacing**2)
    stop = end if emitter.stop is None else min(emitter.stop, end)
    normal = np.asarray(emitter.normal, float)
    velocity = speed * normal
    if emitter.kind != "inlet":
        return Nozzle(emitter.name, points, velocity, spacing / speed, emitter.start, stop, spacing)
    if support is None:
        raise TypeError("an inlet's buffer depth needs the kernel's support radius")
    depth = buffer_depth(spacing, support)
    a, b = emitter.axes()
    if emitter.radius is not None:
        half_a, half_b = emitter.radius + 0.5 * spacing, -1.0
    else:
        half_a, half_b = (0.5 * max(int(round(side / spacing)), 1) * spacing for side in emitter.size)
    # the layers enter depth / speed before they cross the plane, from start to stop: the zone is open from the
    # first's entry to the last's crossing, so the plane passes the rate from start to stop, as a nozzle's would;
    # an inlet still open at the run's end is fed to the end (its buffer full, not drained in the last moments)
    lead = depth / speed
    feed_until = stop if emitter.stop is None or emitter.stop >= end else stop - lead
    zone = BufferZone(np.asarray(emitter.centre, float) - depth * normal, normal, a, b, half_a, half_b, depth,
                      velocity, emitter.start - lead, stop)
    return Nozzle(emitter.name, points - depth * normal, velocity, spacing / speed, emitter.start - lead,
                  feed_until, spacing, zone)


def capacity(nozzles, seeded: int, end: float) -> int:
    """Particles a run must hold: those seeded plus every layer each nozzle lets in by `end`."""
    return seeded + sum(n.layers_due(end) * len(n.points) for n in nozzles)
