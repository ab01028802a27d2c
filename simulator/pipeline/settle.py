"""Still water's settling before t = 0 (issue 15's packing step): the seeded water relaxes under its own forces,
its velocities zeroed whenever its kinetic energy falls (a quench), and the run starts from where it came to rest.

Why: a cubic lattice under pressure is not a stable arrangement of SPH particles (likely because central pair
forces give a simple cubic lattice no stiffness against shear; the runs show the effect, not the reason), so still
water seeded on one rearranges by itself, deepest first, where the pressure is highest: in the rocker-arm tank at 0.005 the bottom four layers moved 0.1-0.3 spacings within 0.1 s at up to
0.057 m/s, over issue 15's bound of 0.05 √(gH) (benchmarks/README.md "Settling"). Letting that happen before the
run, and taking out the energy it releases, leaves water that starts still. A quench at the kinetic energy's peaks
takes the energy out at the moment the particles pass their new equilibrium (the FIRE idea, globally), where a
damping force would also slow the rearrangement it is there to let finish.

`settle_time` decides how long (the scene's [time] settle, "auto" by default: only water that is still and held
on every side but the top, a tank, for `settle_periods` √(H/g)); `settle` runs it on a solver.
"""

from __future__ import annotations

import math

import numpy as np

from foundation.errors import SimulationError

from .health import divergence, settling_instability_message
from .particles import where_free

#: how long "auto" settles, in units of √(H/g) (H the water's depth): SETTLE_PERIODS, or SETTLE_PERIODS_PER_LAYER
#: for each of the water's H / spacing layers where that is longer. The rearrangement takes longer the more layers
#: it has to work through (H100, max speed after 0.1 s of a 1 s run against the bound 0.05 √(gH); benchmarks/README.md
#: "Settling"): the box tank at rest, 15 layers, met it after 5.5 periods; the rocker arm, 24 layers, after 5.5
#: (0.031 m/s, bound 0.055), 48 layers after 10 (0.048, bound 0.056; 0.065 after 5.5); the box tank, 60 layers, after
#: 18 (0.053, bound 0.086; 0.124 after 5.5, 0.143 after 10)
SETTLE_PERIODS = 5.5
SETTLE_PERIODS_PER_LAYER = 0.3
#: steps between two looks at the kinetic energy (each a reduction and a copy to the host)
CHECK_STEPS = 10


def settle_time(setting, positions, velocities, block_of, spacing: float, grid, gravity) -> float:
    """Seconds to settle before t = 0: none without seeded water (an emitter's scene starts empty); `setting` when
    it is a number, else ("auto") `settle_periods` √(H/g) when `held_still` says the seeded water is a tank's."""
    if len(positions) == 0:
        return 0.0
    if setting != "auto":
        return float(setting)
    g = float(np.linalg.norm(gravity))
    if g == 0.0 or not held_still(positions, velocities, block_of, spacing, grid, gravity):
        return 0.0
    up = -np.asarray(gravity, float) / g
    heights = np.asarray(positions, float) @ up
    depth = float(heights.max() - heights.min()) + spacing
    return settle_periods(depth, spacing) * math.sqrt(depth / g)


def settle_periods(depth: float, spacing: float) -> float:
    """"auto"'s settling time in units of √(H/g) for water `depth` deep at `spacing` (SETTLE_PERIODS_PER_LAYER)."""
    return max(SETTLE_PERIODS, SETTLE_PERIODS_PER_LAYER * round(depth / spacing))


def held_still(positions, velocities, block_of, spacing: float, grid, gravity) -> bool:
    """Whether every seeded particle starts at rest with water or a solid (a solid voxel, or beyond the domain) on
    its lattice's four sides across gravity and below it: water in a container, whose only free face is its top.
    A dam break's column (a free side), a block released in the air (free below) or a moving block is not: settled,
    it would fall or lose its velocity before the run. Gravity along a lattice axis only (every other is not
    held, and not settled). block_of: each particle's [[fluid]] block (N,).

    Only a block's outermost particles need a look: within the box its particles span, every lattice site holds
    one of them or was removed from the seeding as solid or beyond the domain, which holds water as well. A site
    beyond it holds water when it lies in another block's span (or is solid there), else it must be solid."""
    if np.any(np.asarray(velocities) != 0.0):
        return False
    g = np.asarray(gravity, float)
    axis = int(np.argmax(np.abs(g)))
    if not np.isclose(abs(g[axis]), np.linalg.norm(g)):
        return False
    origin = np.asarray(grid.origin, float) + 0.5 * grid.voxel_size  # the seeding's lattice point 0
    k = np.rint((np.asarray(positions, float) - origin) / spacing).astype(np.int64)
    block_of = np.asarray(block_of)
    blocks = [k[block_of == b] for b in np.unique(block_of)]
    spans = [(sites.min(axis=0), sites.max(axis=0)) for sites in blocks]
    solid = grid.solid()
    directions = [(a, sign) for a in range(3) if a != axis for sign in (1, -1)] + [(axis, int(np.sign(g[axis])))]
    for sites, (low, high) in zip(blocks, spans):
        for a, sign in directions:
            step = sign * np.eye(3, dtype=np.int64)[a]
            outer = sites[sites[:, a] == (high[a] if sign > 0 else low[a])]
            beyond = outer + step
            in_other = np.zeros(len(beyond), bool)
            for other_low, other_high in spans:
                in_other |= np.all((beyond >= other_low) & (beyond <= other_high), axis=1)
            # half a spacing out as well: with voxels finer than the spacing a wall thinner than a spacing lies
            # between the particle and the next site, which is then free beyond it
            _, free = where_free(origin + beyond * spacing, grid, solid)
            _, free_half = where_free(origin + (outer + 0.5 * step) * spacing, grid, solid)
            if np.any(free & free_half & ~in_other):
                return False
    return True


def settle(solver, seconds: float, dt: float, params, on_progress=lambda settled_s: None) -> dict:
    """Run `solver` for `seconds` in steps of `dt`, zeroing every velocity whenever the kinetic energy has fallen
    since the last look (every CHECK_STEPS steps), then zero them and set its clock back to step 0. Returns
    {"settled_s": the time run, "settle_steps", "quenches"}. The solver's observers are off meanwhile.

    Each look is also the run's divergence check (health.divergence): a quench would otherwise hide a step over
    its limit until the run (a fixed dt 6× the CFL limit settled into NaN densities that the run then carried).
    Raises SimulationError, before anything is written. on_progress(seconds settled so far): after each look."""
    steps = math.ceil(seconds / dt - 1e-9) if seconds > 0 else 0
    observers, solver.observers = solver.observers, None
    quenches, last, done = 0, 0.0, 0
    previous = solver.diagnostics()
    try:
        while done < steps:
            chunk = min(CHECK_STEPS, steps - done)
            solver.advance(chunk, dt)
            done += chunk
            diag = solver.diagnostics()
            symptom = divergence(diag, params)
            if symptom:
                raise SimulationError(settling_instability_message(done * dt, seconds, symptom, previous, params, dt))
            kinetic = diag["energy_kinetic"]
            if kinetic < last:
                solver.stop()
                quenches += 1
                kinetic = 0.0
            last, previous = kinetic, diag
            on_progress(done * dt)
        solver.stop()
        solver.steps_done = 0
    finally:
        solver.observers = observers
    return {"settled_s": steps * dt, "settle_steps": steps, "quenches": quenches}
