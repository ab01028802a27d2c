"""The SPH solver on the device: allocate once, then `advance(steps)` without allocating (CUDA-graph friendly).

State lives on the device between frames; the host reads it only when a frame is written.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..config.numerics import COLLISIONS, NEIGHBORS
from . import collision_kernels as ck
from . import continuity_kernels as dk
from . import energy_kernels as ek
from . import inflow_kernels as ik
from . import sph_kernels as sk
from .gradient import GradientCalibration
from .lanes import lanes_for
from .model import Model, State
from .neighbors import make_neighbors
from .params import SimParams, box_corners


@wp.kernel
def frame_diagnostics(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), rho: wp.array(dtype=float),
                      rest_density: float, f: ck.VoxelField, out_float: wp.array(dtype=float),
                      out_int: wp.array(dtype=wp.int32)):
    """out_float: [max speed, max compression (ρ − ρ0)/ρ0, sum |ρ − ρ0|/ρ0, max expansion (ρ0 − ρ)/ρ0];
    out_int: [inside solid, non-finite (position, velocity or density)]."""
    i = wp.tid()
    xi = x[i]
    vi = v[i]
    if not (wp.isfinite(xi) and wp.isfinite(vi) and wp.isfinite(rho[i])):
        wp.atomic_add(out_int, 1, 1)
        return
    wp.atomic_max(out_float, 0, wp.length(vi))
    err = (rho[i] - rest_density) / rest_density
    wp.atomic_max(out_float, 1, err)
    wp.atomic_max(out_float, 3, -err)
    wp.atomic_add(out_float, 2, wp.abs(err))
    if ck.solid_at(xi, f):
        wp.atomic_add(out_int, 0, 1)


def held_arrays(*owners):
    """The Warp arrays the objects hold in their attributes, directly or in a list or tuple (each once: the two
    buffers of the summation density share one)."""
    seen = {}
    for owner in owners:
        for value in vars(owner).values():
            for item in value if isinstance(value, (list, tuple)) else (value,):
                if isinstance(item, wp.array):
                    seen[id(item)] = item
    return list(seen.values())


def padded(values: np.ndarray, capacity: int, fill=0.0) -> np.ndarray:
    """values (N, ...) followed by rows of `fill` up to `capacity` rows (values itself when N = capacity)."""
    if len(values) == capacity:
        return values
    out = np.full((capacity, *values.shape[1:]), fill, dtype=values.dtype)
    out[:len(values)] = values
    return out


def array_bytes(a: wp.array) -> int:
    return a.size * wp.types.type_size_in_bytes(a.dtype)


class Solver:
    """SPH fluid against a voxel field: `model` (what the run never changes, Model.build from params and the grid),
    `fluid` (the state) and `scratch` (the buffer a step writes, then swapped in), and the step between them.

    positions, velocities: (N, 3) float [m], [m/s]. solid_packed: the .vox solid plane packed along z.
    domain: (lower, upper) of the voxel grid [m] (its walls). neighbors: "sorted" or "linked".
    collision: "swept" (the paper's), "point" (current position only: the failure mode), "none".
    densities: the continuity density's start (N,) [kg/m³] (None: ρ0; the summation recomputes it).
    capacity: the particles the arrays hold (default N): room for those emitters will add (`emit`). The live
    particles are the first `n` slots; every kernel runs over them only.
    """

    def __init__(self, params: SimParams, positions, velocities, solid_packed, grid_shape, grid_origin, voxel_size,
                 domain, neighbors=NEIGHBORS[0], collision=COLLISIONS[0], device=None, densities=None, capacity=None):
        if collision not in COLLISIONS:
            raise ValueError(f"unknown collision {collision!r}; known: {', '.join(COLLISIONS)}")
        self.model = Model.build(params, solid_packed, grid_shape, grid_origin, voxel_size, domain, device)
        self.device = dev = self.model.device
        self.collision = collision
        self.n = len(positions)
        self.capacity = cap = max(self.n, capacity or 0)
        self.next_id = self.n  # the original index the next emitted particle gets
        self.neighbors = make_neighbors(neighbors, self.model.cells, cap, dev)
        # two buffers: `fluid` holds the state, `scratch` takes a step's output (or the sort's copy) and then
        # swaps with it; `listed` is the one the neighbour lists were last built for. The continuity density is
        # carried per buffer (starting at ρ0, or `densities`); the summation's is one array both share, and so
        # are the ids (the sort moves them in place, a step leaves them: slot k of the new state holds the
        # particle slot k held).
        self.continuity = params.density == "continuity"
        rho = [wp.full(cap, params.rest_density, dtype=float, device=dev) for _ in range(1 + self.continuity)]
        if densities is not None and self.continuity:  # the start's densities (N,) [kg/m³]; default ρ0
            rho[0].assign(padded(np.asarray(densities, np.float32), cap, params.rest_density))
        self.fluid = State(wp.array(padded(np.asarray(positions, np.float32).reshape(-1, 3), cap), dtype=wp.vec3, device=dev),
                           wp.array(padded(np.asarray(velocities, np.float32).reshape(-1, 3), cap), dtype=wp.vec3, device=dev),
                           wp.array(padded(np.arange(self.n, dtype=np.int32), cap, -1), device=dev), rho[0])
        self.scratch = State(wp.empty(cap, dtype=wp.vec3, device=dev), wp.empty(cap, dtype=wp.vec3, device=dev),
                             self.fluid.ids, rho[-1])
        self.gradient = GradientCalibration(params, self.model.constants, cap, dev)
        self.gradient.n = self.n
        # where the measurement writes each particle's trace: the spare buffer's continuity density, which nothing
        # reads before the next sort or step overwrites it (_measure_gradient); the summation's density is one
        # array both buffers share, so it gets an array of its own
        self._traces = wp.empty(cap if self.gradient.enabled and not self.continuity else 0, dtype=float, device=dev)
        self.contacts = wp.zeros(2, dtype=wp.int32, device=dev)  # [wall contacts, rescued from a solid voxel]
        self.diag_float = wp.zeros(4, dtype=float, device=dev)
        self.diag_int = wp.zeros(2, dtype=wp.int32, device=dev)
        self.energy = wp.zeros(3, dtype=wp.float64, device=dev)  # kinetic, potential, elastic [J]
        g = np.asarray(params.gravity, float)
        # the domain's lowest point along gravity: potential energy is counted from there
        self.floor = min(float(-np.dot(corner, g)) for corner in box_corners(*domain)) / max(float(np.linalg.norm(g)), 1e-30)
        self._graphs = {}  # (dt, starting buffers) -> (graph or None, the buffer its last step listed)
        self.steps_done = 0
        self.observers = None  # probes, gauges, forces (observe.Observers): sampled at the start of each step
        self.inlets = None  # every inlet's buffer zone (inflow_kernels.BufferZone) while one is open: set_inlets
        self.inlet_of = None  # by particle id: the inlet whose buffer moves it, -1 none (allocated with the first)
        self._keep = None  # the sinks' drain: keep flags and their scan (allocated with the first drain)
        self._boxes = (None, None)  # the sinks' boxes as last uploaded: (their bytes, device arrays)
        self._update_density()

    @property
    def rho(self) -> wp.array:
        """The current densities (N,) [kg/m³], slot by slot."""
        return self.fluid.rho

    def _neighbors_and_density(self) -> State:
        """Neighbour lists and densities (fluid and wall samples) of the current state, which the sort (when the
        method reorders) first copies into the scratch buffer by cell: that copy is the state then. Returns it."""
        s, spare = self.fluid, self.scratch
        # the sort leaves s.x and s.v spent (neighbors.SortedCells.build): s is the spare buffer after it
        if self.neighbors.build(s.x, s.v, s.ids, spare.x, spare.v, spare.rho, s.rho if self.continuity else None,
                                n=self.n):
            self.fluid, self.scratch = spare, s
        s, m = self.fluid, self.model
        if not self.continuity:
            wp.launch(sk.density_kernel(self.neighbors.name, m.wall.method), dim=self.n, device=self.device,
                      inputs=[s.x, *self.neighbors.arrays(), m.cells, m.constants, *m.wall.ranges()], outputs=[s.rho])
        m.wall.update(s.x, self.neighbors, lanes_for(self.n, self.device))
        self.listed = s
        return s

    def _update_density(self):
        """Densities of the initial state, so that frame 0's diagnostics are real, and the gradient correction
        measured on it."""
        self._neighbors_and_density()
        self._measure_gradient()

    def _measure_gradient(self):
        """The gradient correction on the positions the neighbour lists were built for (the start of the last
        step, whose buffer no later step has overwritten yet)."""
        # the spare buffer's densities: after a step those of its start (the listed state's, which nothing reads
        # again), after a sort the unsorted copy's
        traces = self.scratch.rho if self.continuity else self._traces
        self.gradient.measure(self.listed.x, self.neighbors, self.model.cells, self.model.wall, traces)

    def _step(self, dt: float):
        """One step from `fluid` into `scratch`, which then swap: neighbours and densities, forces and
        kick-drift, collision, the density's rate."""
        dev, n, m = self.device, self.n, self.model
        c, g, wall = m.constants, m.cells, m.wall
        src = self._neighbors_and_density()
        dst = self.scratch
        if self.observers is not None:  # the state this step starts from, its lists and densities fresh
            self.observers.sample(src.x, src.v, src.rho, self.neighbors, self.gradient.scale)
        lists = self.neighbors.arrays()
        lanes = lanes_for(n, dev)
        # the swept collision inside the acceleration pass, unless an inlet's velocities come between them
        fused = self.collision == "swept" and self.inlets is None
        wp.launch(sk.acceleration_kernel(self.neighbors.name, lanes, fused, wall.method), dim=n * lanes, device=dev,
                  inputs=[src.x, src.v, src.rho, *lists, g, c, *wall.with_density(), self.gradient.scale, dt, m.field],
                  outputs=[dst.rho, dst.x, dst.v, self.contacts])  # dst.rho: δ-SPH's rate (with continuity)
        if self.inlets is not None:
            wp.launch(ik.impose_inflow, dim=n, device=dev,
                      inputs=[src.x, src.ids, self.inlets, 0.5 * m.params.spacing, dt, c, self.inlet_of],
                      outputs=[dst.x, dst.v, self.inlet_work, self.inlet_held])
        if self.collision == "swept" and not fused:
            wp.launch(ck.collide, dim=n, device=dev, inputs=[src.x, dst.x, dst.v, dt, m.field],
                      outputs=[self.contacts])
        elif self.collision == "point":
            wp.launch(ck.point_sample_collide, dim=n, device=dev, inputs=[dst.x, src.x, dst.v, m.field],
                      outputs=[self.contacts])
        if self.continuity:  # with the velocities after the kick (continuity_kernels.py says why)
            wp.launch(dk.density_rate_kernel(self.neighbors.name, lanes, wall.method), dim=n * lanes, device=dev,
                      inputs=[src.x, dst.v, *lists, g, c, *wall.ranges(), wall.near, src.rho, dt],
                      outputs=[dst.rho])
        if self.observers is not None:
            self.observers.tick()
        self.fluid, self.scratch = dst, src

    def _pair(self, dt: float):
        """Two steps: every buffer is back where it started, so a CUDA graph of them can be replayed."""
        self._step(dt)
        self._step(dt)

    def advance(self, steps: int, dt: float, use_graph: bool = True, frame_start: int | None = None):
        """`steps` steps of `dt` [s]; on CUDA, pairs of steps replay one captured graph. The gradient correction
        is measured after them, once per call (a frame's worth of steps in a run; with emitters, once per chunk
        between layers), for the next call: so a stored frame holds the correction its next step uses
        (`gradient_scale`, what a resumed run restores).
        frame_start: the step the observers' frame began at, when a frame's steps come in several calls
        (emitters, pipeline/inflow.py): only the call that starts the frame begins the observers' frame (a later call
        would rewind their clock onto the samples already taken); default this call's first."""
        if self.observers is not None and (frame_start is None or frame_start == self.steps_done):
            self.observers.begin(self.steps_done)
        pairs, odd = divmod(steps, 2)
        if pairs and use_graph and self.device.is_cuda:
            # a graph replays the arrays it was captured on, and an odd step leaves the state in others: with
            # linked lists the state's buffer flips every step
            # launches hold n; a graph captured without observers (settling, pipeline/settle.py) has none of their
            # kernels, and one with them samples into their buffers: neither may stand in for the other
            key = (dt, id(self.fluid), self.n, lanes_for(self.n, self.device),
                   self.observers is not None)
            if key not in self._graphs:
                self._graphs[key] = (self._capture(dt), self.listed)
            graph, listed = self._graphs[key]
            if graph is not None:
                for _ in range(pairs):
                    wp.capture_launch(graph)
                self.listed = listed
                pairs = 0
        for _ in range(pairs):
            self._pair(dt)
        if odd:
            self._step(dt)
        self.steps_done += steps
        if steps:
            self._measure_gradient()

    def _capture(self, dt: float):
        # capturing records the launches without running them, but the Python side of the two steps runs: a pair
        # brings it back to where it started, a capture that fails half-way must be undone
        saved = (self.fluid, self.scratch, self.listed)
        try:
            with wp.ScopedCapture(device=self.device) as capture:
                self._pair(dt)
            return capture.graph
        except Exception:  # capture unsupported here (driver, allocator): plain launches work the same
            self.fluid, self.scratch, self.listed = saved
            return None

    def sample_now(self) -> None:
        """Sample the observers on the current state without stepping (the run's last state, or a stored frame
        loaded by `load_state`): a frame of one sample at step `steps_done`."""
        self.observers.begin(self.steps_done)
        s = self._neighbors_and_density()
        self._measure_gradient()
        self.observers.sample(s.x, s.v, s.rho, self.neighbors, self.gradient.scale)

    def load_state(self, positions, velocities, densities, steps_done: int, order=None,
                   gradient_scale: float | None = None) -> None:
        """Replace the state by a stored frame's, in the original particle order: (N, 3) [m], (N, 3) [m/s], (N,)
        [kg/m³] (kept with the continuity density, recomputed by the summation).

        order: the frame's `solver_order` (the particle in each of the solver's slots; with emitters, of the live
        slots only, and positions etc. hold a row per slot of the capacity): the state is put back in
        those slots, so that the next neighbour build sorts it as the uninterrupted run did (a particle's place
        within its cell sets the order of its sums). gradient_scale: the frame's correction for its next step.
        With both, the next steps repeat the uninterrupted run's (bit for bit on the CPU); without, the next
        build sorts the state anew and the correction is measured on it."""
        order = np.arange(self.n, dtype=np.int32) if order is None else np.asarray(order, np.int32)
        cap = self.capacity
        self.n = self.gradient.n = len(order)  # emitters: the frame's live particles, fewer than the capacity
        self._graphs.clear()
        self.fluid.x.assign(padded(np.asarray(positions, np.float32)[order], cap))
        self.fluid.v.assign(padded(np.asarray(velocities, np.float32)[order], cap))
        self.fluid.ids.assign(padded(order, cap, -1))
        if self.continuity:
            self.fluid.rho.assign(padded(np.asarray(densities, np.float32)[order], cap, self.model.params.rest_density))
        self.steps_done = steps_done
        if gradient_scale is None:
            self._update_density()
        else:
            self.gradient.scale.assign(np.array([gradient_scale], np.float32))

    def solver_order(self) -> np.ndarray:
        """(N,) int32: the original index of the particle in each slot of the current state."""
        return self.fluid.ids.numpy()[:self.n] if self.neighbors.reorders or self.capacity > self.n \
            else np.arange(self.n, dtype=np.int32)

    @property
    def replays_graphs(self) -> bool:
        """Whether any step so far replayed a captured CUDA graph (benchmarks report it beside their timings)."""
        return any(graph is not None for graph, _ in self._graphs.values())

    def diagnostics(self) -> dict:
        """Frame diagnostics of the current state; resets the counters of wall contacts and of particles the
        collision found in a solid voxel and moved out (`rescued`, collision_kernels.swept_collision) since the last
        call.
        The energies [J] (energy_kernels.py): kinetic, potential above the domain's floor, elastic (the fluid's
        and the wall samples', theirs from the densities of the last step's start)."""
        m = self.model
        self.diag_float.zero_()
        self.diag_int.zero_()
        wp.launch(frame_diagnostics, dim=self.n, device=self.device,
                  inputs=[self.fluid.x, self.fluid.v, self.rho, m.params.rest_density, m.field],
                  outputs=[self.diag_float, self.diag_int])
        self.energy.zero_()
        wp.launch(ek.sum_fluid_energy, dim=self.n, device=self.device,
                  inputs=[self.fluid.x, self.fluid.v, self.rho, m.constants, self.floor, self.gradient.scale],
                  outputs=[self.energy])
        wp.launch(ek.sum_wall_energy, dim=m.wall.count, device=self.device,
                  inputs=[m.wall.rho, m.constants, self.gradient.scale], outputs=[self.energy])
        energy = self.energy.numpy()
        fl = self.diag_float.numpy()
        it = self.diag_int.numpy()
        contacts, rescued = (int(c) for c in self.contacts.numpy())
        self.contacts.zero_()
        compression, expansion = float(max(fl[1], 0.0)), float(max(fl[3], 0.0))
        # max_density_error: the name sweeps and old files know, the compression (what stiffness bounds)
        return {"max_speed": float(fl[0]), "max_density_error": compression, "max_compression": compression,
                "max_expansion": expansion,
                "mean_density_error": float(fl[2]) / max(self.n, 1), "inside_solid": int(it[0]),
                "nonfinite": int(it[1]), "wall_contacts": contacts, "rescued": rescued,
                "energy_kinetic": float(energy[0]), "energy_potential": float(energy[1]),
                "energy_elastic": float(energy[2]), "gradient_scale": self.gradient.value()}

    def stop(self) -> None:
        """Every particle's velocity to zero (settling's quench)."""
        self.fluid.v.zero_()

    def device_bytes(self) -> dict:
        """Bytes of memory the solver's arrays hold on its device, by part: the particles' (state, densities,
        scratch), the neighbour search's (per cell and per particle), the wall samples', the gradient
        measurement's, the voxel field's. Benchmarks report the total per particle (issue 17: ≤ 100 B)."""
        parts = {"particles": (self, self.fluid, self.scratch), "neighbours": (self.neighbors,),
                 "wall_samples": (self.model.wall,), "gradient": (self.gradient,)}
        counted, out = set(), {}
        for name, owners in parts.items():  # an array lent to a later part (the gradient's traces) counts once
            arrays = [a for a in held_arrays(*owners) if id(a) not in counted]
            counted.update(id(a) for a in arrays)
            out[name] = sum(array_bytes(a) for a in arrays)
        out["voxels"] = array_bytes(self.model.field.bits)
        out["total"] = sum(out.values())
        return out

    def state(self):
        """(positions, velocities, densities) in the original particle order, numpy float32: one row per slot of
        the capacity, NaN for particles not emitted yet or removed (none when nothing is emitted or removed)."""
        n, ids = self.n, self.solver_order()
        x, v, rho = self.fluid.x.numpy()[:n], self.fluid.v.numpy()[:n], self.rho.numpy()[:n]
        if n == self.capacity:
            order = np.argsort(ids)
            return x[order], v[order], rho[order]
        out = [np.full((self.capacity, 3), np.nan, np.float32), np.full((self.capacity, 3), np.nan, np.float32),
               np.full(self.capacity, np.nan, np.float32)]
        for target, values in zip(out, (x, v, rho)):
            target[ids] = values
        return tuple(out)

    def emit(self, positions, velocities, inlet: int = -1) -> int:
        """Add particles (K, 3) [m], [m/s] at ρ0 in the slots after the live ones (issue 19's emitters); as many
        as the capacity still holds; inlet: the inlet (set_inlets' number) whose buffer moves them, -1 none.
        Returns how many were added."""
        k = min(len(positions), self.capacity - self.n)
        if k <= 0:
            return 0
        n, s = self.n, self.fluid
        s.x[n:n + k].assign(np.asarray(positions[:k], np.float32))
        s.v[n:n + k].assign(np.asarray(velocities[:k], np.float32))
        s.ids[n:n + k].assign(np.arange(self.next_id, self.next_id + k, dtype=np.int32))
        if self.continuity:
            s.rho[n:n + k].fill_(self.model.params.rest_density)
        if inlet >= 0:
            self.inlet_of[self.next_id:self.next_id + k].fill_(inlet)
        self.next_id += k
        self._resize(n + k)
        return k

    def set_inlets(self, zones, opened, adopt: bool = False) -> None:
        """Every inlet's buffer zone (emitters.BufferZone, in the order `emit` numbers them) and which are open now.
        adopt: every particle now in an open zone is that inlet's (a resumed run: the flags are not stored).
        inlet_work gathers the energy [J] the zones give the fluid, inlet_held the particles they keep out
        (take_inlet_work)."""
        if self.inlet_of is None:
            self.inlet_of = wp.full(self.capacity, -1, dtype=wp.int32, device=self.device)
            self.inlet_work = wp.zeros(1, dtype=wp.float64, device=self.device)
            self.inlet_held = wp.zeros(1, dtype=wp.int32, device=self.device)
        self.inlets = wp.array([ik.device_zone(z, o) for z, o in zip(zones, opened)], dtype=ik.BufferZone,
                               device=self.device) if any(opened) else None
        self._graphs.clear()  # a graph holds the zones' array it was captured with
        if adopt and self.inlets is not None and self.n:
            wp.launch(ik.adopt, dim=self.n, device=self.device,
                      inputs=[self.fluid.x, self.fluid.ids, self.inlets, 0.5 * self.model.params.spacing],
                      outputs=[self.inlet_of])

    def take_inlet_work(self) -> tuple[float, int]:
        """(the energy [J] the inlets gave the fluid, the particle-steps their zones kept water out) since the last
        call (inflow_kernels.impose_inflow)."""
        if self.inlet_of is None:
            return 0.0, 0
        work, held = float(self.inlet_work.numpy()[0]), int(self.inlet_held.numpy()[0])
        self.inlet_work.zero_()
        self.inlet_held.zero_()
        return work, held

    def nearest_fluid(self, points) -> np.ndarray:
        """(K,) the distance [m] from each of `points` (K, 3) to the nearest live particle (h where none is within
        h), on the neighbour lists of the last build: their slots hold the current positions."""
        if self.n == 0 or len(points) == 0:
            return np.full(len(points), self.model.params.h)
        new = wp.array(np.asarray(points, np.float32), dtype=wp.vec3, device=self.device)
        out = wp.empty(len(points), dtype=float, device=self.device)
        wp.launch(ik.nearest_fluid_kernel(self.neighbors.name), dim=len(points), device=self.device,
                  inputs=[new, self.fluid.x, *self.neighbors.arrays(), self.model.cells, self.model.constants],
                  outputs=[out])
        return np.sqrt(out.numpy())

    def remove(self, doomed) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Remove the live particles for which doomed(x (n, 3), v (n, 3)) is True (issue 19's sinks); the others
        move up into the first slots, in their order. Returns the removed ones' (positions, velocities, densities)."""
        s, n = self.fluid, self.n
        x, v = s.x.numpy()[:n].copy(), s.v.numpy()[:n].copy()  # copies: on the CPU .numpy() is a view
        rho = s.rho.numpy()[:n].copy()
        gone = np.asarray(doomed(x, v), bool)
        if not gone.any():
            return x[:0], v[:0], rho[:0]
        keep = ~gone
        left = int(keep.sum())
        for array in (s.x, s.v, s.ids) + ((s.rho,) if self.continuity else ()):
            values = array.numpy()[:n][keep]  # fancy indexing: a copy
            if left:
                array[:left].assign(values)
        self._resize(left)
        return x[gone], v[gone], rho[gone]

    def drain(self, lower, upper) -> tuple[int, float]:
        """Remove the live particles inside any of the boxes (K, 3) [lower, upper] [m] (issue 19's sinks), on the
        device: the others move up into the first slots, in their order (a scan of keep flags, then a scatter into
        the scratch buffer, which becomes the state). Returns (how many were removed, the kinetic + potential +
        elastic energy [J] they took, as the budget counts it)."""
        n = self.n
        if n == 0 or len(lower) == 0:
            return 0, 0.0
        if self._keep is None:
            self._keep = wp.empty(self.capacity, dtype=wp.int32, device=self.device)
            self._slot = wp.empty(self.capacity, dtype=wp.int32, device=self.device)
            self._removed = wp.zeros(3, dtype=wp.float64, device=self.device)
            self._kept_ids = wp.empty(self.capacity, dtype=wp.int32, device=self.device)  # both states' one id
            # array cannot take its own compaction
            self._no_density = wp.empty(0, dtype=float, device=self.device)
        key = (np.asarray(lower, np.float32).tobytes(), np.asarray(upper, np.float32).tobytes())
        if self._boxes[0] != key:  # the sinks are fixed: uploaded once
            self._boxes = (key, [wp.array(np.asarray(b, np.float32).reshape(-1, 3), dtype=wp.vec3, device=self.device)
                                 for b in (lower, upper)])
        src, dst, dev = self.fluid, self.scratch, self.device
        wp.launch(ik.keep_outside_boxes, dim=n, device=dev, inputs=[src.x, *self._boxes[1]], outputs=[self._keep])
        wp.utils.array_scan(self._keep[:n], self._slot[:n], inclusive=False)
        left = int(self._slot[n - 1:n].numpy()[0]) + int(self._keep[n - 1:n].numpy()[0])
        if left == n:  # nothing in a sink: the state stays where it is
            return 0, 0.0
        self._removed.zero_()
        rho_out = dst.rho if self.continuity else self._no_density
        wp.launch(ik.compact_kept, dim=n, device=dev,
                  inputs=[self._keep, self._slot, src.x, src.v, src.ids, src.rho, self.model.constants, self.floor,
                          self.gradient.scale],
                  outputs=[dst.x, dst.v, self._kept_ids, rho_out, self._removed])
        wp.copy(src.ids, self._kept_ids, count=left)
        self.fluid, self.scratch = dst, src
        self._resize(left)
        return n - left, float(self._removed.numpy().sum())

    def relist(self) -> None:
        """Build the neighbour lists (and densities) of the current state now, as a step's start does."""
        if self.n:
            self._neighbors_and_density()

    def _resize(self, n: int) -> None:
        """The live count is now n: the kernels' launches (and the graphs holding them) follow it."""
        self.n = n
        self.gradient.n = n
        self._graphs.clear()
        if n:
            self._neighbors_and_density()
