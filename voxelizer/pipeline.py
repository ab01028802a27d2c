"""One call from inputs to a cached .vox file: key, cache lookup, geometry, device voxelization, file.

The key hashes everything that determines the result, so the same inputs never voxelize twice and any change
(a mesh byte, a transform, the grid, the method, the format) gives a new key.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import time
import warnings
from pathlib import Path
from typing import Callable

import numpy as np
import trimesh
import warp as wp

from foundation import __version__
from foundation.errors import InputFileError, SceneError, VoxFileError
from foundation.files import write_atomic

from . import cache, fileformat, geometry, labelling, methods
from .grid import DEFAULT_MARGIN_VOXELS, GridSpec, VoxelGrid, fit_grid
from .scene import Scene

DEFAULT_RESOLUTION = 128


@dataclasses.dataclass(frozen=True)
class Request:
    """What to voxelize and on which grid.

    parts: the static objects. method: a name in methods.METHODS.
    resolution: voxels along the longest side, or voxel_size [m]; one of the two.
    domain: (lower, upper) [m] the grid must cover exactly (a scene's walls), or None to fit the parts.
    include: more boxes (lower, upper) [m] the grid must cover, e.g. the fluid blocks.
    """

    parts: tuple
    method: str = "conservative"
    resolution: int | None = None
    voxel_size: float | None = None
    domain: tuple | None = None
    include: tuple = ()
    margin: int = DEFAULT_MARGIN_VOXELS


def request_for_mesh(path, *, resolution=None, voxel_size=None, method="conservative") -> Request:
    if resolution is None and voxel_size is None:
        resolution = DEFAULT_RESOLUTION
    return Request((geometry.Part(Path(path)),), method, resolution, voxel_size)


def request_for_scene(scene: Scene, *, resolution=None, voxel_size=None, method="conservative") -> Request:
    """The scene's grid: its domain (or its objects and fluid with a margin) at its voxel size, unless overridden."""
    if resolution is None and voxel_size is None:
        voxel_size = scene.default_voxel_size()
    parts = tuple(geometry.Part(o.mesh, o.transform, o.fluid == "inside") for o in scene.objects)
    include = scene.grid_includes()
    return Request(parts, method, resolution, voxel_size, scene.domain, include,
                   margin=0 if scene.domain else DEFAULT_MARGIN_VOXELS)


def request_key(request: Request) -> str:
    """Content hash of everything that determines the file."""
    parts = []
    for part in request.parts:
        try:
            digest = hashlib.sha256(Path(part.path).read_bytes()).hexdigest()
        except FileNotFoundError:
            raise InputFileError(f"{part.path}: no such file") from None
        except OSError as exc:
            raise InputFileError(f"{part.path}: cannot read ({exc.strerror})") from None
        parts.append([digest, np.asarray(part.transform, dtype=np.float64).round(12).tolist(), part.fluid_inside])
    if request.method not in methods.METHODS:
        raise ValueError(f"unknown method {request.method!r}")
    content = {
        "format": fileformat.FORMAT_VERSION, "tool": __version__, "method": request.method,
        "method_version": methods.METHOD_VERSION[request.method], "resolution": request.resolution,
        "voxel_size": request.voxel_size, "domain": request.domain, "include": request.include,
        "margin": request.margin, "parts": parts,
    }
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()[:32]


@dataclasses.dataclass
class Outcome:
    """The result of `voxelize`: where the file is and what it holds."""

    path: Path
    key: str
    cache_hit: bool
    summary: dict


def _grid_for(request: Request, loaded) -> GridSpec:
    if request.domain is not None:
        lower, upper = request.domain
    else:
        boxes = [geometry.parts_bounds(loaded)] if loaded else []
        boxes += [np.array(box, dtype=np.float64) for box in request.include]
        lower, upper = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
    return fit_grid(lower, upper, voxel_size=request.voxel_size, resolution=request.resolution, margin=request.margin)


def build(request: Request, device=None, on_stage: Callable[[str], None] = lambda name: None):
    """Voxelize without touching the cache. Returns (GridSpec, header meta, planes' raw bytes, times [s]).

    The planes are fileformat.encode_packed's: boundary and interior packed along z, labels one uint8 per voxel
    (the 1-based part each solid voxel belongs to). Raises SceneError for more parts than labels can tell apart.
    """
    if len(request.parts) > fileformat.MAX_LABEL:
        raise SceneError(f"{len(request.parts)} objects: a .vox file's labels plane (uint8) tells at most "
                         f"{fileformat.MAX_LABEL} apart")
    times = {}
    start = time.perf_counter()
    on_stage("reading meshes")
    loaded = geometry.load_parts(list(request.parts))
    spec = _grid_for(request, loaded)
    times["read"] = time.perf_counter() - start
    on_stage("repairing and joining")
    start = time.perf_counter()
    pad = 2 * spec.voxel_size  # the solid around a tank reaches past the grid: no wall at the grid's edge
    container = (np.asarray(spec.origin) - pad, spec.upper + pad)
    soup = geometry.build_soup(loaded, container)
    times["repair"] = time.perf_counter() - start
    on_stage(f"voxelizing {spec.shape[0]}×{spec.shape[1]}×{spec.shape[2]} ({request.method})")
    result = methods.voxelize_soup(soup, spec, request.method, device)
    times.update(result.times)
    on_stage(f"labelling {len(loaded)} object{'s' * (len(loaded) != 1)}")
    start = time.perf_counter()
    labels, nearest = labelling.label_plane(loaded, container, spec, request.method, result, device)
    times["labels"] = time.perf_counter() - start
    device_name = wp.get_device(device).name
    meta = {
        "method": request.method, "method_version": methods.METHOD_VERSION[request.method],
        "tool_version": __version__, "warp_version": wp.__version__, "trimesh_version": trimesh.__version__,
        "device": device_name, "counts": dict(result.counts, label_nearest_voxels=nearest), "repair": soup.report,
        "label_count": len(loaded),
    }
    return spec, meta, dict(result.packed, labels=labels.tobytes()), times


def build_grid(request: Request, device=None) -> VoxelGrid:
    """Voxelize in memory, bypassing cache and files (tests, benchmarks, notebooks)."""
    spec, meta, packed, _ = build(request, device)
    planes = {name: fileformat.unpack_plane(raw, spec.shape, fileformat.ENCODINGS[name])
              for name, raw in packed.items()}
    return VoxelGrid(spec, planes["boundary"], planes["interior"], meta, planes["labels"])


def voxelize(request: Request, *, cache_directory=None, output=None, device=None, use_cache=True,
             on_stage: Callable[[str], None] = lambda name: None) -> Outcome:
    """The .vox file for `request`: from the cache when it holds a valid one, else built (and cached).

    output: also write the file there (atomically). A damaged cached file is rebuilt with a warning.
    """
    if not use_cache and output is None:
        raise ValueError("without the cache an output path is needed")
    key = request_key(request)
    directory = cache.cache_dir(cache_directory)
    target = cache.cached_path(directory, key) if use_cache else Path(output)
    start = time.perf_counter()
    with cache.build_lock(directory, key) if use_cache else contextlib.nullcontext():
        if use_cache and target.exists():
            try:
                header = fileformat.read_header(target)
                summary = _summary(header, target, key, hit=True, times={"cache_lookup": time.perf_counter() - start})
                _copy_out(target, output)
                _warn_about_gaps(summary)
                return Outcome(target, key, True, summary)
            except VoxFileError as exc:
                warnings.warn(f"cached voxel file is damaged, rebuilding it: {exc}", stacklevel=2)
        spec, meta, packed, times = build(request, device, on_stage)
        on_stage("writing")
        write_start = time.perf_counter()
        meta["scene_key"] = key
        write_atomic(target, fileformat.encode_packed(spec, meta, packed))
        times["compress_write"] = time.perf_counter() - write_start
        if use_cache:
            _copy_out(target, output)
        header = dict(meta, shape=list(spec.shape), origin=list(spec.origin), voxel_size=spec.voxel_size,
                      planes=[{"raw_bytes": len(packed[n])} for n in fileformat.PLANES])
        summary = _summary(header, target, key, hit=False, times=times)
        _warn_about_gaps(summary)
        return Outcome(target, key, False, summary)


def _warn_about_gaps(summary: dict) -> None:
    """A shell with gaps lets particles through: say so every time the file is used, never silently."""
    gaps = summary.get("shell_gap_voxels", 0)
    if gaps:
        if summary.get("method") == "paper":
            hint = "; --method conservative closes them"
        else:  # the conservative shell is closed around a closed surface: an open or self-crossing mesh is left
            hint = ("; the mesh is likely open (`voxelize info FILE.vox --json` lists each part's open edges under "
                    "repair): close its holes, or give its thin parts a voxel's thickness, and voxelize again")
        warnings.warn(f"the boundary shell has gaps: {gaps:,} interior voxels touch free voxels, so particles can "
                      f"pass between material and free space there (method {summary.get('method')}){hint}",
                      stacklevel=3)


def _copy_out(source: Path, output) -> None:
    if output is not None and Path(output).resolve() != Path(source).resolve():
        write_atomic(Path(output), Path(source).read_bytes())


def _summary(header: dict, path: Path, key: str, hit: bool, times: dict) -> dict:
    counts = header.get("counts", {})
    return {
        "path": str(path), "scene_key": key, "cache_hit": hit, "method": header.get("method"),
        "shape": header["shape"], "origin": header["origin"], "voxel_size": header["voxel_size"],
        "label_count": header.get("label_count"), **counts,
        "raw_bytes": sum(p["raw_bytes"] for p in header["planes"]),
        "file_bytes": path.stat().st_size if path.exists() else None,
        "times_s": {k: round(v, 6) for k, v in times.items()},
        "repair": header.get("repair", {}),
    }
