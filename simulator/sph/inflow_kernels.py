"""The emitters' device side (issue 19): how near the fluid comes to each point of a layer about to enter, so that
no particle is emitted into another (a nozzle under water, or water backed up to it); the inlets' buffer zones;
and the sinks' compaction of the live slots."""

from __future__ import annotations

import functools

import warp as wp

from . import energy_kernels as ek
from . import sph_kernels as sk
from .cells import CellGrid
from .walks import Points, generated_kernel, points_of, stencil_walk


@wp.func
def nearest_pair(best: float, xi: wp.vec3, j: int, points: Points, c: sk.Constants) -> float:
    return wp.min(best, wp.length_sq(xi - points.x[j]))


@functools.cache
def nearest_fluid_kernel(method: str):
    """out[i] = the squared distance [m²] from new point i to the nearest live particle, c.h2 when none is within h."""
    walk = stencil_walk(nearest_pair, method)

    @generated_kernel
    def nearest_fluid(entering: wp.array(dtype=wp.vec3), x: wp.array(dtype=wp.vec3), first: wp.array(dtype=wp.int32),
                      second: wp.array(dtype=wp.int32), g: CellGrid, c: sk.Constants, out: wp.array(dtype=float)):
        i = wp.tid()
        out[i] = walk(c.h2, entering[i], points_of(x), first, second, g, c)

    return nearest_fluid


@wp.struct
class BufferZone:
    """An inlet's buffer zone on the device (emitters.BufferZone: a disc when half_b < 0); is_open: 1 while open."""

    back: wp.vec3
    normal: wp.vec3
    a: wp.vec3
    b: wp.vec3
    half_a: float
    half_b: float
    depth: float
    velocity: wp.vec3
    is_open: int


def device_zone(zone, is_open: bool) -> BufferZone:
    out = BufferZone()
    out.back, out.normal, out.a, out.b = (wp.vec3(*map(float, v)) for v in (zone.back, zone.normal, zone.a, zone.b))
    out.half_a, out.half_b, out.depth = float(zone.half_a), float(zone.half_b), float(zone.depth)
    out.velocity = wp.vec3(*map(float, zone.velocity))
    out.is_open = int(is_open)
    return out


@wp.func
def zone_depth(p: wp.vec3, z: BufferZone) -> float:
    """How far p lies along the inflow from the zone's back plane [m]; -1 when it is beside the zone (outside the
    nozzle's shape)."""
    r = p - z.back
    u = wp.dot(r, z.a)
    w = wp.dot(r, z.b)
    if z.half_b < 0.0:
        if u * u + w * w > z.half_a * z.half_a:
            return -1.0e30
    elif wp.abs(u) > z.half_a or wp.abs(w) > z.half_b:
        return -1.0e30
    return wp.dot(r, z.normal)


@wp.func
def in_zone(p: wp.vec3, z: BufferZone, margin: float) -> bool:
    along = zone_depth(p, z)
    return along >= -margin and along < z.depth


@wp.kernel
def adopt(x: wp.array(dtype=wp.vec3), ids: wp.array(dtype=wp.int32), zones: wp.array(dtype=BufferZone),
          margin: float, inlet_of: wp.array(dtype=wp.int32)):
    """Every particle in an open zone is that inlet's (a resumed run's: while a zone is open no other water is in
    it, impose_inflow)."""
    i = wp.tid()
    for k in range(zones.shape[0]):
        if zones[k].is_open != 0 and in_zone(x[i], zones[k], margin):
            inlet_of[ids[i]] = k


@wp.func
def face_outward(p: wp.vec3, z: BufferZone, margin: float) -> wp.vec3:
    """The outward normal of the zone's face that p, outside the zone, lies beyond: a side (the disc's radial
    direction, the rectangle's nearer side), else its back or its plane."""
    r = p - z.back
    u = wp.dot(r, z.a)
    w = wp.dot(r, z.b)
    if z.half_b < 0.0:
        if u * u + w * w > z.half_a * z.half_a:
            return wp.normalize(u * z.a + w * z.b)
    elif wp.abs(u) > z.half_a or wp.abs(w) > z.half_b:
        if wp.abs(u) / z.half_a > wp.abs(w) / z.half_b:
            return wp.sign(u) * z.a
        return wp.sign(w) * z.b
    if wp.dot(r, z.normal) < -margin:
        return -z.normal
    return z.normal


@wp.func
def constrained_work(x_free: wp.vec3, v_free: wp.vec3, x_held: wp.vec3, v_held: wp.vec3, gravity: wp.vec3,
                     mass: float) -> wp.float64:
    """The kinetic + potential energy [J] a constraint gives a particle: its state held against its state free."""
    return wp.float64(mass * (0.5 * (wp.dot(v_held, v_held) - wp.dot(v_free, v_free))
                              - wp.dot(gravity, x_held - x_free)))


@wp.kernel
def impose_inflow(start: wp.array(dtype=wp.vec3), ids: wp.array(dtype=wp.int32), zones: wp.array(dtype=BufferZone),
                  margin: float, dt: float, c: sk.Constants, inlet_of: wp.array(dtype=wp.int32),
                  x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), work: wp.array(dtype=wp.float64),
                  held: wp.array(dtype=wp.int32)):
    """After the kick-drift. An inlet's own particle (one its layers let in) that began the step in its open zone
    moves at the inflow velocity instead (x = start + v_in dt), whatever the forces on it; out of the zone (past
    the plane) it is free fluid for good. Other water may not enter an open zone: the zone is a pipe to it, walls
    on every side and a one-way plane (a particle about to enter stays where it began the step, and loses its
    velocity into the face it would cross: a slip wall). So the plane passes the inlet's own layers only, at its
    rate, and an inlet under water is neither blocked nor a pump. work[0] gathers the energy [J] both give the fluid (the inlets'
    work against the water's pressure, for the energy budget). The collision and the density's rate come after."""
    i = wp.tid()
    k = inlet_of[ids[i]]
    p = start[i]
    x_free = x[i]
    v_free = v[i]
    if k >= 0:
        z = zones[k]
        if not in_zone(p, z, margin):
            inlet_of[ids[i]] = -1
        elif z.is_open != 0:
            x_held = p + z.velocity * dt
            v[i] = z.velocity
            x[i] = x_held
            wp.atomic_add(work, 0, constrained_work(x_free, v_free, x_held, z.velocity, c.gravity, c.mass))
        return
    for j in range(zones.shape[0]):
        z = zones[j]
        if z.is_open != 0 and in_zone(x_free, z, margin) and not in_zone(p, z, margin):
            outward = face_outward(p, z, margin)
            v_held = v_free - wp.min(wp.dot(v_free, outward), 0.0) * outward
            v[i] = v_held
            x[i] = p
            wp.atomic_add(work, 0, constrained_work(x_free, v_free, p, v_held, c.gravity, c.mass))
            wp.atomic_add(held, 0, 1)
            return


@wp.kernel
def keep_outside_boxes(x: wp.array(dtype=wp.vec3), lower: wp.array(dtype=wp.vec3), upper: wp.array(dtype=wp.vec3),
                       keep: wp.array(dtype=wp.int32)):
    """keep[i] = 0 for a particle inside any of the boxes [lower, upper] (the sinks, faces included), else 1."""
    i = wp.tid()
    p = x[i]
    keep[i] = 1
    for b in range(lower.shape[0]):
        lo = lower[b]
        hi = upper[b]
        if p[0] >= lo[0] and p[0] <= hi[0] and p[1] >= lo[1] and p[1] <= hi[1] and p[2] >= lo[2] and p[2] <= hi[2]:
            keep[i] = 0


@wp.kernel
def compact_kept(keep: wp.array(dtype=wp.int32), slot: wp.array(dtype=wp.int32), x: wp.array(dtype=wp.vec3),
                 v: wp.array(dtype=wp.vec3), ids: wp.array(dtype=wp.int32), rho: wp.array(dtype=float),
                 c: sk.Constants, floor: float, pressure_scale: wp.array(dtype=float), x_out: wp.array(dtype=wp.vec3),
                 v_out: wp.array(dtype=wp.vec3), ids_out: wp.array(dtype=wp.int32), rho_out: wp.array(dtype=float),
                 removed: wp.array(dtype=wp.float64)):
    """The kept particles into slot[i] (an exclusive scan of keep: their order stays); the others' kinetic,
    potential and elastic energy [J] into removed[0:3] (energy_kernels.add_particle_energy, as the budget), the
    energy the sinks take out of the budget; the density carried when rho_out has entries (the continuity's: with
    the summation both states share one density array, recomputed each step)."""
    i = wp.tid()
    if keep[i] != 0:
        j = slot[i]
        x_out[j] = x[i]
        v_out[j] = v[i]
        ids_out[j] = ids[i]
        if rho_out.shape[0] > 0:
            rho_out[j] = rho[i]
        return
    ek.add_particle_energy(x[i], v[i], rho[i], c, floor, pressure_scale[0], removed)
