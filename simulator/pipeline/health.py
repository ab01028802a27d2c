"""What a frame's diagnostics say about a run: the energy budget against its start, the warnings for what no
physics of the scene explains (a compressed start, spray outrunning free fall, energy gained), and the signs that
it has diverged, with the likely cause (issue 15). run.py asks these once a frame.
"""

from __future__ import annotations

import math

import numpy as np

from ..sph import params as sim_params
from ..sph.neighbors import COLUMN_CAPACITY

#: a frame whose compression (ρ − ρ0)/ρ0 exceeds this warns: the stiffness is too low for the flow
DENSITY_ERROR_WARNING = 0.03
#: a particle faster than this times the free-fall speed from the highest start warns: no flow driven by gravity
#: alone goes there (issue 15's target)
FREE_FALL_WARNING = 1.5
#: an energy budget above its start by more than this warns: friction only takes energy out
ENERGY_GAIN_WARNING = 0.01
#: beyond this compression, or with particles faster than sound, weakly compressible SPH has diverged
DENSITY_ERROR_DIVERGED = 0.5


def budget(diag: dict, start: dict | None) -> dict:
    """diag with energy_total [J] (kinetic + potential + elastic) and energy_change: its change since `start`
    (frame 0; None: this is frame 0) over the energy the start could release, its potential energy above the
    floor plus its kinetic and elastic energy. Friction and viscosity only take energy out: a run may lose it,
    and a gain is an artefact of the method (issue 15)."""
    total = diag["energy_kinetic"] + diag["energy_potential"] + diag["energy_elastic"]
    if start is None:
        return dict(diag, energy_total=total, energy_change=0.0)
    if "energy_in" not in diag:
        return dict(diag, energy_total=total, energy_change=(total - start["energy_total"]) / max(start["energy_total"], 1e-30))
    # emitters and sinks: what crossed the boundary since the start is counted as the start's (inflow.py)
    carried = (diag["energy_in"] - start["energy_in"]) - (diag["energy_out"] - start["energy_out"])
    reference = start["energy_total"] + diag["energy_in"] - start["energy_in"]
    return dict(diag, energy_total=total, energy_change=(total - start["energy_total"] - carried) / max(reference, 1e-30))


def free_fall_speed(params) -> float:
    """√(2 g H + v0²): the speed of a fall from the highest start to the floor (H: params.column_height) with the
    fastest initial velocity [m/s]."""
    g = float(np.linalg.norm(params.gravity))
    return math.sqrt(2.0 * g * params.column_height + params.initial_speed ** 2)


def compressed_start(diag: dict) -> str:
    """A warning when the start stores elastic energy that will be released as a blast, else ""."""
    if diag["energy_elastic"] <= ENERGY_GAIN_WARNING * diag["energy_potential"]:
        return ""
    return (f"the start is compressed: {diag['energy_elastic']:.3g} J of elastic energy, "
            f"{diag['energy_elastic'] / max(diag['energy_potential'], 1e-30):.1%} of the water's potential energy, "
            "will be released as a blast (overlapping [[fluid]] blocks, or fluid packed against walls)")


def artefacts(frame: int, diag: dict, params, warned: set) -> list:
    """Warnings (each once a run) for what no physics of the scene explains: a particle outrunning free fall, an
    energy budget above its start. `warned` collects those given."""
    out = []
    fall = free_fall_speed(params)
    if diag["max_speed"] > FREE_FALL_WARNING * fall and "speed" not in warned:
        warned.add("speed")
        out.append(f"frame {frame}: a particle moves at {diag['max_speed']:.3g} m/s, "
                   f"{diag['max_speed'] / fall:.2f} × the free-fall speed from the highest "
                   f"start ({fall:.3g} m/s): spray no gravity-driven flow makes, most likely "
                   "thrown sideways at an impact: a flat face of water meeting a wall throws its edge out, here a "
                   f"water hammer (sound speed {params.sound_speed:.3g} m/s) released at its free edge, and an "
                   "incompressible solver's jet is as fast (benchmarks/README.md, \"The jet is the fluid's "
                   "compressibility\" and \"A peer with a solved pressure\"); water let in by an emitter instead of "
                   "dropped as a block sprays less. The energy budget in /observables tells whether energy was added")
    if diag["energy_change"] > ENERGY_GAIN_WARNING and "energy" not in warned:
        warned.add("energy")
        cause = ('the paper\'s formulation ("muller") does not conserve energy: use "consistent"'
                 if params.formulation == "muller" else "the method added it: a fixed dt near the CFL limit, or a "
                 "defect worth reporting")
        out.append(f"frame {frame}: the energy (kinetic + potential + elastic) is {diag['energy_change']:.1%} above "
                   f"its start, while friction only takes energy out: {cause}")
    return out


def divergence(diag: dict, params) -> str:
    """What shows that the state has diverged, or "" when it has not."""
    if diag["nonfinite"]:
        return f"the state became NaN or Inf ({diag['nonfinite']} particles)"
    if diag["max_speed"] > params.sound_speed:
        return (f"a particle moves at {diag['max_speed']:.3g} m/s, faster than the sound speed "
                f"{params.sound_speed:.3g} m/s")
    if diag["max_density_error"] > DENSITY_ERROR_DIVERGED:
        return f"the fluid is compressed by {diag['max_density_error']:.0%}"
    return ""


def kept_frames(frame) -> str:
    return "frame 0 is kept" if frame == 1 else f"frames 0-{frame - 1} are kept"


def overflow_message(frame, t) -> str:
    """A column of the two-level cell table (neighbors.TWO_LEVEL) outgrew its 16-bit offsets in this frame (0: at
    the start, before anything is written)."""
    written = "nothing was written" if frame == 0 else f"{kept_frames(frame)}, frame {frame} was not written"
    return (f"the neighbour search overflowed in frame {frame} (t = {t:.4g} s): a column of its cells held more than "
            f"{COLUMN_CAPACITY:,} particles, more than the two-level cell table's 16-bit offsets count, so the frame's "
            f"neighbours were wrong; run with the dense table (neighbors.TWO_LEVEL off); {written}")


def instability_message(frame, t, symptom, diag, previous, params, dt) -> str:
    kept = kept_frames(frame)
    return (f"the run diverged in frame {frame} (t = {t:.4g} s): {symptom}; likely cause: {likely_cause(previous, params, dt)}; "
            f"{kept}, frame {frame} was not written")


def settling_instability_message(t, seconds, symptom, previous, params, dt) -> str:
    """The still water diverged while it settled before t = 0 (settle.py): nothing of the run is written yet."""
    return (f"the still water diverged while settling, {t:.3g} s into its {seconds:.3g} s before t = 0 ([time] "
            f"settle): {symptom}; likely cause: {likely_cause(previous, params, dt)}; nothing was written")


def likely_cause(previous, params, dt) -> str:
    """Why a run diverged, from the step against its limits and the last diagnostics before it."""
    speed = previous["max_speed"]
    args = (params.h, params.sound_speed, speed, params.viscosity, params.rest_density,
            float(np.linalg.norm(params.gravity)), params.cfl)
    limit = sim_params.time_step_limit(*args)
    with_diffusion = sim_params.time_step_limit(*args, params.density_diffusion)
    if dt > limit:
        cause = (f"the time step dt = {dt:.3g} s exceeds the CFL limit {limit:.3g} s "
                 f"(h = {params.h:.3g} m, sound speed {params.sound_speed:.3g} m/s, last max speed {speed:.3g} m/s); "
                 "remove [time] dt to use the CFL step")
    elif dt > with_diffusion:
        cause = (f"the time step dt = {dt:.3g} s exceeds the density diffusion's limit {with_diffusion:.3g} s "
                 f"(δ = {params.density_diffusion:g}); remove [time] dt or lower [physics] density_diffusion")
    else:
        cause = (f"the time step dt = {dt:.3g} s is within the CFL limit {with_diffusion:.3g} s; check the stiffness "
                 "and viscosity against the flow")
    return cause
