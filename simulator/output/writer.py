"""Trajectories to HDF5 (H5MD-style), one frame appended and flushed at a time, plus an XDMF sidecar for ParaView.

    /h5md                                   version, creator
    /particles/fluid/{position,velocity}/{value (F, N, 3), time (F,), step (F,)}
    /particles/fluid/density/{value (F, N), time, step}
    /particles/fluid/pressure/{value (F, N), time, step}   p = k (ρ − ρ0), clamped at 0 [Pa] (the scheme's own)
    /particles/fluid/solver_order/{value (F, N) int32, time, step}   the particle in each of the solver's slots:
                                            with the state and /observables/gradient_scale, what a resumed run
                                            needs to repeat the uninterrupted one (pipeline/resume.py)
    /observables/<name>/{value (F,), time, step}   per-frame diagnostics (OBSERVABLES), the energy budget with them
    /observables/{probes,gauges,forces}/<name>/<quantity>/{value (S, ...), time (S,), step (S,)}
                                            samples of sph/observe.py (their own rate; attribute "unit" on value),
                                            beside each section's static data (probe points, gauge ends, ...)
    /parameters                             attributes: scene text, parameters, .vox key, versions, device
    /obstacles/<object>/{vertices (V, 3), triangles (T, 3)}   the scene's meshes as placed (obstacles.py)

The particle datasets are chunked one frame deep and chunks.PARTICLES_PER_CHUNK particles across, shuffled and
deflated at level 1, the chunks compressed on every core (chunks.py).

The file is open only while a frame is appended: between frames it is closed and consistent, so it can be read
while the run goes on, and a killed run keeps every frame written before (HDF5's SWMR mode would leave a killed
file flagged as open, unreadable until `h5clear -s`). The root attribute `frames_complete` is set last in each
append: a frame torn by a kill lies beyond it.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
from pathlib import Path
from xml.sax.saxutils import quoteattr

import h5py
import numpy as np

from foundation.errors import OptionError, ResourceError

from .chunks import frame_chunks, write_frame

#: bytes a frame takes per particle before compression (position, velocity: 12; density, pressure, order: 4)
FRAME_BYTES_PER_PARTICLE = 36
#: what a frame's append may need beyond its data (HDF5 chunk records, the observables, the XDMF sidecar's growth)
FRAME_OVERHEAD_BYTES = 1 << 18

OBSERVABLES = ("dt", "max_density_error", "max_compression", "max_expansion", "mean_density_error", "max_speed",
               "wall_contacts", "inside_solid", "rescued",
               "energy_kinetic", "energy_potential", "energy_elastic", "energy_total", "energy_change",
               "gradient_scale")
#: a run with emitters or sinks also has these (inflow.Flows.counts): live particles, emitted and removed so far,
#: the energy they carried in and out [J], nozzle points blocked by water so far; its particle datasets hold one row per slot of the capacity, NaN
#: for a particle not emitted yet or removed
FLOW_OBSERVABLES = ("particles", "emitted", "removed", "energy_in", "energy_out", "blocked")


class TrajectoryWriter:
    """series: observe.Series to create under /observables (each appended by `append`'s samples);
    statics: {group under /observables: {name: value}}: arrays become datasets, scalars attributes.
    obstacles: {object name: (vertices (V, 3) [m], triangles (T, 3))}, the scene's placed meshes (obstacles.py),
    stored once under /obstacles so that the XDMF sidecar shows them beside the fluid."""

    def __init__(self, path: Path, n: int, attributes: dict, series=(), statics=None, obstacles=None, flows=False):
        self.path = Path(path)
        self.n = n
        self.path.parent.mkdir(parents=True, exist_ok=True)
        f = h5py.File(self.path, "w", locking=False)
        h5md = f.create_group("h5md")
        h5md.attrs["version"] = np.array([1, 1])
        h5md.create_group("creator").attrs.update({"name": "voxsph", "version": attributes.get("tool_version", "")})
        params = f.create_group("parameters")
        for key, value in attributes.items():
            params.attrs[key] = value if isinstance(value, (str, int, float)) else json.dumps(value)
        fluid = f.create_group("particles/fluid")
        for name, tail in (("position", (3,)), ("velocity", (3,)), ("density", ()), ("pressure", ())):
            self._series(fluid.create_group(name), (n, *tail), np.float32)
        self._series(fluid.create_group("solver_order"), (n,), np.int32)
        observables = f.create_group("observables")
        for name in OBSERVABLES + (FLOW_OBSERVABLES if flows else ()):
            self._series(observables.create_group(name), (), np.float64)
        for item in series:
            self._samples(observables.create_group(item.path), item)
        for group, values in (statics or {}).items():
            target = observables.require_group(group)
            for name, value in values.items():
                if np.ndim(value):
                    target.create_dataset(name, data=np.asarray(value))
                else:
                    target.attrs[name] = value
        for name, (vertices, triangles) in (obstacles or {}).items():
            group = f.create_group(f"obstacles/{name}")
            for key, data, dtype in (("vertices", vertices, np.float32), ("triangles", triangles, np.int32)):
                group.create_dataset(key, data=np.asarray(data, dtype).reshape(-1, 3), compression="gzip",
                                     compression_opts=1, chunks=True if len(data) else None)
        f.attrs["frames_complete"] = 0
        f.close()
        self.frames = 0

    @classmethod
    def reopen(cls, path: Path, n: int, frames: int) -> "TrajectoryWriter":
        """A writer appending to an existing run after its first `frames` frames (pipeline/resume.py cut it there)."""
        writer = cls.__new__(cls)
        writer.path, writer.n, writer.frames = Path(path), n, frames
        return writer

    @staticmethod
    def _series(group, shape, dtype):
        # a frame's row in chunks of PARTICLES_PER_CHUNK particles, deflated on every core (chunks.py)
        chunk = frame_chunks(shape[0], shape[1:]) if shape else (256,)
        group.create_dataset("value", shape=(0, *shape), maxshape=(None, *shape), dtype=dtype, chunks=chunk,
                             compression="gzip" if shape else None, compression_opts=1 if shape else None,
                             shuffle=bool(shape))
        group.create_dataset("time", shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(256,))
        group.create_dataset("step", shape=(0,), maxshape=(None,), dtype=np.int64, chunks=(256,))

    @staticmethod
    def _samples(group, item):
        # chunks of ~64 kB of rows: many small samples per frame, read back as whole series
        row = int(np.prod(item.shape, dtype=np.int64)) if item.shape else 1
        rows = int(min(4096, max(1, 8192 // row)))
        value = group.create_dataset("value", shape=(0, *item.shape), maxshape=(None, *item.shape), dtype=np.float64,
                                     chunks=(rows, *item.shape))
        value.attrs.update({"unit": item.unit, "description": item.description})
        group.create_dataset("time", shape=(0,), maxshape=(None,), dtype=np.float64, chunks=(rows,)).attrs["unit"] = "s"
        group.create_dataset("step", shape=(0,), maxshape=(None,), dtype=np.int64, chunks=(rows,))

    def append(self, time: float, step: int, position, velocity, density, pressure, diagnostics: dict, samples=None,
               dt: float = 0.0, solver_order=None):
        """Append one frame and flush it to disk; samples: {series path: (values (S, ...), steps (S,))} taken
        during the frame (observe.Observers.collect), their times steps · dt; solver_order: (N,) (None: the
        original order)."""
        order = np.arange(self.n, dtype=np.int32) if solver_order is None else solver_order
        if len(order) < self.n:  # emitters: the slots beyond the live particles hold none (-1)
            order = np.concatenate([order, np.full(self.n - len(order), -1, np.int32)])
        self._check_room()
        data = {"particles/fluid/position": position, "particles/fluid/velocity": velocity,
                "particles/fluid/density": density, "particles/fluid/pressure": pressure,
                "particles/fluid/solver_order": order}
        data.update({f"observables/{name}": diagnostics[name] for name in OBSERVABLES})
        data.update({f"observables/{name}": diagnostics[name] for name in FLOW_OBSERVABLES if name in diagnostics})
        with h5py.File(self.path, "a", locking=False) as f:
            for group, frame_value in data.items():
                for key, item in (("value", frame_value), ("time", time), ("step", step)):
                    dataset = f[f"{group}/{key}"]
                    dataset.resize(self.frames + 1, axis=0)
                    write_frame(dataset, self.frames, item)
            self._append_samples(f, samples or {}, dt)
            times = f["particles/fluid/position/time"][:]
            obstacles = [(name, len(g["vertices"]), len(g["triangles"])) for name, g in f.get("obstacles", {}).items()]
            f.attrs["frames_complete"] = self.frames + 1
        self.frames += 1
        write_xdmf(self.path, self.n, self.frames, times, obstacles)

    def _check_room(self) -> None:
        """Refuse (ResourceError) a frame the disk or the file-size limit may not hold, before writing any of it:
        a write that fails half-way can leave HDF5's index of the file torn, and every frame before with it."""
        need = 2 * FRAME_BYTES_PER_PARTICLE * self.n + FRAME_OVERHEAD_BYTES
        room = shutil.disk_usage(self.path.parent).free
        limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
        if limit != resource.RLIM_INFINITY:
            room = min(room, limit - self.path.stat().st_size)
        if room < need:
            kept = f"frames 0-{self.frames - 1} are kept" if self.frames else "no frame was written"
            raise ResourceError(f"{self.path}: the disk is full or the file-size limit reached (room for "
                                f"{max(room, 0) / 2**20:.1f} MiB, a frame may need {need / 2**20:.1f} MiB): {kept}; "
                                "free some space and continue with --resume")

    def append_samples(self, samples: dict, dt: float) -> None:
        """Samples without a frame (the run's last state, sampled after its last frame)."""
        with h5py.File(self.path, "a", locking=False) as f:
            self._append_samples(f, samples, dt)

    @staticmethod
    def _append_samples(f, samples: dict, dt: float) -> None:
        for path, (values, steps) in samples.items():
            if len(steps) == 0:
                continue
            group = f[f"observables/{path}"]
            start = group["step"].shape[0]
            for key, data in (("value", values), ("step", steps), ("time", np.asarray(steps) * dt)):
                group[key].resize(start + len(steps), axis=0)
                group[key][start:] = data

    def close(self):
        """Nothing stays open between frames; kept so callers can treat the writer like a file."""


def check_output_path(path: Path) -> None:
    """Refuse (OptionError) an output path no file can be written at, before anything runs."""
    text = str(path)
    if "\0" in text:
        raise OptionError(f"output path {text!r} holds a NUL character; give a file name without it")
    if len(path.name.encode()) > 255:
        raise OptionError(f"output file name {path.name[:40]}… is {len(path.name.encode())} bytes long; file systems "
                          "allow 255")
    if path.is_dir():
        raise OptionError(f"{path} is a folder; give a file name (.h5) inside it")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OptionError(f"{path}: {parent} is a file, not a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise OptionError(f"{path}: cannot write in {parent} (permission denied)")
            break


def xdmf_path(h5_path: Path) -> Path:
    return Path(h5_path).with_suffix(".xmf")


def write_xdmf(h5_path: Path, n: int, frames: int, times, obstacles=()) -> None:
    """A temporal collection of point clouds pointing into the HDF5 file (rewritten after each frame). With
    obstacles, (name, vertices, triangles) of /obstacles/<name>, each frame is a spatial collection of the point
    cloud and one triangle grid per obstacle (the same datasets every frame): ParaView opens the fluid and the
    scene's objects as blocks of one dataset."""
    name = Path(h5_path).name
    statics = "".join(
        f'<Grid Name={quoteattr("obstacle " + obstacle)} GridType="Uniform">'
        f'<Topology TopologyType="Triangle" NumberOfElements="{t}">'
        f'<DataItem Dimensions="{t} 3" NumberType="Int" Precision="4" Format="HDF">{name}:/obstacles/{obstacle}/triangles'
        f'</DataItem></Topology><Geometry GeometryType="XYZ">'
        f'<DataItem Dimensions="{v} 3" NumberType="Float" Precision="4" Format="HDF">{name}:/obstacles/{obstacle}/vertices'
        f'</DataItem></Geometry></Grid>' for obstacle, v, t in obstacles if v and t)
    grids = []
    for f in range(frames):
        def slab(dataset, cols):
            dims = f"{n} {cols}" if cols else f"{n}"
            full = f"{frames} {n} {cols}" if cols else f"{frames} {n}"
            start = f"{f} 0 0" if cols else f"{f} 0"
            stride = "1 1 1" if cols else "1 1"
            count = f"1 {n} {cols}" if cols else f"1 {n}"
            rank = 3 if cols else 2
            return (f'<DataItem ItemType="HyperSlab" Dimensions="{dims}">'
                    f'<DataItem Dimensions="3 {rank}" Format="XML">{start} {stride} {count}</DataItem>'
                    f'<DataItem Dimensions="{full}" NumberType="Float" Precision="4" Format="HDF">'
                    f'{name}:/particles/fluid/{dataset}/value</DataItem></DataItem>')
        time = f'<Time Value="{float(times[f]):.9g}"/>'
        fluid = (f'<Grid Name="{"fluid" if statics else f"frame{f}"}" GridType="Uniform">{"" if statics else time}'
                 f'<Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>'
                 f'<Geometry GeometryType="XYZ">{slab("position", 3)}</Geometry>'
                 f'<Attribute Name="velocity" AttributeType="Vector" Center="Node">{slab("velocity", 3)}</Attribute>'
                 f'<Attribute Name="density" AttributeType="Scalar" Center="Node">{slab("density", 0)}</Attribute>'
                 f'<Attribute Name="pressure" AttributeType="Scalar" Center="Node">{slab("pressure", 0)}</Attribute></Grid>')
        # with obstacles, each time is a spatial collection of the particles and the objects (XDMF's multiblock)
        grids.append(f'<Grid Name="frame{f}" GridType="Collection" CollectionType="Spatial">{time}{fluid}{statics}</Grid>'
                     if statics else fluid)
    text = ('<?xml version="1.0"?>\n<Xdmf Version="3.0"><Domain>'
            '<Grid Name="fluid" GridType="Collection" CollectionType="Temporal">\n'
            + "\n".join(grids) + "\n</Grid></Domain></Xdmf>\n")
    target = xdmf_path(h5_path)
    tmp = target.with_name(f".{target.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, target)
