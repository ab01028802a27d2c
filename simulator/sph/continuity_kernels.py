"""Density by the continuity equation (physics.density = "continuity", the default with the consistent
formulation): dρ_i/dt = Σ_j m (v_i − v_j) · ∇W_ij, and
the walls' share Σ_b m_b v_i · ∇W_ib (samples at rest), instead of the paper's summation Σ_j m W_ij.

Why: the summation counts neighbours, and a particle at a free surface has fewer, so the top layers carry no
pressure until they pack denser than the bulk: in the tank at rest the surface ends 0.3 spacings low and the
pressure below it reads +2 … +5% against the depth (benchmarks/README.md). The continuity equation is the time
derivative of the same sum, so it changes density exactly as the summation would, but it starts from ρ0 and never
counts the missing neighbours: the top layer keeps the lattice's spacing. What it gives up: the density is carried
(sorted with the particles) and integrated, so errors accumulate instead of being recomputed each step.

The rate is taken with the velocities after the kick (v^{n+1}, at the positions the neighbour lists hold): the
density then advances like the positions do (symplectic Euler); with the velocities before it the acoustic
oscillation between pressure and density grows every step (forward Euler) and the tank blows up within 0.1 s.

Density diffusion (δ-SPH; physics.density_diffusion = δ): the rate gains δ (h/2) c0 ∇²(ρ − ρ_H), with
Brookshaw's Laplacian 2 Σ_j V (ρ_ij − ρ_H,ij) (x_ij · ∇W_ij) / (r² + η²) over fluid neighbours only (Molteni &
Colagrossi 2009; the hydrostatic part ρ_H,ij = (ρ0 / k) g · x_ij is Fourtakas et al. 2019's, DualSPHysics' "DDT"
form, so that still water's density gradient is not diffused away). Why: the integrated density carries every
impact's noise and drifts where a particle leaves the bulk (a droplet keeps the low density it left with, and the
pressure clamp gives nothing to pull it back): a diffused density relaxes back to its neighbours'.
V = m / ρ0, not DualSPHysics' m / ρ_j: the pair terms are then antisymmetric (the diffusion moves density, Σ ρ
stays), and a neighbour whose density has fallen (spray, down to 0.4 ρ0) does not raise the diffusion number:
with m / ρ_j the explicit diffusion went unstable there (benchmarks/scenes/dragon_pour.toml diverged at t = 0.26 s,
compressed 810%, at δ = 0.1). The pair term is `sph_kernels.density_diffusion_pair`, taken inside `pair_force`
from the same positions, densities, r and ∇W of the step's start, left in the new density's slot and added
there by `density_rate_kernel`; it costs ~20% of a step at 1M particles on an H100 either way (a second pass here
that read ρ_j again: 23%).
"""

import functools

import warp as wp

from .approx import length_approx
from .cells import CELL_REACH, CellGrid, near_samples
from .fetch import vec3_at
from .lanes import lane_sum
from .sph_kernels import Constants, grad_w_spiky
from .walks import WALL_REACH, Points, generated_kernel, lane_walk, points_of


@wp.struct
class RateSums:
    """Particle i's velocity and its density rate's sum so far (over m, or m_b for the wall samples)."""

    vi: wp.vec3
    total: float


@wp.func
def compression_pair(acc: RateSums, xi: wp.vec3, j: int, fluid: Points, c: Constants) -> RateSums:
    """Adds (v_i − v_j) · ∇W_ij of fluid neighbour j (zero for j = i)."""
    d = xi - vec3_at(fluid.x, j)
    r = length_approx(d)
    if r < c.h:  # beyond h (as grad_w_spiky tests it) a pair adds zero: no velocity read
        acc.total += wp.dot(acc.vi - vec3_at(fluid.v, j), grad_w_spiky(d, r, c))
    return acc


@wp.func
def wall_compression_pair(acc: RateSums, xi: wp.vec3, b: int, samples: Points, c: Constants) -> RateSums:
    """Adds v_i · ∇W_ib of wall sample b (at rest)."""
    d = xi - vec3_at(samples.x, b)
    acc.total += wp.dot(acc.vi, grad_w_spiky(d, length_approx(d), c))
    return acc


@functools.cache
def density_rate_kernel(method: str, lanes: int = 1, wall_method: str = "sorted"):
    """ρ' = ρ + (dρ/dt + δ-SPH's rate) dt, dρ_i/dt = m Σ_j (v_i − v_j) · ∇W_ij + m_b Σ_b v_i · ∇W_ib, the fluid's
    neighbours found by `method`; with δ > 0 (c.diffusion) `rho_new` holds δ-SPH's rate on entry, from the
    acceleration pass (sph_kernels.acceleration_kernel), and each particle's entry is read before it is
    overwritten."""
    fluid_sum = lane_walk(compression_pair, method, CELL_REACH, lanes)
    wall_sum = lane_walk(wall_compression_pair, wall_method, WALL_REACH, lanes)

    @generated_kernel
    def compute_density_rate(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3),
                             first: wp.array(dtype=wp.int32), second: wp.array(dtype=wp.int32),
                             g: CellGrid, c: Constants, wall_x: wp.array(dtype=wp.vec3),
                             wall_first: wp.array(dtype=wp.int32), wall_second: wp.array(dtype=wp.int32),
                             wall_grid: CellGrid,
                             wall_near: wp.array(dtype=wp.uint8),
                             rho: wp.array(dtype=float), dt: float,
                             rho_new: wp.array(dtype=float)):
        t = wp.tid()
        i = t // wp.static(lanes)
        lane = t - i * wp.static(lanes)  # sph_kernels.acceleration_kernel's lanes
        xi = x[i]
        fluid = points_of(x, v)
        samples = points_of(wall_x)
        own = RateSums()
        own.vi = v[i]
        own.total = 0.0
        fluid_rate = fluid_sum(own, xi, fluid, first, second, g, c, lane).total
        own.total = 0.0
        wall_rate = float(0.0)
        if near_samples(xi, wall_grid, wall_near):  # far from every wall the walk would add nothing
            wall_rate = wall_sum(own, xi, samples, wall_first, wall_second, wall_grid, c, lane).total
        rate = c.mass * fluid_rate + c.boundary_mass * wall_rate
        if wp.static(lanes > 1):
            rate = lane_sum(rate, wp.static(lanes))
            if lane != 0:
                return
        if c.diffusion > 0.0:
            rho_new[i] = rho[i] + (rate + rho_new[i]) * dt
        else:
            rho_new[i] = rho[i] + rate * dt

    return compute_density_rate
