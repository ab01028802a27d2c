"""One call from a scene file to a trajectory file: voxel file (cached), particles, solver, frames, diagnostics."""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import math
import time
import warnings
from pathlib import Path
from typing import Callable

import numpy as np
import warp as wp

import foundation
import voxelizer
from foundation.errors import OptionError, ResourceError, SceneError, SimulationError
from voxelizer import pipeline

from ..config import Scene, load_scene
from ..config.numerics import run_options
from ..output.obstacles import placed_meshes
from ..output.writer import TrajectoryWriter, check_output_path, xdmf_path
from ..sph import observe
from ..sph import params as sim_params
from ..sph.solver import Solver
from . import resume as resume_run
from .health import (DENSITY_ERROR_WARNING, artefacts, budget, compressed_start, divergence, instability_message,
                     overflow_message)
from .inflow import Flows
from .particles import hydrostatic_densities, in_domain, lattice_count, seed
from .settle import settle, settle_time

#: bytes a particle takes while it is seeded (float64 lattice, masks, copies) and on the device (two state buffers,
#: ids, densities, the sort's ranks: 72 B; with the cell tables and wall samples 136-162 B in dragon_box,
#: `Solver.device_bytes`): the estimate checked against free memory before seeding
PARTICLE_HOST_BYTES = 200
PARTICLE_DEVICE_BYTES = 160
#: the most steps and frames a run may take: beyond, no run ends in reasonable time (10⁸ steps are over a day at
#: 1,000 steps/s), and the XDMF index, rewritten at every frame, grows past use
MAX_STEPS = 10**8
MAX_FRAMES = 10**5


def default_output(scene) -> Path:
    return Path(scene.output["path"]) if scene.output["path"] else Path(f"{scene.name}.h5")


@dataclasses.dataclass
class Setup:
    """Everything a run needs, on the device, before the first step."""

    scene: object
    grid: object
    outcome: object
    params: sim_params.SimParams
    solver: Solver
    removed: dict
    dt: float
    substeps: int
    flows: Flows | None = None  # the scene's emitters and sinks (inflow.py), None without
    settle_s: float = 0.0  # still water's settling before t = 0 [s] (settle.py), 0 none


def prepare(scene_path, *, device=None, neighbors=None, collision=None, cache_directory=None,
            on_stage: Callable[[str], None] = lambda s: None, end_time: float | None = None) -> Setup:
    """Scene (a file, or a Scene already loaded: a sweep's case) → voxel file (cached) → particles → solver.
    end_time: the run's end [s] (default the scene's), which sets what emitters let in; neighbors, collision:
    None for the scene's [numerics]. Raises the input errors run_scene lists."""
    scene = scene_path if isinstance(scene_path, Scene) else load_scene(scene_path)
    neighbors, collision = run_options(scene, neighbors, collision)
    on_stage("voxel file")
    outcome = pipeline.voxelize(pipeline.request_for_scene(scene), cache_directory=cache_directory, device=device)
    grid = voxelizer.load(outcome.path)
    check_particle_memory(sum(lattice_count(*in_domain(block, grid), scene.particle_spacing, grid)
                              for block in scene.fluid), device)
    positions, velocities, removed, block_of = seed(scene.fluid, scene.particle_spacing, grid)
    if len(positions) == 0 and not scene.emitters:
        raise SceneError(f"{scene.path}: no fluid particle can start: {removed['outside_domain']} lie outside the "
                         f"domain and {removed['inside_solid']} inside solids; move the [[fluid]] blocks")
    params = sim_params.derive(scene, np.asarray(grid.origin))
    per_frame = params.frame_dt / params.dt
    if not per_frame <= MAX_STEPS:  # also inf and nan: 1e-305 frames/s with dt = 1e-5 overflowed ceil
        raise SceneError(f"a frame of {params.frame_dt:.3g} s (output_rate {1 / params.frame_dt:.3g}) holds "
                         f"{per_frame:.3g} steps of dt = {params.dt:.3g} s, more than {MAX_STEPS:.0e}: the time step "
                         f"comes from the sound speed {params.sound_speed:.3g} m/s and h; check [physics] stiffness / "
                         "sound_speed and [time] dt, or raise [time] output_rate")
    substeps = max(int(math.ceil(per_frame - 1e-9)), 1)
    upper = grid.upper
    solid_packed = grid.solid_packed()
    settle_s = settle_time(scene.time["settle"], positions, velocities, block_of, scene.particle_spacing, grid,
                           params.gravity)
    if settle_s / params.dt > MAX_STEPS:
        raise SceneError(f"settling the still water for {settle_s:.3g} s ([time] settle) in steps of dt = "
                         f"{params.dt:.3g} s is {settle_s / params.dt:.3g} steps, more than {MAX_STEPS:.0e}; "
                         "allowed: settle = 0, \"auto\" or a shorter time")
    densities = None
    if params.initial_density == "hydrostatic":
        densities = hydrostatic_densities(positions, velocities, block_of, scene.particle_spacing, grid,
                                          params.gravity, params.rest_density, params.stiffness)
    flows, capacity = None, None
    if scene.emitters or scene.sinks:
        # room for the scene's whole run even when this call stops earlier: a resumed run continues in the same file
        end = max(float(params.end_time), float(end_time or 0.0))
        flows = Flows(scene, grid, params, end)
        capacity = flows.capacity(len(positions), end)
        if capacity == 0:
            raise SceneError(f"{scene.path}: no particle would ever be in the scene: no [[fluid]] block, and no "
                             f"emitter opens before the end ({end:g} s; their start: "
                             + ", ".join(f"{e.name} {e.start:g} s" for e in scene.emitters) + ")")
        check_particle_memory(capacity, device)
    solver = Solver(params, positions, velocities, solid_packed, grid.shape, grid.origin, grid.voxel_size,
                    (np.asarray(grid.origin), upper), neighbors=neighbors, collision=collision, device=device,
                    densities=densities, capacity=capacity)
    if flows:
        flows.floor = solver.floor  # potential energy from the solver's floor, as the budget counts it
    dt = params.frame_dt / substeps
    attach_observers(solver, observe.plan_for_scene(scene, grid, dt, substeps), grid)
    return Setup(scene, grid, outcome, params, solver, removed, dt, substeps, flows, settle_s)


def settle_with_progress(setup: Setup, on_stage) -> dict:
    """settle.settle on the setup's solver, the stage's text telling how far (at most twice a second); its dict
    with the wall time it took (`settle_wall_s`)."""
    began, shown = time.perf_counter(), [0.0]

    def progress(done_s):
        now = time.perf_counter()
        if done_s == 0.0 or now - shown[0] >= 0.5:
            shown[0] = now
            on_stage(f"settling the still water before t = 0: {done_s:.3g} of {setup.settle_s:.3g} s")

    progress(0.0)
    settled = settle(setup.solver, setup.settle_s, setup.dt, setup.params, progress)
    return dict(settled, settle_wall_s=time.perf_counter() - began)


def check_particle_memory(count: int, device) -> None:
    """Refuse (ResourceError, with the estimate) a scene whose fluid blocks seed more particles than memory holds."""
    from foundation import available_host_memory

    places = [(PARTICLE_HOST_BYTES, available_host_memory(), "this machine's free memory")]
    dev = wp.get_device(device)
    if dev.is_cuda:
        places.append((PARTICLE_DEVICE_BYTES, dev.free_memory, f"{dev.name} ({dev.alias})"))
    for per_particle, have, where in places:
        if count * per_particle > 0.8 * have:
            raise ResourceError(f"the fluid blocks seed about {count:.3g} particles, about "
                                f"{count * per_particle / 2**30:.3g} GiB, more than 80% of {where} "
                                f"({have / 2**30:.2f} GiB free); use a larger particle_spacing or smaller blocks")


def check_workload(params, frames: float, substeps: int, end: float) -> int:
    """The run's frame count (`frames` as end / frame_dt, rounded, at least 1); SceneError, with the estimate, for
    a run of more steps or frames than can finish."""
    if not frames <= MAX_FRAMES:  # also inf and nan, before anything rounds them
        raise SceneError(f"{end:g} s at output_rate {1 / params.frame_dt:g} frames/s is {frames:,.0f} frames, more "
                         f"than {MAX_FRAMES:,}; lower [time] output_rate or the end time")
    frames = max(int(round(frames)), 1)
    steps = frames * substeps
    if steps > MAX_STEPS:
        raise SceneError(f"{end:g} s in steps of dt = {params.dt:.3g} s is {steps:.3g} steps, more than {MAX_STEPS:.0e} "
                         f"(days of computing): the time step comes from the sound speed {params.sound_speed:.3g} m/s "
                         "and h; check [physics] stiffness / sound_speed and [time] dt, or shorten the run")
    return frames


def attach_observers(solver, plan, grid) -> None:
    """The plan's probes, gauges and forces sampled by `solver` from its next step on (none: nothing attached)."""
    if not plan.empty:
        solver.observers = observe.Observers(plan, solver, labels=grid.labels, grid=grid)


def run_scene(scene_path, *, output=None, end_time=None, device=None, neighbors=None, collision=None,
              cache_directory=None, on_stage: Callable[[str], None] = lambda s: None,
              on_frame: Callable[[dict], None] = lambda d: None, overwrite: bool = True,
              resume: bool = False) -> dict:
    """Simulate a scene file (or a Scene already loaded) and write its trajectories. Returns a summary dict.

    overwrite False: an existing output file is refused (OptionError) before anything runs; the command line's
    default, so that a run is never lost to a repeated command. resume: continue the output's run from its last
    complete frame to the end time (resume.py; nothing to do when it is there already). neighbors, collision:
    None for the scene's [numerics].
    Raises InputFileError, SceneError, GeometryError, VoxFileError (bad input) or SimulationError (NaN/Inf state:
    every earlier frame stays in the file).
    """
    scene = scene_path if isinstance(scene_path, Scene) else load_scene(scene_path)
    neighbors, collision = run_options(scene, neighbors, collision)
    out = Path(output) if output else default_output(scene)
    check_output_path(out)
    with output_lock(out):
        return _run_scene(scene, out, end_time, device, neighbors, collision, cache_directory, on_stage, on_frame,
                          overwrite, resume)


@contextlib.contextmanager
def output_lock(out: Path):
    """Hold `out` for this run: a second simulate writing (or resuming) the same file is refused (OptionError)
    instead of tearing it. An advisory lock on a sidecar file, released by the system when the process ends, even
    by a kill: a killed run leaves nothing that blocks its --resume."""
    out.parent.mkdir(parents=True, exist_ok=True)
    lock = out.with_name(f".{out.name}.lock")
    with open(lock, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise OptionError(f"{out} is being written by another simulate run (it holds {lock}); wait for it to "
                              "end, or give -o another file") from None
        try:
            yield
        finally:
            lock.unlink(missing_ok=True)


def _run_scene(scene, out: Path, end_time, device, neighbors, collision, cache_directory, on_stage, on_frame,
               overwrite: bool, resume: bool) -> dict:
    checkpoint = resume_run.check_run(out, scene) if resume else None
    if not overwrite and not resume and out.exists():
        raise OptionError(f"{out} exists (an earlier run): pass --resume to continue it, --overwrite to replace "
                          "it, or -o another file")
    setup = prepare(scene, device=device, neighbors=neighbors, collision=collision,
                    cache_directory=cache_directory, on_stage=on_stage, end_time=end_time)
    scene, params, solver, outcome, removed = setup.scene, setup.params, setup.solver, setup.outcome, setup.removed
    flows = setup.flows
    dt, substeps = setup.dt, setup.substeps
    end = float(end_time if end_time is not None else params.end_time)
    frames = check_workload(params, end / params.frame_dt, substeps, end)
    dev = solver.device
    attributes = {
        "scene_text": scene.text, "scene_path": str(scene.path), "parameters": params.as_dict(),
        "vox_key": outcome.key, "vox_path": str(outcome.path), "vox_from_cache": outcome.cache_hit,
        "tool_version": foundation.__version__, "warp_version": wp.__version__, "device": dev.name,
        "neighbors": neighbors, "collision": collision, "dt": dt, "substeps_per_frame": substeps,
        "removed_particles": removed,
    }
    observers = solver.observers
    if checkpoint:
        resume_run.check_setup(checkpoint, outcome.key, solver.capacity, dt,
                               {"neighbors": neighbors, "collision": collision})
    summary = {
        "output": str(out), "xdmf": str(xdmf_path(out)), "particles": solver.n, "removed_particles": removed,
        "vox_path": str(outcome.path), "vox_from_cache": outcome.cache_hit, "device": dev.name, "dt": dt,
        "dt_limit": params.dt_limit, "stiffness": params.stiffness, "sound_speed": params.sound_speed,
        "neighbors": neighbors, "collision": collision, "frames": 0, "steps": 0,
        "observables": [item.path for item in observers.series()] if observers else [],
    }
    if flows:
        summary["capacity"] = solver.capacity
    on_stage("simulating")
    warned = set()
    if checkpoint:  # the stored frames stay; the state, the budget's start and the totals come from the last one
        first_frame = checkpoint.frames
        summary.update(resumed_from=checkpoint.last_frame, frames=checkpoint.last_frame)
        # frames to go, or samples to retake: a kill after the last frame but before its final samples left them out
        # (the cut drops the last state's samples, the end of the run takes them again, as the whole run did)
        if checkpoint.last_frame < frames or observers:
            resume_run.cut(checkpoint)
        solver.load_state(checkpoint.position, checkpoint.velocity, checkpoint.density, checkpoint.step,
                          checkpoint.order, checkpoint.gradient_scale)
        if flows:
            flows.restore(solver, checkpoint.last_frame, substeps, dt, checkpoint.last)
        writer = TrajectoryWriter.reopen(out, solver.capacity, checkpoint.frames)
        worst, start_energy, previous = dict(checkpoint.worst), checkpoint.start, checkpoint.last
    else:
        first_frame = 1
        if setup.settle_s > 0:  # before t = 0: frame 0 is the settled state, a resumed run never settles again
            settled = settle_with_progress(setup, on_stage)
            on_stage("simulating")
            summary.update(settled)
            attributes["settled"] = settled
        if solver.neighbors.overflowed():  # the start's (or the settling's) cells, before a file is made
            raise SimulationError(overflow_message(0, 0.0))
        writer = TrajectoryWriter(out, solver.capacity, attributes, series=observers.series() if observers else (),
                                  statics=observers.statics() if observers else None,
                                  obstacles=placed_meshes(scene), flows=flows is not None)
        worst = {"max_density_error": 0.0, "max_compression": 0.0, "max_expansion": 0.0, "inside_solid": 0,
                 "wall_contacts": 0, "rescued": 0, "energy_gain": 0.0, "energy_change": 0.0}
    steps_before = solver.steps_done
    particle_steps = 0  # Σ steps × live particles: with emitters and sinks the count changes frame by frame
    started = time.perf_counter()
    try:
        def diagnostics():
            return dict(solver.diagnostics(), dt=dt, **(flows.counts(solver.n) if flows else {}))

        if not checkpoint:
            diag = budget(diagnostics(), None)
            start_energy = previous = diag
            if solver.n and compressed_start(diag):  # an emitter's scene may start empty
                warnings.warn(compressed_start(diag), stacklevel=2)
            writer.append(0.0, 0, *with_pressure(solver.state(), params), diag, solver_order=solver.solver_order())
        for frame in range(first_frame, frames + 1):
            first_step, live_before = solver.steps_done, solver.n
            if flows:
                flows.advance(solver, substeps, dt)
            else:
                solver.advance(substeps, dt)
            particle_steps += (solver.steps_done - first_step) * 0.5 * (live_before + solver.n)
            diag = budget(diagnostics(), start_energy)
            symptom = divergence(diag, params)
            if solver.neighbors.overflowed():  # the two-level cell table (neighbors.TWO_LEVEL)
                raise SimulationError(overflow_message(frame, frame * params.frame_dt))
            if symptom:
                message = instability_message(frame, frame * params.frame_dt, symptom, diag, previous, params, dt)
                if flows and flows.held:  # what the channel_pier scene without its headwall showed (issue 19)
                    message += (f"; water pressed against an inlet's buffer zone from outside in this frame "
                                f"({flows.held} particle-steps held off it): a zone's faces have no wall samples, "
                                "so water resting on them expands without bound; put the zone against walls or "
                                "inside a pipe (docs/scene-format.md, Inlets)")
                raise SimulationError(message)
            samples = observers.collect(first_step, solver.steps_done) if observers else None
            writer.append(frame * params.frame_dt, solver.steps_done, *with_pressure(solver.state(), params), diag,
                          samples, dt, solver.solver_order())
            for key in ("max_density_error", "max_compression", "max_expansion"):
                worst[key] = max(worst[key], diag[key])
            worst["inside_solid"] = max(worst["inside_solid"], diag["inside_solid"])
            worst["wall_contacts"] += diag["wall_contacts"]
            if diag["rescued"] and not worst["rescued"]:
                warnings.warn(f"frame {frame}: the collision found a particle in a solid voxel {diag['rescued']} "
                              "time(s) and moved it out (a collision defect: counted as `rescued` in the run's "
                              "summary and observables)", stacklevel=2)
            worst["rescued"] += diag["rescued"]
            worst["energy_gain"] = max(worst["energy_gain"], diag["energy_change"])
            worst["energy_change"] = diag["energy_change"]
            for message in artefacts(frame, diag, params, warned):
                warnings.warn(message, stacklevel=2)
            if diag["max_density_error"] > DENSITY_ERROR_WARNING and "density" not in warned:
                warned.add("density")
                warnings.warn(f"frame {frame}: density error {diag['max_density_error']:.1%} exceeds "
                              f"{DENSITY_ERROR_WARNING:.0%}: the stiffness k = {params.stiffness:.3g} is too low for "
                              f"this flow (max speed {diag['max_speed']:.3g} m/s, sound speed "
                              f"{params.sound_speed:.3g} m/s)", stacklevel=2)
            previous = diag
            elapsed = time.perf_counter() - started
            on_frame({"frame": frame, "frames": frames, "time": frame * params.frame_dt, "end": end,
                      "from_time": (first_frame - 1) * params.frame_dt, "particles": solver.n,
                      "steps_per_s": (solver.steps_done - steps_before) / max(elapsed, 1e-9)})
            summary["frames"] = frame
        if observers and (solver.steps_done > steps_before or checkpoint):  # the last state: its samples, as
            solver.sample_now()                               # every earlier state's, at the start of a step not taken
            writer.append_samples(observers.collect(solver.steps_done, solver.steps_done + 1), dt)
    finally:
        writer.close()
        elapsed = time.perf_counter() - started
        taken = solver.steps_done - steps_before  # this call's: a resumed run's earlier steps took other time
        if flows:
            summary.update(particles=solver.n, emitted=flows.emitted, removed=flows.removed, blocked=flows.blocked)
        summary.update(steps=solver.steps_done, wall_s=elapsed, steps_per_s=taken / max(elapsed, 1e-9),
                       particle_steps_per_s=particle_steps / max(elapsed, 1e-9),
                       frames_written=writer.frames, **worst)
    return summary


def with_pressure(state, params) -> tuple:
    """(positions, velocities, densities, pressures): p = k (ρ − ρ0) clamped at 0 [Pa], as the kernels take it
    (sph_kernels.pressure_of), float32."""
    x, v, rho = state
    return x, v, rho, sim_params.pressure(rho, params.stiffness, params.rest_density)
