"""The pressure gradient's correction, measured on the particles' own arrangement (gradient.py runs it once a frame).

`params.gradient_scale` makes the pressure gradient exact for a linear pressure on the cubic lattice the fluid
starts on: 1 / c, with c I = Σ_j V_j (x_j − x_i) ⊗ ∇W_ij. The fluid soon settles into another arrangement whose c
differs by a few percent (in the tank at rest, h = 2s, the settled c is ~2% lower), and then the pressure that
holds it up is off by as much: +3.6% against hydrostatic in the tank with the lattice's value. Here c is measured
as the mean of the trace over the particles whose kernel support is full (at a free surface the missing
neighbours lower it), and one scalar for all keeps the pressure force antisymmetric: momentum is conserved.

`trace_kernel(method)` walks the neighbours as the fluid kernels do (walks.py), then `sum_full_support_trace` and `calibrate_gradient` turn the per-particle traces into the scale, on the device.
"""

import functools

import warp as wp

from .cells import CellGrid
from .sph_kernels import Constants, w_density
from .walks import WALL_REACH, Points, generated_kernel, points_of, stencil_walk

#: what a neighbour adds to a particle's support sums: W, the gradient trace (x_j − x_i) · ∇W, and ∇W (x, y, z)
support_sums = wp.types.vector(length=5, dtype=float)

#: a support counts as full where the density sum reaches this fraction of ρ0 (a particle alone: 0.48 at h = 2s;
#: at a flat free surface: 0.6-0.7) and |Σ_j V_j ∇W_ij| h stays under FULL_SUPPORT_GRADIENT (a flat free surface
#: within 0.69 h cuts it more; in the tank at rest, h = 2s: 0.63 in the top layer, 0.11 in the second, ≤ 0.04
#: deeper)
FULL_SUPPORT_DENSITY = wp.constant(0.9)
FULL_SUPPORT_GRADIENT = wp.constant(0.05)
#: the fewest full-support particles a measurement needs, and how far it may move the scale from the lattice's
MIN_FULL_SUPPORT = wp.constant(32)
MAX_CHANGE = wp.constant(0.1)
#: particles per thread of `sum_full_support_trace`: few atomics on one address even at 10⁶ particles
TRACE_CHUNK = wp.constant(256)


@wp.func
def support_pair(d: wp.vec3, c: Constants) -> support_sums:
    """The `support_sums` of a neighbour at x_j = x_i − d: W, and the spiky gradient's trace
    45 / (π h⁶) (h − r)² r and vector."""
    r2 = wp.length_sq(d)
    if r2 >= c.h2:
        return support_sums()
    r = wp.sqrt(r2)
    q = c.h - r
    grad = wp.vec3(0.0)
    if r > 1.0e-12:
        grad = d * (-c.spiky * q * q / r)
    return support_sums(w_density(r2, c), c.spiky * q * q * r, grad[0], grad[1], grad[2])


@wp.func
def support_sums_pair(total: support_sums, xi: wp.vec3, j: int, points: Points, c: Constants) -> support_sums:
    return total + support_pair(xi - points.x[j], c)


@wp.func
def full_support_trace(sums: support_sums, c: Constants) -> float:
    """Σ_j V_j (x_j − x_i) · ∇W with V_j = m_j / ρ_i for a particle whose kernel support is full, else −1. The
    volumes are the particle's own (ρ_j ≈ ρ_i within h), as in the pressure force's m_j / ρ_j: a compressed
    fluid's extra neighbours do not count as a different arrangement."""
    rho = sums[0]
    if rho < FULL_SUPPORT_DENSITY * c.rest_density:
        return -1.0
    zeroth = wp.vec3(sums[2], sums[3], sums[4]) * (c.h / rho)
    if wp.length(zeroth) > FULL_SUPPORT_GRADIENT:
        return -1.0
    return sums[1] / rho


@functools.cache
def trace_kernel(method: str, wall_method: str = "sorted"):
    """trace[i] = `full_support_trace` of particle i (−1 where its support is not full), the fluid's neighbours
    found by `method`, the wall samples by their cells."""
    fluid_sums = stencil_walk(support_sums_pair, method)
    wall_sums = stencil_walk(support_sums_pair, wall_method, WALL_REACH)

    @generated_kernel
    def measure_trace(x: wp.array(dtype=wp.vec3), first: wp.array(dtype=wp.int32), second: wp.array(dtype=wp.int32),
                      g: CellGrid, c: Constants, wall_x: wp.array(dtype=wp.vec3), wall_first: wp.array(dtype=wp.int32),
                      wall_second: wp.array(dtype=wp.int32),
                      wall_grid: CellGrid, trace: wp.array(dtype=float)):
        i = wp.tid()
        xi = x[i]
        fluid = points_of(x)
        samples = points_of(wall_x)
        sums = c.mass * fluid_sums(support_sums(), xi, fluid, first, second, g, c) + \
            c.boundary_mass * wall_sums(support_sums(), xi, samples, wall_first, wall_second, wall_grid, c)
        trace[i] = full_support_trace(sums, c)

    return measure_trace


@wp.kernel
def sum_full_support_trace(trace: wp.array(dtype=float), n: int, totals: wp.array(dtype=float)):
    """totals += (Σ trace, count) over the particles with a full support (trace > 0), TRACE_CHUNK per thread."""
    first = wp.tid() * TRACE_CHUNK
    total = float(0.0)
    count = float(0.0)
    for i in range(first, wp.min(first + TRACE_CHUNK, n)):
        if trace[i] > 0.0:
            total += trace[i]
            count += 1.0
    wp.atomic_add(totals, 0, total)
    wp.atomic_add(totals, 1, count)


@wp.kernel
def calibrate_gradient(totals: wp.array(dtype=float), lattice_scale: float, pressure_scale: wp.array(dtype=float)):
    """pressure_scale = 3 / mean trace of the full-support particles (one thread), kept where fewer than
    MIN_FULL_SUPPORT have one (a splash), and held within MAX_CHANGE of the lattice's value: settled arrangements
    measure within 3% of it, so a larger change is a sample too odd to trust."""
    if totals[1] >= float(MIN_FULL_SUPPORT) and totals[0] > 0.0:
        scale = 3.0 * totals[1] / totals[0]
        pressure_scale[0] = wp.clamp(scale, lattice_scale * (1.0 - MAX_CHANGE), lattice_scale * (1.0 + MAX_CHANGE))
