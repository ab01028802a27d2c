"""Probes, gauges and forces on objects in Warp kernels (orchestration: observe.py).

Every kernel here runs inside the step loop, and so inside the CUDA graph of a pair of steps: which step takes a
sample is decided on the device from a step clock (`clock[0]`: steps done, the index of the state being sampled;
`clock[1]`: the first step of the current frame, set by the host before each frame), so replays need no host
round trip. A section sampled every `every` steps samples the states s with s % every == 0; a frame's samples are
buffered in slots from 0 and read back with the frame.

Values are Shepard-normalised kernel sums over the fluid, A(x) = Σ_j V_j A_j W(x − x_j) / Σ_j V_j W(x − x_j)
with V_j = ρ0 s³ / ρ_j (the lattice cell a particle fills; `cell_mass` = ρ0 s³) and the scheme's own density
kernel W (support h). The denominator, the fluid's kernel sum, is about 1 inside the fluid and falls to ½ at a
free surface.
"""

import functools

import warp as wp

from .approx import length_approx
from .cells import CELL_REACH, CellGrid, cell_of, in_cells
from .sph_kernels import Constants, pressure_of, w_density, wall_pair_push
from .walks import Points, column_walk, generated_kernel, points_of, stencil_walk

#: a gauge's surface is where the fluid's kernel sum falls through this fraction of its bulk value 1: a
#: half-space of fluid reads exactly ½ on its boundary
SURFACE_KERNEL_SUM = wp.constant(0.5)


@wp.func
def sample_slot(clock: wp.array(dtype=wp.int32), every: int) -> int:
    """The buffer slot of the sample the current state gives, or −1 when this step takes none."""
    s = clock[0]
    if s % every != 0:
        return -1
    return s / every - (clock[1] + every - 1) / every


@wp.kernel
def set_frame_start(first_step: int, clock: wp.array(dtype=wp.int32)):
    """clock = [first_step, first_step]: a frame starts (outside the graph, once per frame)."""
    clock[0] = first_step
    clock[1] = first_step


@wp.kernel
def tick(clock: wp.array(dtype=wp.int32)):
    """One step done (the last launch of every step)."""
    clock[0] = clock[0] + 1


@wp.func
def shepard_weight(xp: wp.vec3, xj: wp.vec3, rhoj: float, cell_mass: float, c: Constants) -> float:
    """V_j W(x_p − x_j) with V_j = ρ0 s³ / ρ_j."""
    return cell_mass / rhoj * w_density(wp.length_sq(xp - xj), c)


@wp.func
def store_probe(slot: int, p: int, total: wp.vec3, velocity_sum: wp.vec3, c: Constants,
                pressure: wp.array2d(dtype=float), velocity: wp.array2d(dtype=wp.vec3),
                density: wp.array2d(dtype=float), kernel_sum: wp.array2d(dtype=float)):
    """total = (Σ V W, Σ V W ρ, Σ V W p). No fluid within h: pressure 0 (air, at gauge pressure 0), velocity and
    density NaN (not modelled there)."""
    kernel_sum[slot, p] = total[0]
    if total[0] > 0.0:
        pressure[slot, p] = total[2] / total[0]
        density[slot, p] = total[1] / total[0]
        velocity[slot, p] = velocity_sum / total[0]
    else:
        nan = wp.nan
        pressure[slot, p] = 0.0
        density[slot, p] = nan
        velocity[slot, p] = wp.vec3(nan, nan, nan)


#: cell columns (dx, dy) of a point's stencil: one thread each, so that a point's sum is 25 short loops run side by
#: side, not one long one (a thread per probe walked ~125 neighbours in a row: latency-bound, +4.5% a step for 100
#: probes at 1M particles on an H200, benchmarks/results/probes-cuda-h200.json)
COLUMNS = (2 * CELL_REACH + 1) ** 2


@wp.struct
class ProbeSums:
    """A point's sums over one column of its stencil: (Σ V W, Σ V W ρ, Σ V W p) and Σ V W v."""

    cell_mass: float
    total: wp.vec3
    velocity: wp.vec3


@wp.func
def probe_pair(acc: ProbeSums, xp: wp.vec3, j: int, fluid: Points, c: Constants) -> ProbeSums:
    if wp.length_sq(xp - fluid.x[j]) >= c.h2:  # beyond h a pair adds zeros: read nothing more
        return acc
    w = shepard_weight(xp, fluid.x[j], fluid.rho[j], acc.cell_mass, c)
    if w > 0.0:
        acc.total += wp.vec3(w, w * fluid.rho[j], w * pressure_of(fluid.rho[j], c))
        acc.velocity += w * fluid.v[j]
    return acc


@functools.cache
def fluid_sums_kernel(method: str):
    """sums[p] += (Σ V W, Σ V W ρ, Σ V W p), velocity_sums[p] += Σ V W v (when it has entries: gauges pass none)
    over one cell column of point p's stencil, on the steps the section samples (dim: points × COLUMNS; the sums
    start at 0, the reading kernel resets them). The fluid's particles found by `method`."""
    column_sums = column_walk(probe_pair, method)

    @generated_kernel
    def accumulate_fluid_sums(points: wp.array(dtype=wp.vec3), x: wp.array(dtype=wp.vec3),
                              v: wp.array(dtype=wp.vec3), rho: wp.array(dtype=float),
                              first: wp.array(dtype=wp.int32), second: wp.array(dtype=wp.int32),
                              g: CellGrid, c: Constants, cell_mass: float, clock: wp.array(dtype=wp.int32),
                              every: int, sums: wp.array(dtype=wp.vec3), velocity_sums: wp.array(dtype=wp.vec3)):
        p, column = wp.tid()
        if sample_slot(clock, every) < 0:
            return
        xp = points[p]
        ci = cell_of(xp, g)
        q = in_cells(xp, g)
        fluid = points_of(x, v, rho)
        acc = ProbeSums()
        acc.cell_mass = cell_mass
        acc = column_sums(acc, xp, q, ci, ci[0] + column / (2 * CELL_REACH + 1) - CELL_REACH,
                          ci[1] + column % (2 * CELL_REACH + 1) - CELL_REACH, fluid, first, second, g, c)
        if acc.total[0] > 0.0:  # one atomic a column, not one a neighbour
            wp.atomic_add(sums, p, acc.total)
            if velocity_sums.shape[0] > 0:
                wp.atomic_add(velocity_sums, p, acc.velocity)

    return accumulate_fluid_sums


@wp.kernel
def store_probes(sums: wp.array(dtype=wp.vec3), velocity_sums: wp.array(dtype=wp.vec3), c: Constants,
                 clock: wp.array(dtype=wp.int32), every: int, pressure: wp.array2d(dtype=float),
                 velocity: wp.array2d(dtype=wp.vec3), density: wp.array2d(dtype=float),
                 kernel_sum: wp.array2d(dtype=float)):
    """Pressure [Pa], velocity [m/s], density [kg/m³] and the kernel sum at each probe point, into slot rows, from
    the sums `fluid_sums_kernel` left; the sums are reset for the next sample."""
    p = wp.tid()
    slot = sample_slot(clock, every)
    if slot < 0:
        return
    if slot < pressure.shape[0]:
        store_probe(slot, p, sums[p], velocity_sums[p], c, pressure, velocity, density, kernel_sum)
    sums[p] = wp.vec3(0.0)
    velocity_sums[p] = wp.vec3(0.0)


@wp.kernel
def find_levels(sums: wp.array(dtype=wp.vec3), starts: wp.array(dtype=wp.vec3), ends: wp.array(dtype=wp.vec3),
                points_per_gauge: int, clock: wp.array(dtype=wp.int32), every: int, level: wp.array2d(dtype=float),
                surface: wp.array2d(dtype=wp.vec3)):
    """Per gauge: the first point from its start where the kernel sum falls below SURFACE_KERNEL_SUM, linearly
    interpolated with the point before it. level: distance from the start [m]; 0 when the start is dry, the
    line's length when the whole line is wet. The first crossing, not the last: spray above the surface does
    not lift the level. The sums `fluid_sums_kernel` left along the line are reset for the next sample."""
    gauge = wp.tid()
    slot = sample_slot(clock, every)
    if slot < 0:
        return
    k0 = gauge * points_per_gauge
    fraction = float(1.0)
    previous = sums[k0][0]
    if previous < SURFACE_KERNEL_SUM:
        fraction = 0.0
    else:
        for k in range(1, points_per_gauge):
            current = sums[k0 + k][0]
            if current < SURFACE_KERNEL_SUM:
                t = (previous - SURFACE_KERNEL_SUM) / (previous - current)
                fraction = (float(k - 1) + t) / float(points_per_gauge - 1)
                break
            previous = current
    for k in range(points_per_gauge):
        sums[k0 + k] = wp.vec3(0.0)
    if slot < level.shape[0]:
        line = ends[gauge] - starts[gauge]
        level[slot, gauge] = fraction * wp.length(line)
        surface[slot, gauge] = starts[gauge] + fraction * line


@wp.func
def wall_push_on(xj: wp.vec3, vj: wp.vec3, rhoj: float, xb: wp.vec3, rhob: float, c: Constants,
                 scale: float) -> wp.vec3:
    """The acceleration wall sample b gives fluid particle j in the step (sph_kernels.wall_pair_push)."""
    d = xj - xb
    p, f, _ = wall_pair_push(d, length_approx(d), vj, pressure_of(rhoj, c), rhoj, rhob, c)
    return p * (c.boundary_mass * scale / rhoj) + f * c.boundary_mass


@wp.struct
class PushSums:
    """A wall sample's density, the gradient correction, and the fluid's accelerations from it so far."""

    rhob: float
    scale: float
    a: wp.vec3


@wp.func
def push_pair(acc: PushSums, xb: wp.vec3, j: int, fluid: Points, c: Constants) -> PushSums:
    if length_approx(fluid.x[j] - xb) < c.h:  # beyond h a pair adds zeros (the step's test: the same pairs)
        acc.a += wall_push_on(fluid.x[j], fluid.v[j], fluid.rho[j], xb, acc.rhob, c, acc.scale)
    return acc


@functools.cache
def wall_forces_kernel(method: str):
    """The kernel of the force of the fluid on each wall sample [N]: −Σ_i ρ0 s³ a_ib, the reverse of the push the
    step gives the fluid, with the mass of the water a particle stands for (its lattice cell). Why not the particle
    mass m: m is calibrated so that the kernel sum reads ρ0 (m ≈ 0.81 ρ0 s³ at h = 2s) while the pressure gradient
    is corrected so that a = −∇p / ρ (gradient_kernels.py); the forces m a would then be 0.81 of the water's, and a
    tank at rest would press on its walls with 0.81 of its water's weight. With ρ0 s³ it presses with the weight
    (tests). The fluid's particles found by `method`."""
    fluid_sums = stencil_walk(push_pair, method)

    @generated_kernel
    def sample_wall_forces(wall_x: wp.array(dtype=wp.vec3), wall_rho: wp.array(dtype=float),
                           x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), rho: wp.array(dtype=float),
                           first: wp.array(dtype=wp.int32), second: wp.array(dtype=wp.int32), g: CellGrid,
                           c: Constants, pressure_scale: wp.array(dtype=float), cell_mass: float,
                           clock: wp.array(dtype=wp.int32), every: int, force: wp.array(dtype=wp.vec3)):
        b = wp.tid()
        if sample_slot(clock, every) < 0:
            return
        fluid = points_of(x, v, rho)
        acc = PushSums()
        acc.rhob = wall_rho[b]
        acc.scale = pressure_scale[0]
        force[b] = -cell_mass * fluid_sums(acc, wall_x[b], fluid, first, second, g, c).a

    return sample_wall_forces


@wp.kernel
def sum_forces_by_object(order: wp.array(dtype=wp.int32), label: wp.array(dtype=wp.int32),
                         wall_x: wp.array(dtype=wp.vec3), force_b: wp.array(dtype=wp.vec3),
                         about: wp.array(dtype=wp.vec3), chunk: int, clock: wp.array(dtype=wp.int32), every: int,
                         force: wp.array2d(dtype=wp.vec3), moment: wp.array2d(dtype=wp.vec3)):
    """Force [N] and moment [N m] about `about[object]` per object: the samples in object order (`order`, their
    object `label`), a chunk of them per thread, one atomic add per object a chunk touches (an atomic per sample
    onto a handful of addresses would serialise)."""
    t = wp.tid()
    slot = sample_slot(clock, every)
    if slot < 0 or slot >= force.shape[0]:
        return
    first = t * chunk
    last = wp.min(first + chunk, order.shape[0])
    current = label[first]
    f = wp.vec3(0.0)
    m = wp.vec3(0.0)
    for k in range(first, last):
        if label[k] != current:
            wp.atomic_add(force, slot, current, f)
            wp.atomic_add(moment, slot, current, m)
            current = label[k]
            f = wp.vec3(0.0)
            m = wp.vec3(0.0)
        b = order[k]
        f += force_b[b]
        m += wp.cross(wall_x[b] - about[current], force_b[b])
    wp.atomic_add(force, slot, current, f)
    wp.atomic_add(moment, slot, current, m)
