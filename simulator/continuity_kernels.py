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
from the same positions, densities, r and ∇W of the step's start, and added by `integrate_density`; it costs ~20%
of a step at 1M particles on an H100 either way (a second pass here that read ρ_j again: 23%).
"""

import warp as wp

from .sph_kernels import CELL_REACH, CellGrid, Constants, cell_index, cell_of, grad_w_spiky


@wp.func
def wall_compression(xi: wp.vec3, vi: wp.vec3, wall_x: wp.array(dtype=wp.vec3), wall_start: wp.array(dtype=wp.int32),
                     wall_end: wp.array(dtype=wp.int32), g: CellGrid, c: Constants) -> float:
    """Σ_b m_b v_i · ∇W_ib over the wall samples within h (they are at rest)."""
    ci = cell_of(xi, g)
    total = float(0.0)
    for dx in range(-CELL_REACH, CELL_REACH + 1):
        for dy in range(-CELL_REACH, CELL_REACH + 1):
            cx = ci[0] + dx
            cy = ci[1] + dy
            if cx >= 0 and cx < g.dims[0] and cy >= 0 and cy < g.dims[1]:
                first = cell_index(wp.vec3i(cx, cy, wp.max(ci[2] - CELL_REACH, 0)), g)
                last = cell_index(wp.vec3i(cx, cy, wp.min(ci[2] + CELL_REACH, g.dims[2] - 1)), g)
                for b in range(wall_start[first], wall_end[last]):
                    d = xi - wall_x[b]
                    total += wp.dot(vi, grad_w_spiky(d, wp.length(d), c))
    return c.boundary_mass * total


@wp.kernel
def compute_density_rate_sorted(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3),
                                cell_start: wp.array(dtype=wp.int32), cell_end: wp.array(dtype=wp.int32),
                                g: CellGrid, c: Constants, wall_x: wp.array(dtype=wp.vec3),
                                wall_start: wp.array(dtype=wp.int32), wall_end: wp.array(dtype=wp.int32),
                                rate: wp.array(dtype=float)):
    i = wp.tid()
    xi = x[i]
    vi = v[i]
    ci = cell_of(xi, g)
    total = float(0.0)
    for dx in range(-CELL_REACH, CELL_REACH + 1):
        for dy in range(-CELL_REACH, CELL_REACH + 1):
            cx = ci[0] + dx
            cy = ci[1] + dy
            if cx >= 0 and cx < g.dims[0] and cy >= 0 and cy < g.dims[1]:
                first = cell_index(wp.vec3i(cx, cy, wp.max(ci[2] - CELL_REACH, 0)), g)
                last = cell_index(wp.vec3i(cx, cy, wp.min(ci[2] + CELL_REACH, g.dims[2] - 1)), g)
                for j in range(cell_start[first], cell_end[last]):
                    d = xi - x[j]
                    total += wp.dot(vi - v[j], grad_w_spiky(d, wp.length(d), c))  # zero for j = i
    rate[i] = c.mass * total + wall_compression(xi, vi, wall_x, wall_start, wall_end, g, c)


@wp.kernel
def compute_density_rate_linked(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3),
                                head: wp.array(dtype=wp.int32), next_in_cell: wp.array(dtype=wp.int32),
                                g: CellGrid, c: Constants, wall_x: wp.array(dtype=wp.vec3),
                                wall_start: wp.array(dtype=wp.int32), wall_end: wp.array(dtype=wp.int32),
                                rate: wp.array(dtype=float)):
    i = wp.tid()
    xi = x[i]
    vi = v[i]
    ci = cell_of(xi, g)
    total = float(0.0)
    for dx in range(-CELL_REACH, CELL_REACH + 1):
        for dy in range(-CELL_REACH, CELL_REACH + 1):
            for dz in range(-CELL_REACH, CELL_REACH + 1):
                cj = wp.vec3i(ci[0] + dx, ci[1] + dy, ci[2] + dz)
                if cj[0] >= 0 and cj[0] < g.dims[0] and cj[1] >= 0 and cj[1] < g.dims[1] and cj[2] >= 0 and cj[2] < g.dims[2]:
                    j = head[cell_index(cj, g)]
                    while j >= 0:
                        d = xi - x[j]
                        total += wp.dot(vi - v[j], grad_w_spiky(d, wp.length(d), c))
                        j = next_in_cell[j]
    rate[i] = c.mass * total + wall_compression(xi, vi, wall_x, wall_start, wall_end, g, c)


@wp.kernel
def integrate_density(rho: wp.array(dtype=float), rate: wp.array(dtype=float), diffusion: wp.array(dtype=float),
                      dt: float, rho_new: wp.array(dtype=float)):
    """ρ' = ρ + (dρ/dt + the diffusion's rate) dt; `diffusion` has one entry per particle, or none (δ = 0)."""
    i = wp.tid()
    if diffusion.shape[0] > 0:
        rho_new[i] = rho[i] + (rate[i] + diffusion[i]) * dt
    else:
        rho_new[i] = rho[i] + rate[i] * dt
