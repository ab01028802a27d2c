"""Simulation parameters: what the scene says, and what derives from it, computed in one place."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .emitters import resolve

#: speed of sound over the expected flow speed √(2gH). Mach 0.1 (10×) is the textbook choice, but the flow reaches
#: ~2√(gH) and the dam break measured 1.6-1.9% density error at 10× before the surge hits a wall; 20× measured
#: 0.6-0.7% (issue 4's 1%) for twice the steps (benchmarks/README.md, "Validation"). An impact on a wall is a water
#: hammer, Δρ/ρ0 ~ v/c0, and goes above 1% at any affordable factor: the run warns then.
SOUND_SPEED_FACTOR = 20.0
#: time-step limits besides the CFL condition (Monaghan 1992; Morris et al. 1997)
FORCE_FACTOR = 0.25
VISCOUS_FACTOR = 0.125
#: δ-SPH's explicit diffusion needs dt ≤ F (h/2)² / D, D = δ (h/2) c0: the cup pour (benchmarks/scenes/tuning)
#: ran stable at D dt / (h/2)² = 0.16 and 0.24 and went unstable at 0.32 (ρ down to 0.15 ρ0, 5.8× free fall)
DIFFUSION_FACTOR = 0.2


@dataclasses.dataclass(frozen=True)
class SimParams:
    """Everything the kernels need, SI units.

    spacing: particle lattice spacing s [m]. h: smoothing length (kernel support radius) [m].
    mass: particle mass [kg], calibrated so a full lattice neighbourhood sums to rest_density.
    rest_density: ρ0 [kg/m³]. stiffness: k in p = k (ρ − ρ0) [m²/s²] (= c0²). sound_speed: c0 [m/s].
    viscosity: μ [Pa·s]. artificial_viscosity: Monaghan's α (dimensionless). formulation: "consistent" or
    "muller" (sph_kernels.py says how they differ). gradient_scale: the lattice correction of the pressure
    gradient (`gradient_scale`; 1 for "muller", which is kept as the paper writes it), where "consistent" starts:
    it measures the correction on the fluid's own arrangement once a frame (gradient_kernels.py).
    density: "summation" (the paper's Σ m W each step) or "continuity" (integrated, continuity_kernels.py).
    gravity: [m/s²]. dt: time step [s]. dt_limit: the CFL/force/viscous/diffusion bound [s].
    fixed_dt: whether the scene fixed dt. frame_dt: simulated time between output frames [s]. end_time [s].
    column_height: H [m], the tallest fluid column above the lowest point, which sets the expected speed √(2gH).
    initial_speed: the fastest [[fluid]] block's initial speed [m/s].
    density_diffusion: δ-SPH's δ (0: none; continuity_kernels.py).
    initial_density: "hydrostatic" (resting water starts at its depth's density, particles.hydrostatic_densities)
    or "uniform" (ρ0). shifting: particle shifting's A (0: none; sph_kernels.acceleration_kernel).
    """

    spacing: float
    h: float
    mass: float
    rest_density: float
    stiffness: float
    sound_speed: float
    viscosity: float
    gravity: tuple
    dt: float
    dt_limit: float
    fixed_dt: bool
    frame_dt: float
    end_time: float
    column_height: float
    cfl: float
    artificial_viscosity: float
    formulation: str
    gradient_scale: float
    density: str = "summation"
    initial_speed: float = 0.0
    density_diffusion: float = 0.0
    shifting: float = 0.0
    initial_density: str = "uniform"
    wall_friction: float | None = None  # Monaghan's α against the walls; None: artificial_viscosity

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


# the kernels' normalisations (Müller et al. 2003), written once: the device's constants (model.make_constants)
# and the host's calibrations below read them
def poly6_norm(h: float) -> float:
    """Poly6's 315 / (64 π h⁹): W = norm (h² − r²)³."""
    return 315.0 / (64.0 * math.pi * h**9)


def spiky_norm(h: float) -> float:
    """Spiky's 15 / (π h⁶): W = norm (h − r)³ (the consistent formulation's density kernel)."""
    return 15.0 / (math.pi * h**6)


def spiky_gradient_norm(h: float) -> float:
    """Spiky's gradient 45 / (π h⁶): |∇W| = norm (h − r)² (the device takes the density kernel as a third of it)."""
    return 45.0 / (math.pi * h**6)


def viscosity_laplacian_norm(h: float) -> float:
    """The viscosity kernel's Laplacian 45 / (π h⁶): ∇²W = norm (h − r)."""
    return 45.0 / (math.pi * h**6)


def w_density_numpy(r: np.ndarray, h: float, formulation: str) -> np.ndarray:
    """The density kernel of `formulation` (the same formulas as sph_kernels), for host-side calibration."""
    if formulation == "muller":
        return poly6_norm(h) * np.clip(h * h - r * r, 0.0, None) ** 3
    return spiky_norm(h) * np.clip(h - r, 0.0, None) ** 3


def pressure(rho, stiffness: float, rest_density: float) -> np.ndarray:
    """p = k (ρ − ρ0) clamped at 0 [Pa], float32, as the kernels take it (sph_kernels.pressure_of)."""
    return np.maximum(np.float32(stiffness) * (np.asarray(rho, np.float32) - np.float32(rest_density)), 0).astype(np.float32)


def lattice_mass(spacing: float, h: float, rest_density: float, formulation: str = "consistent") -> float:
    """Mass that makes Σ_j m W(r_ij) = ρ0 for a particle inside a full cubic lattice."""
    reach = int(math.ceil(h / spacing))
    offsets = np.arange(-reach, reach + 1) * spacing
    grid = np.stack(np.meshgrid(offsets, offsets, offsets, indexing="ij"), axis=-1).reshape(-1, 3)
    return rest_density / float(w_density_numpy(np.linalg.norm(grid, axis=1), h, formulation).sum())


def gradient_scale(spacing: float, h: float, mass: float, rest_density: float) -> float:
    """1 / c, where c I = Σ_j V_j (x_j − x_i) ⊗ ∇W_spiky(x_i − x_j) on the particle lattice (exactly I in the
    continuum). With the calibrated mass the volumes V = m / ρ0 are smaller than s³, and at h = 2s the sum is
    about 0.8: uncorrected, the pressure gradient would hold water at rest only at 1.25 × ρ0 g depth."""
    reach = int(math.ceil(h / spacing))
    offsets = np.arange(-reach, reach + 1) * spacing
    grid = np.stack(np.meshgrid(offsets, offsets, offsets, indexing="ij"), axis=-1).reshape(-1, 3)
    r = np.linalg.norm(grid, axis=1)
    r = r[(r > 0) & (r < h)]
    spiky = spiky_gradient_norm(h)
    trace = (mass / rest_density) * float(np.sum(spiky * (h - r) ** 2 * r))  # Σ V (x_j − x_i) · ∇W
    return 3.0 / trace


def time_step_limit(h: float, sound_speed: float, max_speed: float, viscosity: float, rest_density: float,
                    gravity: float, cfl: float, density_diffusion: float = 0.0) -> float:
    """The smallest of the CFL, body-force, viscous-diffusion and density-diffusion limits [s]."""
    limits = [cfl * h / (sound_speed + max_speed)]
    if density_diffusion > 0:
        limits.append(DIFFUSION_FACTOR * (0.5 * h) / (density_diffusion * sound_speed))
    if gravity > 0:
        limits.append(FORCE_FACTOR * math.sqrt(h / gravity))
    if viscosity > 0:
        limits.append(VISCOUS_FACTOR * h * h * rest_density / viscosity)
    return min(limits)


def derive(scene, domain_lower: np.ndarray) -> SimParams:
    """Parameters of `scene`; `domain_lower` is the grid's lower corner (the floor for the column height)."""
    physics, timing = scene.physics, scene.time
    spacing = scene.particle_spacing
    h = physics["smoothing_ratio"] * spacing
    rho0 = physics["rest_density"]
    gravity = np.asarray(physics["gravity"], dtype=np.float64)
    g = float(np.linalg.norm(gravity))
    down = gravity / g if g > 0 else np.array([0.0, -1.0, 0.0])
    tops = [max(float(np.dot(-down, corner)) for corner in box_corners(b.lower, b.upper)) for b in scene.fluid]
    # a nozzle's highest lattice point, and its speed, count as a fluid block's (issue 19)
    nozzles = [resolve(e, spacing, timing["end"], f"{scene.path}: ", h) for e in scene.emitters]
    tops += [float(np.max(n.points @ -down)) for n in nozzles]
    speeds = [float(np.linalg.norm(b.velocity)) for b in scene.fluid] + [n.speed for n in nozzles]
    floor = min(float(np.dot(-down, corner)) for corner in box_corners(domain_lower, domain_lower))
    column = max(tops, default=floor) - floor
    expected_speed = max(math.sqrt(2.0 * g * column), max(speeds, default=0.0))
    if physics["stiffness"] is not None:
        stiffness = physics["stiffness"]
        sound_speed = math.sqrt(stiffness)
    else:
        sound_speed = physics["sound_speed"] or SOUND_SPEED_FACTOR * max(expected_speed, 1e-3)
        stiffness = sound_speed**2
    dt_limit = time_step_limit(h, sound_speed, expected_speed, physics["viscosity"], rho0, g, timing["cfl"],
                               physics["density_diffusion"])
    dt = timing["dt"] if timing["dt"] is not None else dt_limit
    frame_dt = 1.0 / timing["output_rate"]
    formulation = physics["formulation"]
    mass = lattice_mass(spacing, h, rho0, formulation)
    scale = gradient_scale(spacing, h, mass, rho0) if formulation == "consistent" else 1.0
    return SimParams(spacing=spacing, h=h, mass=mass, rest_density=rho0,
                     stiffness=stiffness, sound_speed=sound_speed, viscosity=physics["viscosity"],
                     gravity=tuple(gravity.tolist()), dt=min(dt, frame_dt), dt_limit=dt_limit,
                     fixed_dt=timing["dt"] is not None, frame_dt=frame_dt, end_time=timing["end"],
                     column_height=column, cfl=timing["cfl"], artificial_viscosity=physics["artificial_viscosity"], formulation=formulation,
                     gradient_scale=scale, density=physics["density"], density_diffusion=physics["density_diffusion"],
                     initial_density=physics["initial_density"], shifting=physics["shifting"],
                     wall_friction=physics["artificial_viscosity"] if physics["wall_friction"] is None
                     else physics["wall_friction"],
                     initial_speed=max(speeds, default=0.0))


def box_corners(lower, upper):
    """The 8 corners of the box [lower, upper]."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    return [np.where([(n >> a) & 1 for a in range(3)], upper, lower) for n in range(8)]
