"""Probes, gauges and forces on objects: planned from the scene on the host, sampled on the device inside the
step loop (observe_kernels.py), read back once a frame.

- `plan_for_scene(scene, grid, dt, substeps)` checks the sections against the grid (a probe outside the domain or in a
  solid voxel is a SceneError naming it) and decides each section's sampling interval in steps.
- `Observers(plan, solver)` allocates the buffers once; the solver calls `begin` before a frame's steps,
  `sample` at the start of every step (the state the step starts from, its neighbour lists and densities fresh)
  and `tick` at its end; `collect` reads a frame's samples back.

A section sampled every `every` steps holds the states s = 0, every, 2·every, ...: the sample at step s is the
state at time s · dt. Series are named by their path under /observables (output/writer.py), e.g. "probes/S1/pressure".
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import warp as wp

from foundation.errors import SceneError
from voxelizer.scene import DOMAIN_NAME

from . import observe_kernels as ok

#: samples per simulated second of a section that names no rate: every step, but no more than this (an impact
#: rises over ~1 ms; a run at dt = 10 µs need not store 100,000 samples a second)
MAX_DEFAULT_RATE = 10_000.0
#: gauge lines are sampled every quarter particle spacing, at most this many points per gauge
GAUGE_POINTS_PER_SPACING = 4
MAX_GAUGE_POINTS = 4096
#: wall samples summed serially per thread before one atomic add per object (observe_kernels.sum_forces_by_object)
FORCE_CHUNK = 64
#: device bytes the sample buffers of one frame may take (a frame's samples wait there until the frame is written)
MAX_BUFFER_BYTES = 2 * 1024**3
#: bytes per buffered sample of a probe point (pressure, velocity, density, kernel sum), a gauge, an object
PROBE_SAMPLE_BYTES, GAUGE_SAMPLE_BYTES, FORCE_SAMPLE_BYTES = 4 + 12 + 4 + 4, 4 + 12, 12 + 12
#: the name of the one entry of forces when the voxel file records no objects (format 1): every wall together
ALL_WALLS = "walls"


@dataclasses.dataclass(frozen=True)
class Series:
    """One sampled quantity. path: under /observables; shape: per sample, e.g. (P,) or (P, 3); unit: SI."""

    path: str
    shape: tuple
    unit: str
    description: str


@dataclasses.dataclass(frozen=True)
class Plan:
    """What a run samples. probes: ((name, points (P, 3), every), ...); gauges: ((name, start, end, every), ...);
    forces: (every, about (3,) or None) or None. steps_per_frame: the buffers' frame length."""

    probes: tuple
    gauges: tuple
    forces: tuple | None
    object_names: tuple
    steps_per_frame: int
    spacing: float

    @property
    def empty(self) -> bool:
        return not (self.probes or self.gauges or self.forces)


def every_steps(rate, dt: float) -> int:
    """Steps between samples at `rate` samples per simulated second (None: every step, capped)."""
    if rate is None:
        return max(1, math.ceil(1.0 / (MAX_DEFAULT_RATE * dt) - 1e-9))
    return max(1, round(1.0 / (rate * dt)))


def plan_for_scene(scene, grid, dt: float, substeps: int) -> Plan:
    """The scene's [[probe]], [[gauge]] and [forces] sections, checked against `grid` (see `plan`)."""
    return plan(scene.probes, scene.gauges, scene.forces, tuple(o.name for o in scene.objects), scene.particle_spacing,
                grid, dt, substeps, str(scene.path))


def plan(probes, gauges, forces, object_names, spacing: float, grid, dt: float, substeps: int, where: str,
         every=None) -> Plan:
    """Probes, gauges (simulator.config.observations.Probe, Gauge) and the [forces] dict (or None) checked against `grid`;
    every: steps between samples for all of them (None: from each section's rate and dt). Raises SceneError for
    a probe point or a gauge's start outside the domain or in a solid voxel."""
    solid = grid.solid() if probes or gauges else None
    for probe in probes:
        for k, point in enumerate(probe.points):
            _check_free(point, grid, solid, where,
                        f"probe '{probe.name}'" + (f" point {k + 1}" if len(probe.points) > 1 else ""))
    for gauge in gauges:
        _check_free(gauge.start, grid, solid, where, f"gauge '{gauge.name}' start")

    def steps(rate):
        return every or every_steps(rate, dt)

    def frame_samples(rate):
        return -(-substeps // steps(rate)) + 1

    need = (sum(len(p.points) * frame_samples(p.rate) * PROBE_SAMPLE_BYTES for p in probes)
            + sum(frame_samples(g.rate) * GAUGE_SAMPLE_BYTES for g in gauges)
            + (0 if forces is None else (len(object_names) + 1) * frame_samples(forces["rate"]) * FORCE_SAMPLE_BYTES))
    if need > MAX_BUFFER_BYTES:
        raise SceneError(f"{where}: the probes' samples of one frame would take {need / 1024**3:.1f} GiB on the device "
                         f"(at most {MAX_BUFFER_BYTES / 1024**3:.0f} GiB): give the [[probe]]s a lower rate, fewer "
                         "points, or raise [time] output_rate (a frame's samples are buffered until it is written)")
    return Plan(tuple((p.name, np.asarray(p.points, np.float32), steps(p.rate)) for p in probes),
                tuple((g.name, np.asarray(g.start, np.float32), np.asarray(g.end, np.float32), steps(g.rate))
                      for g in gauges),
                None if forces is None else (steps(forces["rate"]), forces["about"]),
                tuple(object_names), substeps, spacing)


def _check_free(point, grid, solid, where: str, what: str) -> None:
    idx = grid.voxel_of(np.asarray(point, np.float64)[None])[0]
    lower, upper = np.asarray(grid.origin), grid.upper
    if np.any(idx < 0) or np.any(idx >= np.asarray(grid.shape)):
        raise SceneError(f"{where}: {what} {list(point)} lies outside the domain "
                         f"{lower.round(6).tolist()} to {upper.round(6).tolist()}; move it into the fluid's space")
    if solid[tuple(idx)]:
        raise SceneError(f"{where}: {what} {list(point)} lies in a solid voxel (voxel {idx.tolist()}); a probe "
                         "samples the fluid: move it out of the wall, e.g. half a particle spacing into the fluid")


class Observers:
    """The device side of a Plan for one solver (its wall samples, cells and constants)."""

    def __init__(self, plan: Plan, solver, labels=None, grid=None):
        self.plan = plan
        self.solver = solver
        dev = self.device = solver.device
        self.clock = wp.zeros(2, dtype=wp.int32, device=dev)
        # V_j = ρ0 s³ / ρ_j: the lattice cell a particle fills, so the kernel sum reads 1 in the bulk (with the
        # calibrated mass m / ρ_j it would read m / (ρ0 s³) ≈ 0.8 between lattice sites)
        self.cell_mass = solver.model.params.rest_density * solver.model.params.spacing ** 3

        def cap(every):  # samples a frame can hold
            return -(-plan.steps_per_frame // every) + 1

        self.probes = []
        for name, points, every in plan.probes:
            p = len(points)
            self.probes.append(dict(name=name, every=every, points=wp.array(points, dtype=wp.vec3, device=dev),
                                    position=points, sums=wp.zeros(p, dtype=wp.vec3, device=dev),
                                    velocity_sums=wp.zeros(p, dtype=wp.vec3, device=dev), buffers={
                                        "pressure": wp.zeros((cap(every), p), dtype=float, device=dev),
                                        "velocity": wp.zeros((cap(every), p), dtype=wp.vec3, device=dev),
                                        "density": wp.zeros((cap(every), p), dtype=float, device=dev),
                                        "kernel_sum": wp.zeros((cap(every), p), dtype=float, device=dev)}))
        self.gauges = self._gauges(cap)
        self.forces = self._forces(cap, labels, grid)

    def _gauges(self, cap):
        if not self.plan.gauges:
            return None
        dev = self.device
        length = max(float(np.linalg.norm(end - start)) for _, start, end, _ in self.plan.gauges)
        k = int(min(max(math.ceil(length / self.plan.spacing * GAUGE_POINTS_PER_SPACING) + 1, 2), MAX_GAUGE_POINTS))
        # every gauge is sampled at k points (its own step): one scratch array, one launch for all gauges
        groups = {}
        for index, (name, start, end, every) in enumerate(self.plan.gauges):
            groups.setdefault(every, []).append((index, name, start, end))
        out = []
        for every, members in groups.items():
            starts = np.array([m[2] for m in members], np.float32)
            ends = np.array([m[3] for m in members], np.float32)
            t = np.linspace(0.0, 1.0, k, dtype=np.float64)
            points = (starts[:, None, :] + t[None, :, None] * (ends - starts)[:, None, :]).reshape(-1, 3)
            out.append(dict(every=every, names=[m[1] for m in members], k=k, starts_np=starts, ends_np=ends,
                            points=wp.array(points.astype(np.float32), dtype=wp.vec3, device=dev),
                            starts=wp.array(starts, dtype=wp.vec3, device=dev),
                            ends=wp.array(ends, dtype=wp.vec3, device=dev),
                            sums=wp.zeros(len(points), dtype=wp.vec3, device=dev),
                            velocity_sums=wp.zeros(0, dtype=wp.vec3, device=dev),  # a level needs no velocity
                            level=wp.zeros((cap(every), len(members)), dtype=float, device=dev),
                            surface=wp.zeros((cap(every), len(members)), dtype=wp.vec3, device=dev)))
        return out

    def _forces(self, cap, labels, grid):
        if self.plan.forces is None:
            return None
        every, about = self.plan.forces
        wall = self.solver.model.wall
        dev = self.device
        names = [ALL_WALLS] if labels is None else [DOMAIN_NAME, *self.plan.object_names]
        sample_x = wall.x.numpy() if wall.count else np.zeros((0, 3), np.float32)
        sample_label = self._sample_labels(sample_x, labels, grid, len(names))
        order = np.argsort(sample_label, kind="stable").astype(np.int32)
        refs = self._moment_references(about, labels, grid, len(names))
        return dict(every=every, names=names, about=refs,
                    order=wp.array(order, dtype=wp.int32, device=dev),
                    label=wp.array(sample_label[order].astype(np.int32), dtype=wp.int32, device=dev),
                    about_d=wp.array(refs.astype(np.float32), dtype=wp.vec3, device=dev),
                    per_sample=wp.zeros(wall.count, dtype=wp.vec3, device=dev),
                    samples=[int(np.count_nonzero(sample_label == k)) for k in range(len(names))],
                    force=wp.zeros((cap(every), len(names)), dtype=wp.vec3, device=dev),
                    moment=wp.zeros((cap(every), len(names)), dtype=wp.vec3, device=dev))

    @staticmethod
    def _sample_labels(sample_x, labels, grid, count) -> np.ndarray:
        """The object of each wall sample: the label of its voxel (0, the domain, outside the grid)."""
        if labels is None or len(sample_x) == 0:
            return np.zeros(len(sample_x), np.int64)
        idx = grid.voxel_of(sample_x)
        inside = np.all((idx >= 0) & (idx < np.asarray(grid.shape)), axis=1)
        out = np.zeros(len(sample_x), np.int64)
        out[inside] = labels[idx[inside, 0], idx[inside, 1], idx[inside, 2]]
        return np.where(out < count, out, 0)

    @staticmethod
    def _moment_references(about, labels, grid, count) -> np.ndarray:
        """Where moments are taken: the scene's [forces] about, else each object's centroid (of its solid
        voxels), the domain's centre for the domain's walls."""
        lower = np.asarray(grid.origin, np.float64)
        centre = lower + 0.5 * np.asarray(grid.shape) * grid.voxel_size
        refs = np.tile(np.asarray(about if about is not None else centre, np.float64), (count, 1))
        if about is None and labels is not None:
            for k in range(1, count):
                idx = np.argwhere(labels == k)
                if len(idx):
                    refs[k] = lower + (idx.mean(axis=0) + 0.5) * grid.voxel_size
        return refs

    # --- what the writer creates -------------------------------------------------------------------------
    def series(self) -> list:
        out = []
        for probe in self.probes:
            p = len(probe["position"])
            base = f"probes/{probe['name']}"
            out += [Series(f"{base}/pressure", (p,), "Pa", "pressure p = k (ρ − ρ0), clamped at 0; 0 where dry"),
                    Series(f"{base}/velocity", (p, 3), "m/s", "velocity; NaN where no fluid is within h"),
                    Series(f"{base}/density", (p,), "kg/m^3", "density; NaN where no fluid is within h"),
                    Series(f"{base}/kernel_sum", (p,), "1", "Σ V W: 1 inside the fluid, ½ at a free surface")]
        for group in self.gauges or []:
            for name in group["names"]:
                out += [Series(f"gauges/{name}/level", (), "m", "distance from the gauge's start to the free surface"),
                        Series(f"gauges/{name}/surface", (3,), "m", "the free surface's point on the gauge line")]
        if self.forces:
            for name in self.forces["names"]:
                out += [Series(f"forces/{name}/force", (3,), "N", "force of the fluid on the object"),
                        Series(f"forces/{name}/moment", (3,), "N m", "moment of that force about `about`")]
        return out

    def statics(self) -> dict:
        """{group path: {name: array}}: the probes' points, the gauges' ends, the moments' reference points."""
        out = {}
        for probe in self.probes:
            out[f"probes/{probe['name']}"] = {"position": probe["position"].astype(np.float64),
                                              "every_steps": probe["every"]}
        for group in self.gauges or []:
            for name, start, end in zip(group["names"], group["starts_np"], group["ends_np"]):
                out[f"gauges/{name}"] = {"start": start.astype(np.float64), "end": end.astype(np.float64),
                                         "every_steps": group["every"]}
        if self.forces:
            for k, name in enumerate(self.forces["names"]):
                out[f"forces/{name}"] = {"about": self.forces["about"][k], "every_steps": self.forces["every"],
                                         "wall_samples": self.forces["samples"][k]}
        return out

    # --- on the device, every step -------------------------------------------------------------------------
    def begin(self, first_step: int) -> None:
        """Before a frame's steps (outside any graph): its samples go to slots from 0."""
        wp.launch(ok.set_frame_start, dim=1, device=self.device, inputs=[int(first_step)], outputs=[self.clock])

    def sample(self, x, v, rho, neighbors, gradient_scale) -> None:
        """Launch every section's sampling on the state (x, v, rho), for which `neighbors`' lists and the wall
        samples' densities are current. Each section's kernels skip steps it does not sample."""
        s = self.solver.model
        dev, lists = self.device, neighbors.arrays()
        accumulate = ok.fluid_sums_kernel(neighbors.name)
        for probe in self.probes:
            sums = [probe["sums"], probe["velocity_sums"]]
            wp.launch(accumulate, dim=(len(probe["position"]), ok.COLUMNS), device=dev,
                      inputs=[probe["points"], x, v, rho, *lists, s.cells, s.constants, self.cell_mass, self.clock,
                              probe["every"]], outputs=sums)
            wp.launch(ok.store_probes, dim=len(probe["position"]), device=dev,
                      inputs=[*sums, s.constants, self.clock, probe["every"]], outputs=list(probe["buffers"].values()))
        for group in self.gauges or []:
            sums = [group["sums"], group["velocity_sums"]]
            wp.launch(accumulate, dim=(group["points"].shape[0], ok.COLUMNS), device=dev,
                      inputs=[group["points"], x, v, rho, *lists, s.cells, s.constants, self.cell_mass, self.clock,
                              group["every"]], outputs=sums)
            wp.launch(ok.find_levels, dim=len(group["names"]), device=dev,
                      inputs=[group["sums"], group["starts"], group["ends"], group["k"], self.clock, group["every"]],
                      outputs=[group["level"], group["surface"]])
        f = self.forces
        if f and s.wall.count:
            kernel = ok.wall_forces_kernel(neighbors.name)
            wp.launch(kernel, dim=s.wall.count, device=dev,
                      inputs=[s.wall.x, s.wall.rho, x, v, rho, *lists, s.cells, s.constants, gradient_scale,
                              self.cell_mass, self.clock, f["every"]], outputs=[f["per_sample"]])
            wp.launch(ok.sum_forces_by_object, dim=-(-s.wall.count // FORCE_CHUNK), device=dev,
                      inputs=[f["order"], f["label"], s.wall.x, f["per_sample"], f["about_d"], FORCE_CHUNK,
                              self.clock, f["every"]], outputs=[f["force"], f["moment"]])

    def tick(self) -> None:
        wp.launch(ok.tick, dim=1, device=self.device, inputs=[], outputs=[self.clock])

    # --- on the host, once a frame ---------------------------------------------------------------------------
    def collect(self, first_step: int, end_step: int) -> dict:
        """The samples of the states first_step ≤ s < end_step: {series path: (values (S, ...), steps (S,))}."""
        out = {}

        def rows(every, capacity):
            n0, n1 = -(-first_step // every), -(-end_step // every)
            count = min(n1 - n0, capacity)
            return count, (n0 + np.arange(count, dtype=np.int64)) * every

        for probe in self.probes:
            buffers = probe["buffers"]
            count, steps = rows(probe["every"], buffers["pressure"].shape[0])
            for quantity, buffer in buffers.items():
                out[f"probes/{probe['name']}/{quantity}"] = (buffer.numpy()[:count].copy(), steps)
        for group in self.gauges or []:
            count, steps = rows(group["every"], group["level"].shape[0])
            level, surface = group["level"].numpy()[:count].copy(), group["surface"].numpy()[:count].copy()
            for k, name in enumerate(group["names"]):
                out[f"gauges/{name}/level"] = (level[:, k], steps)
                out[f"gauges/{name}/surface"] = (surface[:, k], steps)
        f = self.forces
        if f:
            count, steps = rows(f["every"], f["force"].shape[0])
            # copies: on the CPU numpy() is a view of the buffer, and the buffer is cleared next
            force, moment = f["force"].numpy()[:count].copy(), f["moment"].numpy()[:count].copy()
            f["force"].zero_()  # summed by atomics: the next frame's slots start from 0
            f["moment"].zero_()
            for k, name in enumerate(f["names"]):
                out[f"forces/{name}/force"] = (force[:, k], steps)
                out[f"forces/{name}/moment"] = (moment[:, k], steps)
        return out
