"""Emitters and sinks during a run (issue 19): each nozzle's layers enter at the step they are due, sinks take
the particles inside them once a frame, and the energy both carry across the scene's boundary is counted, so
the energy budget still compares like with like.

The solver's live particles are the first `n` slots of arrays allocated once at the run's capacity (every
layer every nozzle lets in by the end, emitters.capacity). A layer is written into the slots after the live
ones between steps (host to device, a few hundred particles); a frame's steps run in chunks between layers,
so CUDA graphs are not replayed while a nozzle is open (the graph holds the launches' particle count). Sinks
compact the live slots once a frame, after its steps, on the device (Solver.drain): a particle that enters a sink
stays for at most a frame.
An inlet's buffer zone (emitters.BufferZone) is handed to the solver while it is open: its steps then move the
inlet's own particles in it at the inflow velocity and keep other water out (the chunks also break where a zone
closes).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from foundation.errors import SceneError

from ..sph.emitters import Nozzle, capacity, resolve
from .particles import where_free


class Flows:
    """MIN_GAP: a nozzle point with a live particle nearer than this many spacings is not emitted (the previous
    layer lies one spacing away; water backed up to the nozzle, or a nozzle under water, is nearer);
    nozzles: emitters.Nozzle (points inside solids or outside the domain dropped); sinks: (lower, upper) [m]
    boxes; emitted, removed: particles so far; energy_in, energy_out: kinetic + potential energy [J] the emitted
    particles brought and the removed ones took (potential counted from `floor` along gravity, as the budget's);
    blocked: nozzle points not emitted because water was there."""

    MIN_GAP = 0.75

    def __init__(self, scene, grid, params, end: float, floor: float = 0.0):
        self.nozzles = [self._inside(resolve(e, scene.particle_spacing, end, f"{scene.path}: ", params.h), grid,
                                     scene.path) for e in scene.emitters]
        self.zones = [n.buffer for n in self.nozzles if n.buffer is not None]  # the inlets', numbered so
        self.opened = None  # which zones the solver was last told are open
        lower = np.asarray(grid.origin, float)
        upper = grid.upper
        self.sinks = [sink.box_in(lower, upper, params.h) for sink in scene.sinks]
        self.layers = [0] * len(self.nozzles)
        self.mass, self.gravity, self.floor = params.mass, np.asarray(params.gravity, float), floor
        self.rest_density, self.stiffness = params.rest_density, params.stiffness
        self.emitted = self.removed = self.blocked = 0
        self.held = 0  # particle-steps the inlets' zones kept water out in the last frame (run.py's hint)
        self.energy_in = self.energy_out = 0.0

    @staticmethod
    def _inside(nozzle: Nozzle, grid, where) -> Nozzle:
        """The nozzle without the points that lie outside the domain or in a solid voxel (never emitted); an
        inlet's points must be free on every layer of its buffer, from its back (where they enter) to its plane."""
        _, free = where_free(nozzle.points, grid)
        zone = nozzle.buffer
        if zone is not None:
            layers = int(round(zone.depth / nozzle.spacing))
            _, on_plane = where_free(nozzle.points + zone.depth * zone.normal, grid)
            if not on_plane.any():
                raise SceneError(f"{where}: emitter '{nozzle.name}' (kind = \"inlet\"): every point of its plane lies "
                                 "outside the domain or in a solid; move its centre into free space")
            for layer in range(layers + 1):
                free &= where_free(nozzle.points + layer * nozzle.spacing * zone.normal, grid)[1]
            if not free.any():
                raise SceneError(f"{where}: emitter '{nozzle.name}' (kind = \"inlet\"): its buffer zone reaches "
                                 f"{zone.depth:g} m behind its plane (the kernel's support radius in whole spacings), "
                                 "and none of its points has free space all that way (the domain's end or a solid is "
                                 "nearer); move the inlet that far from them")
        if not free.any():
            raise SceneError(f"{where}: emitter '{nozzle.name}': every point of its nozzle lies outside the domain or "
                             "in a solid; move its centre into free space")
        return dataclasses.replace(nozzle, points=nozzle.points[free])

    def capacity(self, seeded: int, end: float) -> int:
        return capacity(self.nozzles, seeded, end)

    def energy(self, x: np.ndarray, v: np.ndarray) -> float:
        """Kinetic + potential energy [J] of particles at rest density (no elastic energy) at x with velocity v."""
        height = -(x @ self.gravity) / max(float(np.linalg.norm(self.gravity)), 1e-30) - self.floor
        return float(self.mass * (0.5 * np.sum(v.astype(np.float64) ** 2) +
                                  np.linalg.norm(self.gravity) * np.sum(height)))

    def elastic(self, rho: np.ndarray, scale: float) -> float:
        """Elastic energy [J] of particles at densities rho, as the budget counts it (sph/energy_kernels.py:
        s m k (ln(rho/rho0) + rho0/rho - 1) above rho0, 0 below)."""
        ratio = np.maximum(rho.astype(np.float64) / self.rest_density, 1.0)
        return float(scale * self.mass * self.stiffness * np.sum(np.log(ratio) + 1.0 / ratio - 1.0))

    def emit_due(self, solver, t: float) -> None:
        """Every layer due by time t enters (placed where it would be had it entered on time), but for a nozzle's
        points with a particle nearer than MIN_GAP spacings: those are blocked this time (counted). An inlet's
        are never blocked: its open zone holds its own layers only (open_inlets, inflow_kernels.impose_inflow)."""
        for k, nozzle in enumerate(self.nozzles):
            while self.layers[k] < nozzle.layers_due(t):
                x = nozzle.layer(self.layers[k], t)
                if nozzle.buffer is None:
                    clear = solver.nearest_fluid(x) >= self.MIN_GAP * nozzle.spacing
                    self.blocked += int(np.count_nonzero(~clear))
                    x = x[clear]
                v = np.broadcast_to(nozzle.velocity, x.shape)
                added = solver.emit(x, v, self._inlet_number(nozzle))
                self.emitted += added
                self.energy_in += self.energy(x[:added], v[:added])
                self.layers[k] += 1

    def _inlet_number(self, nozzle) -> int:
        return next((k for k, z in enumerate(self.zones) if z is nozzle.buffer), -1)

    def next_due(self, t: float) -> float:
        """The time the next layer of any nozzle is due after t, or an inlet's zone closes (inf when neither)."""
        due = [n.start + self.layers[k] * n.interval for k, n in enumerate(self.nozzles)
               if self.layers[k] < n.layers_due(math.inf)]
        due += [n.buffer.stop for n in self.nozzles if n.buffer is not None and n.buffer.stop > t]
        return min(due, default=math.inf)

    def open_inlets(self, solver, t: float) -> None:
        """Tell the solver which inlets' buffer zones are open at time t (when that changed). A zone that opens
        takes the place of the water in it (a nozzle under water): those particles are removed and counted, and
        its own layers refill that volume; so the plane passes exactly the inlet's rate from its start on. Water
        within half a spacing past the plane goes too: the zone's front layer enters on the plane itself."""
        opened = [z.open_at(t) for z in self.zones]
        if not self.zones or opened == self.opened:
            return
        before = self.opened or [False] * len(self.zones)
        opening = [z for z, now, was in zip(self.zones, opened, before) if now and not was]
        if opening and solver.n:
            margin = 0.5 * solver.model.params.spacing
            x, v, rho = solver.remove(lambda x, v: np.any([z.contains(x, margin, beyond=margin) for z in opening],
                                                          axis=0))
            self.removed += len(x)
            self.energy_out += self.energy(x, v) + self.elastic(rho, solver.gradient.value())
        solver.set_inlets(self.zones, opened)
        self.opened = opened

    def advance(self, solver, steps: int, dt: float) -> None:
        """A frame's `steps` steps of dt, in chunks between the layers due in it; then the sinks drain."""
        frame_start = solver.steps_done

        def at_start(t):  # a zone opens (taking the water in it) before its first layers enter
            self.open_inlets(solver, t)
            self.emit_due(solver, t)

        for t, chunk in self._chunks(frame_start, steps, dt, at_start):
            solver.advance(chunk, dt, use_graph=math.isinf(self.next_due(t)), frame_start=frame_start)
        work, self.held = solver.take_inlet_work()
        self.energy_in += work
        if self.sinks:
            gone, energy = solver.drain([lower for lower, _ in self.sinks], [upper for _, upper in self.sinks])
            self.removed += gone
            self.energy_out += energy

    def _chunks(self, first_step: int, steps: int, dt: float, at_start):
        """The schedule of a frame's steps: at_start(t) at each chunk's start (the layers due then enter), then
        (t, the chunk's steps: until the next layer is due, at least 1)."""
        step, done = first_step, 0
        while done < steps:
            t = step * dt
            at_start(t)
            wait = self.next_due(t) - t
            chunk = steps - done if math.isinf(wait) else min(max(int(math.ceil(wait / dt - 1e-9)), 1), steps - done)
            yield t, chunk
            step += chunk
            done += chunk

    def restore(self, solver, frames: int, substeps: int, dt: float, last: dict) -> None:
        """Where the boundary stood after `frames` frames of a run being resumed: the totals from its last frame's
        observables (`last`), each nozzle's layers from the same schedule `advance` keeps (a function of time)."""
        opened = [False] * len(self.zones)

        def count_due(t):
            self.layers = [max(k, n.layers_due(t)) for k, n in zip(self.layers, self.nozzles)]
            opened[:] = [z.open_at(t) for z in self.zones]  # as `advance` told the solver at this chunk's start

        for frame in range(frames):
            for _ in self._chunks(frame * substeps, substeps, dt, count_due):
                pass
        seeded = solver.next_id
        self.emitted, self.removed, self.blocked = int(last["emitted"]), int(last["removed"]), int(last["blocked"])
        self.energy_in, self.energy_out = float(last["energy_in"]), float(last["energy_out"])
        solver.next_id = seeded + self.emitted
        if any(opened):  # the zones open during the cut's last chunk hold their inlets' particles
            solver.set_inlets(self.zones, opened, adopt=True)
        self.opened = opened  # a zone due to open at the cut opens (and takes its water) in the next advance
        # the lists of the loaded state, as the uninterrupted run had them after its frame's last step (and its
        # sinks' compaction): the next layer's crowding check walks them (the sort is stable: the next step's
        # build orders the slots as before)
        solver.relist()

    def counts(self, live: int) -> dict:
        """The per-frame observables of the boundary (writer.FLOW_OBSERVABLES): live particles, emitted and
        removed so far, the energy [J] they brought in and took out."""
        return {"particles": live, "emitted": self.emitted, "removed": self.removed, "energy_in": self.energy_in,
                "energy_out": self.energy_out, "blocked": self.blocked}
