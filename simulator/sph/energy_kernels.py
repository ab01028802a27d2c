"""The energy budget in Warp kernels: kinetic, potential and the equation of state's elastic energy, summed once
a frame (solver.diagnostics reads them; pipeline/health.py weighs them against the start).

The elastic energy of p = k (ρ − ρ0), clamped at 0, per unit mass: e(ρ) = ∫ p / ρ² dρ from ρ0, that is
k (ln(ρ/ρ0) + ρ0/ρ − 1) above ρ0 and 0 below. The pressure forces (sph_kernels.py) are −∂/∂x of Σ m e(ρ) over
the fluid and the wall samples, times the gradient correction s: what the consistent scheme conserves with the
kinetic and potential energy is s Σ m e(ρ), so that is what is summed. Sums are float64: a million float32 terms
summed in float32 would lose the 0.1% a budget must see.
"""

import warp as wp

from .sph_kernels import Constants


@wp.func
def elastic_energy_per_mass(rho: float, c: Constants) -> wp.float64:
    """e(ρ) [J/kg] of the clamped equation of state (0 at and below ρ0, where the pressure is clamped to 0), in
    float64: ln(ρ/ρ0) + ρ0/ρ − 1 ≈ ½ (ρ/ρ0 − 1)² cancels to nothing in float32 at 0.3% compression."""
    if rho <= c.rest_density:
        return wp.float64(0.0)
    ratio = wp.float64(rho) / wp.float64(c.rest_density)
    return wp.float64(c.stiffness) * (wp.log(ratio) + wp.float64(1.0) / ratio - wp.float64(1.0))


@wp.func
def add_particle_energy(x: wp.vec3, v: wp.vec3, rho: float, c: Constants, floor: float, scale: float,
                        totals: wp.array(dtype=wp.float64)):
    """totals += one fluid particle's [kinetic ½ m v², potential m |g| (height above the floor), elastic s m e(ρ)]
    [J] (the budget's sums, and what a sink takes out of them)."""
    g = wp.length(c.gravity)
    height = float(0.0)
    if g > 0.0:
        height = -wp.dot(x, c.gravity) / g - floor
    wp.atomic_add(totals, 0, wp.float64(0.5 * c.mass * wp.dot(v, v)))
    wp.atomic_add(totals, 1, wp.float64(c.mass * g * height))
    wp.atomic_add(totals, 2, wp.float64(scale * c.mass) * elastic_energy_per_mass(rho, c))


@wp.kernel
def sum_fluid_energy(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), rho: wp.array(dtype=float),
                     c: Constants, floor: float, pressure_scale: wp.array(dtype=float),
                     totals: wp.array(dtype=wp.float64)):
    """totals += [kinetic ½ m v², potential m |g| (height above the floor), elastic s m e(ρ)] [J]. Height is
    along −g from `floor` (the domain's lowest point along it): the potential energy the water could release."""
    i = wp.tid()
    add_particle_energy(x[i], v[i], rho[i], c, floor, pressure_scale[0], totals)


@wp.kernel
def sum_wall_energy(wall_rho: wp.array(dtype=float), c: Constants, pressure_scale: wp.array(dtype=float),
                    totals: wp.array(dtype=wp.float64)):
    """totals[2] += s m_b e(ρ_b) over the wall samples (their compression is part of the energy the walls'
    pressure push stores and gives back)."""
    b = wp.tid()
    wp.atomic_add(totals, 2, wp.float64(pressure_scale[0] * c.boundary_mass) * elastic_energy_per_mass(wall_rho[b], c))
