"""Triangles to bitplanes on the device: the two voxelization methods, picked by name from a small registry.

- "conservative" (default): every depth layer of every column along all three axes (the exact form of the paper's
  rescanning: hidden cavities are found), inside by winding number, plus every voxel the surface passes through.
- "paper": the paper's six depth maps (eq. 7): the first boundary voxel seen from each face of the box, inside
  where all three views agree. It misses grazing surfaces and fills cavities hidden from all six faces; kept so
  the benchmarks and tests can show where.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import warp as wp

from foundation import available_host_memory
from foundation.errors import ResourceError

from . import column_kernels, combine_kernels, surface_kernels
from .geometry import Soup
from .grid import GridSpec

METHODS = ("conservative", "paper")
#: bumped whenever a method's output could change; part of the cache key
METHOD_VERSION = {"conservative": 1, "paper": 1}
#: device bytes per voxel (state, two touch planes or paper boundary, two output planes) and per packed byte
_BYTES_PER_VOXEL = 5
_CROSSING_BYTES = 12


@dataclasses.dataclass
class Voxelization:
    """What a method produced: both planes packed along z, counts, and the time of each stage [s]."""

    spec: GridSpec
    packed: dict
    counts: dict
    times: dict

    def planes(self) -> dict:
        from .fileformat import unpack_bits
        return {name: unpack_bits(raw, self.spec.shape) for name, raw in self.packed.items()}


def estimate_bytes(spec: GridSpec) -> int:
    """Device memory the methods need for `spec`, estimated before anything is allocated."""
    nx, ny, nz = spec.shape
    columns = nx * ny + ny * nz + nz * nx
    return _BYTES_PER_VOXEL * spec.count + columns * (8 + 4 * _CROSSING_BYTES)


#: the most elements one Warp array (and a kernel launch) may have: its shapes and indices are signed 32-bit
MAX_ARRAY_ELEMENTS = 2**31 - 1


def check_memory(spec: GridSpec, device: str) -> None:
    """Raise ResourceError when `spec` cannot fit on `device`, or has more voxels than one Warp array can index
    (a grid over 2³¹ voxels that fits in memory crashed inside Warp); the message gives the voxel size that fits."""
    need = estimate_bytes(spec)
    dev = wp.get_device(device)
    if dev.is_cuda:
        have, where = dev.free_memory, f"{dev.name} ({dev.alias})"
    else:
        have, where = available_host_memory(), "this machine's free memory"
    if need > 0.8 * have:
        raise ResourceError(f"a {spec.shape[0]}×{spec.shape[1]}×{spec.shape[2]} grid needs about {need / 2**30:.2f} GiB, "
                            f"more than 80% of {where} ({have / 2**30:.2f} GiB free); use a coarser resolution "
                            "or a larger voxel size")
    if spec.count > MAX_ARRAY_ELEMENTS:
        # the simulator's wall-sample pass covers the grid grown by a few voxels a side: keep 2% in hand
        fits = spec.voxel_size * (spec.count / (0.98 * MAX_ARRAY_ELEMENTS)) ** (1.0 / 3.0)
        raise ResourceError(f"a {spec.shape[0]}×{spec.shape[1]}×{spec.shape[2]} grid has {spec.count:,} voxels, more "
                            f"than the {MAX_ARRAY_ELEMENTS:,} one Warp array can index; use a voxel size of at "
                            f"least {fits:.4g} m (now {spec.voxel_size:.4g} m), or a coarser resolution")


class _Stages:
    """Wall time per stage, synchronising the device so that each stage is timed alone."""

    def __init__(self, device):
        self.device = device
        self.times = {}
        self._last = time.perf_counter()

    def done(self, name: str) -> None:
        wp.synchronize_device(self.device)
        now = time.perf_counter()
        self.times[name] = self.times.get(name, 0.0) + now - self._last
        self._last = now


def _crossings(verts, tris, spec: GridSpec, axis: int, device):
    """Depth and winding change of every column's crossings along `axis`, grouped by column."""
    shape = spec.shape
    nb, nc = shape[(axis + 1) % 3], shape[(axis + 2) % 3]
    counts = wp.zeros(nb * nc, dtype=wp.int32, device=device)
    empty_f = wp.empty(0, dtype=wp.float64, device=device)
    empty_i = wp.empty(0, dtype=wp.int32, device=device)
    wp.launch(column_kernels.find_crossings, dim=tris.shape[0], device=device,
              inputs=[verts, tris, axis, nb, nc, 0, counts], outputs=[counts, empty_f, empty_i])
    offsets = wp.empty_like(counts)
    wp.utils.array_scan(counts, offsets, inclusive=False)
    total = int(offsets[nb * nc - 1:].numpy()[0] + counts[nb * nc - 1:].numpy()[0]) if nb * nc else 0
    depth = wp.empty(max(total, 1), dtype=wp.float64, device=device)
    delta = wp.empty(max(total, 1), dtype=wp.int32, device=device)
    cursor = wp.zeros_like(counts)
    wp.launch(column_kernels.find_crossings, dim=tris.shape[0], device=device,
              inputs=[verts, tris, axis, nb, nc, 1, offsets], outputs=[cursor, depth, delta])
    return offsets, counts, depth, delta, nc


def _mark_surface(verts, tris, spec: GridSpec, device, touches_open, touches_closed) -> None:
    """One thread per (triangle, column along its dominant axis): balanced work for any triangle size."""
    shape = wp.vec3i(*spec.shape)
    ntris = tris.shape[0]
    if ntris == 0:
        return
    counts = wp.empty(ntris, dtype=wp.int32, device=device)
    wp.launch(surface_kernels.count_surface_columns, dim=ntris, device=device, inputs=[verts, tris, shape], outputs=[counts])
    offsets = wp.empty_like(counts)
    wp.utils.array_scan(counts, offsets, inclusive=False)
    total = int(offsets[ntris - 1:].numpy()[0] + counts[ntris - 1:].numpy()[0])
    if total:
        wp.launch(surface_kernels.mark_surface, dim=total, device=device, inputs=[verts, tris, offsets, ntris, shape],
                  outputs=[touches_open, touches_closed])


def _upload(vertices_index_space: np.ndarray, faces: np.ndarray, device):
    return (wp.array(vertices_index_space, dtype=wp.vec3d, device=device),
            wp.array(faces.astype(np.int32), dtype=wp.vec3i, device=device))


def voxelize_soup(soup: Soup, spec: GridSpec, method: str = "conservative", device: str | None = None) -> Voxelization:
    """Run `method` on the device and return the packed planes. Raises ResourceError before allocating too much."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; known: {', '.join(METHODS)}")
    device = wp.get_device(device)
    check_memory(spec, device.alias)
    stages = _Stages(device)
    index_vertices = spec.to_index_space(soup.vertices)
    verts, tris = _upload(index_vertices, soup.faces, device)
    nx, ny, nz = spec.shape
    state = wp.zeros(spec.count, dtype=wp.uint8, device=device)
    boundary = wp.zeros(spec.count, dtype=wp.uint8, device=device)
    interior = wp.empty(spec.count, dtype=wp.uint8, device=device)
    counters = wp.zeros(3, dtype=wp.int32, device=device)
    stages.done("upload")

    for axis in range(3):
        offsets, counts, depth, delta, nc = _crossings(verts, tris, spec, axis, device)
        stages.done("crossings")
        dims = dict(axis=axis, nc=nc, nk=spec.shape[axis], ny=ny, nz=nz)
        if method == "conservative":
            wp.launch(column_kernels.classify_by_winding, dim=counts.shape[0], device=device,
                      inputs=[offsets, counts, depth, delta, *dims.values()], outputs=[state])
        else:
            wp.launch(column_kernels.classify_by_depth_maps, dim=counts.shape[0], device=device,
                      inputs=[offsets, counts, depth, *dims.values()], outputs=[state, boundary])
        stages.done("classify")

    if method == "conservative":
        touches_closed = wp.zeros(spec.count, dtype=wp.uint8, device=device)
        _mark_surface(verts, tris, spec, device, touches_open=boundary, touches_closed=touches_closed)
        stages.done("surface")
        touches_open = boundary
        boundary = wp.empty_like(state)
        wp.launch(combine_kernels.combine_conservative, dim=spec.count, device=device,
                  inputs=[state, touches_open, touches_closed], outputs=[counters, boundary, interior])
    else:
        wp.launch(combine_kernels.combine_depth_maps, dim=spec.count, device=device,
                  inputs=[state, boundary], outputs=[interior])
    stages.done("combine")
    wp.launch(combine_kernels.count_shell_gaps, dim=spec.count, device=device, inputs=[boundary, interior, nx, ny, nz],
              outputs=[counters])
    stages.done("check")

    nbytes = (nz + 7) // 8
    packed = {}
    for name, plane in (("boundary", boundary), ("interior", interior)):
        out = wp.empty(nx * ny * nbytes, dtype=wp.uint8, device=device)
        wp.launch(combine_kernels.pack_along_z, dim=out.shape[0], device=device, inputs=[plane, nz, nbytes], outputs=[out])
        packed[name] = out
    stages.done("pack")
    packed = {name: arr.numpy().tobytes() for name, arr in packed.items()}
    undecided, disagree, gaps = (int(v) for v in counters.numpy())
    stages.done("download")
    counts = {name + "_voxels": _popcount(raw) for name, raw in packed.items()}
    counts["solid_voxels"] = counts["boundary_voxels"] + counts.pop("interior_voxels")
    counts["undecided_voxels"] = undecided
    counts["axis_disagreement_voxels"] = disagree
    counts["shell_gap_voxels"] = gaps
    return Voxelization(spec, packed, counts, stages.times)


def _popcount(raw: bytes) -> int:
    return int(np.bitwise_count(np.frombuffer(raw, dtype=np.uint8)).sum(dtype=np.int64))
