"""SPH in Warp kernels (Müller, Charypar & Gross 2003, the paper's eqs. 1-6), in two formulations.

- "muller": the paper's exactly: density with poly6 (eq. 3), pressure force with the spiky gradient and the
  averaged pressure (p_i + p_j) / (2 ρ_j) (eq. 5), viscosity with the viscosity kernel's Laplacian (eq. 6).
- "consistent" (default): the same spiky gradient and viscosity term, but the density's kernel is the spiky one
  itself (summed here with density = "summation"; its rate, continuity_kernels.py, by default) and the pressure term is the symmetric p_i/ρ_i² + p_j/ρ_j². Then the pressure force is the exact
  gradient of the fluid's compression energy and the scheme conserves energy up to the viscous terms.
  Why: with poly6 density and a spiky force (the paper's pairing) no energy is conserved, and a tank at rest
  gains kinetic energy from its own pressure until it splashes (tests/test_sph.py and benchmarks measure it).

Walls (both formulations): the solid voxels within h of a free voxel are boundary samples at rest with their own
density and pressure (wall_kernels.py, wall.py); a particle's density includes them, and they push it with the
same pressure and artificial viscosity terms as a fluid neighbour at rest (`wall_push_pair`).

Smoothing functions are named w_* / grad_w_* / lap_w_*; Warp kernels by verbs. Each pair interaction is written
once, as a `*_pair` function, and the kernels that visit neighbours are made from it for either neighbour method
(walks.py; `density_kernel(method)`, `acceleration_kernel(method)`).
"""

import functools

import warp as wp

from .approx import length_approx, sqrt_approx
from .cells import CELL_REACH, CellGrid, near_samples
from .collision_kernels import VoxelField, swept_collision
from .fetch import float_at, vec3_at
from .lanes import lane_sum, lane_sum_vec3
from .walks import (
    WALL_REACH,
    Points,
    generated_kernel,
    lane_walk,
    points_of,
    stencil_walk,
)


@wp.struct
class Constants:
    """Per-run constants, SI units. h: support radius [m]; mass [kg]; rest_density ρ0 [kg/m³];
    stiffness k [m²/s²]; viscosity μ [Pa·s]; gravity [m/s²]; poly6, spiky, visc: the kernels' normalisations;
    boundary_mass: mass a wall sample (a solid voxel) stands for [kg] (a fluid particle's mass scaled to the
    voxel's volume);
    av_alpha_c0: Monaghan's artificial viscosity α times the sound speed [m/s]; av_h: its length scale [m];
    av_wall_alpha_c0: the same against the wall samples (the wall's friction: [physics] wall_friction × c0);
    muller: 1 for the paper's formulation, 0 for the consistent one (the pressure gradient's correction is no
    constant: the acceleration kernels read it from the device, gradient_kernels.py);
    diffusion: δ-SPH's δ (h/2) c0 · 2 m / ρ0 [m⁵/s], 0 for none; hydrostatic: ρ0 / k [kg s²/m⁵], the density
    gradient per unit of g · x in still water (both continuity_kernels.py);
    shifting: particle shifting's A (0 for none); surface_divergence: ∇·r (lattice-corrected, 3 in the bulk) below
    which a particle is at a free surface and is not shifted (`shift_direction`)."""

    h: float
    h2: float
    mass: float
    rest_density: float
    stiffness: float
    viscosity: float
    gravity: wp.vec3
    poly6: float
    spiky: float
    visc: float
    boundary_mass: float
    av_alpha_c0: float
    av_wall_alpha_c0: float
    av_h: float
    muller: int
    diffusion: float
    hydrostatic: float
    shifting: float
    surface_divergence: float


@wp.func
def w_poly6(r2: float, c: Constants) -> float:
    """Poly6: 315 / (64 π h⁹) (h² − r²)³ for r < h (the paper's density, eq. 3)."""
    if r2 >= c.h2:
        return 0.0
    q = c.h2 - r2
    return c.poly6 * q * q * q


@wp.func
def w_spiky(r2: float, c: Constants) -> float:
    """Spiky: 15 / (π h⁶) (h − r)³ for r < h; its gradient is `grad_w_spiky`."""
    if r2 >= c.h2:
        return 0.0
    q = c.h - sqrt_approx(r2)
    return c.spiky / 3.0 * q * q * q


@wp.func
def w_density(r2: float, c: Constants) -> float:
    if c.muller == 1:
        return w_poly6(r2, c)
    return w_spiky(r2, c)


@wp.func
def grad_w_spiky(d: wp.vec3, r: float, c: Constants) -> wp.vec3:
    """Spiky gradient: −45 / (π h⁶) (h − r)² d / r (pressure, eq. 5); zero at r = 0."""
    if r >= c.h or r <= 1.0e-12:
        return wp.vec3(0.0)
    q = c.h - r
    return d * wp.div_approx(-c.spiky * q * q, r)


@wp.func
def lap_w_viscosity(r: float, c: Constants) -> float:
    """Viscosity kernel's Laplacian: 45 / (π h⁶) (h − r) (eq. 6)."""
    if r >= c.h:
        return 0.0
    return c.visc * (c.h - r)


@wp.func
def pressure_of(rho: float, c: Constants) -> float:
    """Eq. 4, p = k (ρ − ρ0), clamped at 0: a free-surface particle lacks neighbours, and a negative pressure
    there would pull particles into clumps (tensile instability)."""
    return wp.max(c.stiffness * (rho - c.rest_density), 0.0)


@wp.func
def pressure_term(pi: float, rhoi: float, pj: float, rhoj: float, c: Constants) -> float:
    """The factor of ∇W in the pressure force density on i: eq. 5's −(p_i + p_j) / (2 ρ_j), or the symmetric
    −ρ_i (p_i/ρ_i² + p_j/ρ_j²) (both give a_i = −∇p/ρ in the continuum)."""
    if c.muller == 1:
        return wp.div_approx(-(pi + pj), 2.0 * rhoj)
    return -rhoi * (wp.div_approx(pi, rhoi * rhoi) + wp.div_approx(pj, rhoj * rhoj))


@wp.func
def pair_force(d: wp.vec3, r: float, vi: wp.vec3, pi: float, rhoi: float, vj: wp.vec3, rhoj: float,
               c: Constants, scale: float):
    """Force density on i from j (d = x_i − x_j, r = `length_approx(d)`: the caller's test r < h took both, and
    the GPU does not merge two inline-assembly square roots of the same d), without the common factor m, δ-SPH's
    density rate on i from j (`density_diffusion_pair`, 0 when c.diffusion = 0) and ∇W_ij (particle shifting sums
    it): pressure (eq. 5,
    times the gradient correction `scale`), viscosity (eq. 6), and Monaghan's artificial viscosity on approaching
    pairs.

    Why the artificial term: Müller's kernels give the pressure force from the spiky gradient but the density
    from poly6, so the scheme does not conserve energy; with water's viscosity alone a tank at rest heats up
    until it splashes. Monaghan's term (α ≈ 0.02–0.1 in weakly compressible SPH) removes that energy where
    particles approach and leaves separating and shearing pairs alone."""
    pj = pressure_of(rhoj, c)
    grad = grad_w_spiky(d, r, c)
    diffusion = float(0.0)
    if c.diffusion > 0.0:  # the same pair's d, r and ∇W: δ-SPH costs its few flops, not a second pass
        diffusion = density_diffusion_pair(d, r, grad, rhoi, rhoj, c)
    f = grad * (pressure_term(pi, rhoi, pj, rhoj, c) * scale)
    f += (vj - vi) * wp.div_approx(c.viscosity * lap_w_viscosity(r, c), rhoj)
    # approaching pairs only, without a branch: a separating pair's approach is 0 and adds exactly 0 (in a flow a
    # warp runs the branch for nearly every pair anyway, benchmarks/README.md "the warps diverge")
    approach = wp.min(wp.dot(vi - vj, d), 0.0)
    mu = wp.div_approx(c.av_h * approach, r * r + 0.01 * c.av_h * c.av_h)
    f += grad * wp.div_approx(c.av_alpha_c0 * mu * rhoi, 0.5 * (rhoi + rhoj))
    return f, diffusion, grad


@wp.func
def density_diffusion_pair(d: wp.vec3, r: float, grad: wp.vec3, rhoi: float, rhoj: float, c: Constants) -> float:
    """δ-SPH's rate on i from fluid neighbour j [kg/(m³ s)], given d = x_i − x_j, r = |d| and grad = ∇W_ij:
    δ (h/2) c0 · 2 V (ρ_ij − ρ_H,ij) (x_ij · ∇W) / (r² + η²), V = m / ρ0, ρ_H,ij = (ρ0 / k) g · x_ij
    (continuity_kernels.py says why each; c.diffusion holds δ (h/2) c0 · 2 m / ρ0)."""
    jump = rhoi - rhoj - c.hydrostatic * wp.dot(c.gravity, d)
    return wp.div_approx(c.diffusion * jump * wp.dot(d, grad), r * r + 0.01 * c.av_h * c.av_h)


@wp.func
def density_pair(total: float, xi: wp.vec3, j: int, points: Points, c: Constants) -> float:
    """Adds W(|x_i − x_j|) (the density kernel): the fluid's sum for a particle or a wall sample, and the wall
    samples' for a particle (the neighbours a particle at a wall lacks: the paper has none, and without them wall
    particles are underdense, carry no pressure, and the fluid sinks into the wall)."""
    return total + w_density(wp.length_sq(xi - vec3_at(points.x, j)), c)


@functools.cache
def density_kernel(method: str, wall_method: str = "sorted"):
    """ρ_i = m Σ_j W_ij + m_b Σ_b W_ib, the fluid's neighbours found by `method`, the wall samples by their cells
    (`wall_method`: their table's, wall.WallSamples.method)."""
    fluid_sum = stencil_walk(density_pair, method)
    wall_sum = stencil_walk(density_pair, wall_method, WALL_REACH)

    @generated_kernel
    def compute_density(x: wp.array(dtype=wp.vec3), first: wp.array(dtype=wp.int32),
                        second: wp.array(dtype=wp.int32), g: CellGrid, c: Constants,
                        wall_x: wp.array(dtype=wp.vec3), wall_first: wp.array(dtype=wp.int32),
                        wall_second: wp.array(dtype=wp.int32), wall_grid: CellGrid, rho: wp.array(dtype=float)):
        i = wp.tid()
        xi = x[i]
        fluid = points_of(x)
        samples = points_of(wall_x)
        rho[i] = c.mass * fluid_sum(float(0.0), xi, fluid, first, second, g, c) + \
            c.boundary_mass * wall_sum(float(0.0), xi, samples, wall_first, wall_second, wall_grid, c)

    return compute_density


@wp.func
def wall_pair_push(d: wp.vec3, r: float, vi: wp.vec3, pi: float, rhoi: float, rhob: float, c: Constants):
    """The push of the wall sample b at rest on fluid particle i (d = x_i − x_b, r = `length_approx(d)`), as two
    terms of its acceleration a_ib = pressure · m_b scale / ρ_i + friction · m_b [m/s²]: the pressure term ∇W (−ρ_i (p_i/ρ_i² + p_b/ρ_b²))
    and Monaghan's artificial viscosity against a neighbour at rest. Written once for both sides: the fluid's
    acceleration (`wall_push_pair`) and the force of the fluid on the wall (observe_kernels.py). Two terms, not
    their sum, so that the fluid's sum over samples scales each once, as it always has (same rounding); and ∇W_ib
    (particle shifting sums it)."""
    grad = grad_w_spiky(d, r, c)
    pressure = grad * pressure_term(pi, rhoi, pressure_of(rhob, c), rhob, c)
    approach = wp.min(wp.dot(vi, d), 0.0)  # approaching only, without a branch (pair_force says why)
    mu = wp.div_approx(c.av_h * approach, r * r + 0.01 * c.av_h * c.av_h)
    friction = grad * wp.div_approx(c.av_wall_alpha_c0 * mu, 0.5 * (rhoi + rhob))
    return pressure, friction, grad


@wp.struct
class ForceSums:
    """What particle i carries through its walk over the fluid: its own state and the sums of `fluid_force_pair`
    (force density over m, δ-SPH's rate, particle shifting's Σ ∇W_ij and Σ (x_j − x_i) · ∇W_ij)."""

    i: int
    vi: wp.vec3
    pi: float
    rhoi: float
    scale: float
    force: wp.vec3
    diffused: float
    crowding: wp.vec3
    divergence: float


@wp.func
def fluid_force_pair(acc: ForceSums, xi: wp.vec3, j: int, fluid: Points, c: Constants) -> ForceSums:
    """`pair_force` of fluid neighbour j added to i's sums; particle shifting's two sums when it is on."""
    # beyond h a pair adds zeros: read nothing more (r < h as the kernels test it, so that no sum changes)
    d = xi - vec3_at(fluid.x, j)
    r = length_approx(d)
    if j != acc.i and r < c.h:
        f, diffusion_ij, grad = pair_force(d, r, acc.vi, acc.pi, acc.rhoi, vec3_at(fluid.v, j),
                                           float_at(fluid.rho, j), c, acc.scale)
        acc.force += f
        acc.diffused += diffusion_ij
        if c.shifting > 0.0:
            acc.crowding += grad
            acc.divergence -= wp.dot(d, grad)
    return acc


@wp.struct
class WallSums:
    """What particle i carries through its walk over the wall samples: its own state and the sums of
    `wall_push_pair` (pressure and friction terms, shifting's two sums)."""

    vi: wp.vec3
    pi: float
    rhoi: float
    pressure: wp.vec3
    viscous: wp.vec3
    crowding: wp.vec3
    divergence: float


@wp.func
def wall_push_pair(acc: WallSums, xi: wp.vec3, b: int, samples: Points, c: Constants) -> WallSums:
    """The push of wall sample b (`wall_pair_push`), −m_b (p_i/ρ_i² + p_b/ρ_b²) ∇W(x_i − x_b) and the artificial
    viscosity, the sample at rest with its own density ρ_b (its solid neighbours and the fluid near it,
    wall_kernels.py) and pressure p_b; with particle shifting on (c.shifting > 0) also the sample's shares of ∇C
    and ∇·r (`shift_direction`), from the same loop.

    Why this form: summed, it is −∂/∂x_i of the total compression energy Σ m e(ρ) of fluid *and* samples (the p_i
    term from the sample in ρ_i, the p_b term from the particle in ρ_b), so the wall does no net work and the
    consistent scheme still conserves energy; and p_b follows the fluid next to it, so the push is close to a
    mirror's 2 p/ρ² ∇W.
    With the p_i term alone (samples without a pressure) the push is half that, and wall particles compress
    until it balances: ~20% overpressure within 2h of a wall and a sinking free surface (benchmarks/validate.py).
    The artificial viscosity only takes energy out; it is the wall's friction (without it nothing slows a flow
    along a wall that the pressure keeps off the wall, and the dam break's surge front runs further ahead)."""
    d = xi - vec3_at(samples.x, b)
    r = length_approx(d)
    if r < c.h:  # beyond h a pair adds zeros: read nothing more
        p, f, grad = wall_pair_push(d, r, acc.vi, acc.pi, acc.rhoi, float_at(samples.rho, b), c)
        acc.pressure += p
        acc.viscous += f
        if c.shifting > 0.0:
            acc.crowding += grad
            acc.divergence -= wp.dot(d, grad)
    return acc


@wp.func
def shift_direction(crowding: wp.vec3, divergence: float, wall_crowding: wp.vec3, wall_divergence: float,
                    c: Constants, scale: float) -> wp.vec3:
    """Particle shifting's ∇C_i = Σ_j V_j ∇W_ij over the fluid (`crowding`, Σ ∇W_ij, V = m / ρ0) and the wall
    samples (`wall_crowding`, already times their volumes: `acceleration_kernel`), or 0 at a free surface: where
    ∇·r = Σ V (x_j − x_i) · ∇W, times the lattice correction, falls below c.surface_divergence (3 in a full
    neighbourhood), shifting along ∇C would pull the surface's particles outwards into the gap (Lind et al. 2012;
    DualSPHysics' free-surface threshold). The step moves the particle by −A (h/2) |v| dt ∇C (`acceleration_kernel`)."""
    volume = c.mass / c.rest_density
    if (divergence * volume + wall_divergence) * scale < c.surface_divergence:
        return wp.vec3(0.0)
    return crowding * volume + wall_crowding


#: registers a thread of the acceleration pass with the collision inside may take on CUDA (None: the compiler's
#: choice). The collision's march wants 118 and a stack frame (benchmarks/kernel_resources.py), which would halve
#: the walk's occupancy for a path few particles take; capped at the walk's own 64, its rare path spills instead.
FUSED_MAX_REGISTERS = 64


@functools.cache
def acceleration_kernel(method: str, lanes: int = 1, collide: bool = False, wall_method: str = "sorted"):
    """Eq. 2 with the sign note: a = g + (F_pressure + F_viscosity) / ρ + the walls' push, and the step it makes:
    symplectic Euler, v' = v + a dt, x' = x + v' dt (the collision corrects both next); with particle shifting on
    (c.shifting > 0) x' also moves by −A (h/2) |v'| dt ∇C (`shift_direction`; Lind et al. 2012, DualSPHysics'
    form: particles drift from crowded to sparse places, so the lattice neither clumps nor opens gaps). δ-SPH's
    density rate goes into `rho_new` when c.diffusion > 0 (the same neighbours, positions and densities), where the
    density rate's pass reads it and writes the new density over it (a particle's own slot: no array of its own,
    4 B a particle less). The fluid's neighbours found by `method`, the wall samples by their cells.

    Why the step is here, not a kernel of its own: a and ∇C never leave the thread (12-24 B a particle less, and
    one launch and pass less a step). With `lanes` > 1 (lanes.py) that many threads share a particle: launched
    over n × lanes threads, each walks its share of the columns, and the particle's first lane writes.

    collide: the swept collision (collision_kernels.swept_collision) on the step before it is written, where
    nothing comes between them (no inlet): one launch and a pass over x, x' and v' less a step."""
    fluid_sums = lane_walk(fluid_force_pair, method, CELL_REACH, lanes)
    wall_sums = lane_walk(wall_push_pair, wall_method, WALL_REACH, lanes)
    settings = {"cuda_max_registers": FUSED_MAX_REGISTERS} if collide and FUSED_MAX_REGISTERS else {}

    @functools.partial(generated_kernel, **settings)
    def compute_acceleration(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), rho: wp.array(dtype=float),
                             first: wp.array(dtype=wp.int32), second: wp.array(dtype=wp.int32), g: CellGrid,
                             c: Constants, wall_x: wp.array(dtype=wp.vec3), wall_rho: wp.array(dtype=float),
                             wall_first: wp.array(dtype=wp.int32), wall_second: wp.array(dtype=wp.int32),
                             wall_grid: CellGrid, wall_near: wp.array(dtype=wp.uint8),
                             pressure_scale: wp.array(dtype=float), dt: float, field: VoxelField,
                             rho_new: wp.array(dtype=float), x_new: wp.array(dtype=wp.vec3),
                             v_new: wp.array(dtype=wp.vec3), contacts: wp.array(dtype=wp.int32)):
        t = wp.tid()
        i = t // wp.static(lanes)
        lane = t - i * wp.static(lanes)
        xi = x[i]
        fluid = points_of(x, v, rho)
        own = ForceSums()
        own.i = i
        own.vi = v[i]
        own.pi = pressure_of(rho[i], c)
        own.rhoi = rho[i]
        own.scale = pressure_scale[0]  # the gradient correction, measured on the device (gradient_kernels.py)
        own = fluid_sums(own, xi, fluid, first, second, g, c, lane)
        samples = points_of(wall_x, wall_rho)
        wall = WallSums()
        wall.vi = own.vi
        wall.pi = own.pi
        wall.rhoi = own.rhoi
        if near_samples(xi, wall_grid, wall_near):  # far from every wall the walk would add nothing
            wall = wall_sums(wall, xi, samples, wall_first, wall_second, wall_grid, c, lane)
        if wp.static(lanes > 1):  # every lane gets the particle's sums; the first writes
            own.force = lane_sum_vec3(own.force, wp.static(lanes))
            own.diffused = lane_sum(own.diffused, wp.static(lanes))
            wall.pressure = lane_sum_vec3(wall.pressure, wp.static(lanes))
            wall.viscous = lane_sum_vec3(wall.viscous, wp.static(lanes))
            if c.shifting > 0.0:
                own.crowding = lane_sum_vec3(own.crowding, wp.static(lanes))
                own.divergence = lane_sum(own.divergence, wp.static(lanes))
                wall.crowding = lane_sum_vec3(wall.crowding, wp.static(lanes))
                wall.divergence = lane_sum(wall.divergence, wp.static(lanes))
            if lane != 0:
                return
        wall_volume = c.boundary_mass / c.rest_density
        wall_a = wall.pressure * (c.boundary_mass * own.scale / own.rhoi) + wall.viscous * c.boundary_mass
        a = c.gravity + own.force * (c.mass / own.rhoi) + wall_a
        if c.diffusion > 0.0:
            rho_new[i] = own.diffused
        vi = own.vi + a * dt
        xn = xi + vi * dt
        if c.shifting > 0.0:
            shift = shift_direction(own.crowding, own.divergence, wall.crowding * wall_volume,
                                    wall.divergence * wall_volume, c, own.scale)
            xn = xn - shift * (c.shifting * c.av_h * wp.length(vi) * dt)
        if wp.static(collide):
            xn, vi = swept_collision(xi, xn, vi, dt, field, contacts)
        v_new[i] = vi
        x_new[i] = xn

    return compute_acceleration
