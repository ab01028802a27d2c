"""`simulate surface`: the fluid's surface per frame, reconstructed from the particles by splashsurf (through
its Python bindings, `pysplashsurf`: an SPH colour field on a sparse marching-cubes grid, then weighted
Laplacian smoothing and normals), written as triangle meshes (meshfile.py).

The parameters come from the run: particle radius = spacing / 2, and splashsurf's smoothing length (half its
kernel's compact support) = h / 2, so its colour field sees the neighbours the run's own kernels saw. The
marching-cubes cell is half a particle radius and the post-processing is what splashsurf's README recommends
(mesh cleanup, 25 weighted smoothing iterations, 10 on the normals); every one of these can be overridden.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from foundation.errors import OptionError, RunFileError
from foundation.files import write_atomic

from . import meshfile
from .export import output_paths
from .runfile import Run, live_rows, open_run, select_frames

ISO_THRESHOLD = 0.6  # splashsurf's default level of the colour field (1 inside, 0 outside)
CELL_PER_RADIUS = 0.5  # splashsurf's recommended cube size, in particle radii
SMOOTHING_ITERATIONS = 25  # splashsurf's recommended weighted Laplacian smoothing
NORMAL_SMOOTHING_ITERATIONS = 10


@dataclasses.dataclass(frozen=True)
class SurfaceParams:
    """particle_radius, kernel_radius (the colour field's support), cell_size [m]; iso: the colour field's level;
    smoothing: mesh smoothing iterations (0: the raw marching cubes)."""

    particle_radius: float
    kernel_radius: float
    cell_size: float
    iso: float = ISO_THRESHOLD
    smoothing: int = SMOOTHING_ITERATIONS


def surface_params(run: Run, particle_radius=None, kernel_radius=None, cell_size=None, iso=None,
                   smoothing=None) -> SurfaceParams:
    """The run's parameters, each overridable. Raises OptionError for values splashsurf cannot use."""
    params = run.attributes.get("parameters", {})
    if not (isinstance(params, dict) and params.get("spacing") and params.get("h")):
        raise RunFileError(f"{run.path}: the run stores no particle spacing (/parameters); give --particle-radius "
                           "and --kernel-radius")
    radius = particle_radius or 0.5 * float(params["spacing"])
    support = kernel_radius or float(params["h"])
    cell = cell_size or CELL_PER_RADIUS * radius
    for name, value in (("--particle-radius", radius), ("--kernel-radius", support), ("--cell-size", cell)):
        if not (np.isfinite(value) and value > 0):
            raise OptionError(f"{name} {value}: a length > 0 [m] is needed")
    if support <= radius:
        raise OptionError(f"--kernel-radius {support:g} m: must exceed the particle radius ({radius:g} m), else no "
                          "particle sees a neighbour and every particle is a sphere of its own")
    if cell > support:
        raise OptionError(f"--cell-size {cell:g} m: must not exceed the kernel radius ({support:g} m); the "
                          f"default is {CELL_PER_RADIUS:g} particle radius ({CELL_PER_RADIUS * radius:g} m)")
    iso = ISO_THRESHOLD if iso is None else iso
    if not 0 < iso < 1:
        raise OptionError(f"--iso {iso}: the colour field's level must lie between 0 and 1 (default {ISO_THRESHOLD})")
    smoothing = SMOOTHING_ITERATIONS if smoothing is None else smoothing
    if smoothing < 0:
        raise OptionError(f"--smoothing {smoothing}: iterations must be 0 or more")
    return SurfaceParams(radius, support, cell, iso, int(smoothing))


def reconstruct(positions: np.ndarray, velocities: np.ndarray, p: SurfaceParams, rest_density: float, values=None):
    """(vertices (V, 3), triangles (T, 3), {"normals": (V, 3), "speed": (V,)}) of the surface of `positions`;
    values: (N,) more per-particle numbers to interpolate onto it (fields["values"]). Particles with non-finite
    positions (a diverged run) are left out."""
    import pysplashsurf  # imported here: the other commands do not need it loaded

    keep = live_rows(positions)
    points = np.ascontiguousarray(positions[keep], np.float64)
    if len(points) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64), {}
    interpolated = {"speed": np.ascontiguousarray(np.linalg.norm(velocities[keep], axis=1), np.float64)}
    if values is not None:
        interpolated["values"] = np.ascontiguousarray(np.nan_to_num(np.asarray(values)[keep]), np.float64)
    mesh, _ = pysplashsurf.reconstruction_pipeline(
        points, attributes_to_interpolate=interpolated, particle_radius=p.particle_radius,
        rest_density=rest_density, smoothing_length=0.5 * p.kernel_radius / p.particle_radius,
        cube_size=p.cell_size / p.particle_radius, iso_surface_threshold=p.iso, subdomain_grid=True,
        mesh_cleanup=True, mesh_smoothing_weights=p.smoothing > 0, mesh_smoothing_iters=p.smoothing or None,
        compute_normals=True, normals_smoothing_iters=NORMAL_SMOOTHING_ITERATIONS if p.smoothing else None)
    vertices = np.asarray(mesh.mesh.vertices, np.float64).reshape(-1, 3)
    triangles = np.asarray(mesh.mesh.triangles, np.int64).reshape(-1, 3)
    attributes = mesh.point_attributes
    fields = {"normals": np.asarray(attributes["normals"]).reshape(-1, 3)} if len(vertices) else {}
    for name in interpolated:
        if len(vertices) and name in attributes:
            fields[name] = np.asarray(attributes[name]).reshape(-1)
    return vertices, triangles, fields


def surface(path, output, *, frame=None, frames=None, fmt=None, on_frame=None, **overrides) -> dict:
    """Write the surface of frames of the run at `path` (all unless --frame/--frames), one mesh file per frame.
    overrides: surface_params' keywords. on_frame(index, done, total): after each file.

    Each file is written under a temporary name and renamed; an error or Ctrl-C removes the files this call
    wrote, so no half series is taken for whole. Raises InputFileError, RunFileError, OptionError."""
    started = time.perf_counter()
    if fmt is not None and fmt not in meshfile.FORMATS:
        raise OptionError(f"format {fmt!r}: expected one of {', '.join(meshfile.FORMATS)}")
    run = open_run(path)
    p = surface_params(run, **overrides)
    indices = select_frames(frame, frames, run.frames, default="all")
    paths, fmt = output_paths(output, run.path, indices, fmt, meshfile.FORMATS)
    encode = meshfile.ENCODERS[fmt]
    rows, done = [], []
    try:
        for count, (index, target) in enumerate(zip(indices, paths), 1):
            data = run.frame(index, fields=("position", "velocity"))
            frame_started = time.perf_counter()
            vertices, triangles, fields = reconstruct(data["position"], data["velocity"], p, run.rest_density())
            seconds = time.perf_counter() - frame_started
            write_atomic(target, encode(vertices, triangles, fields,
                                        f"voxsph {run.name} frame {index} t = {run.times[index]:.6g} s surface"))
            done.append(target)
            rows.append({"frame": index, "time": float(run.times[index]), "file": str(target),
                         "particles": int(live_rows(data["position"]).sum()),
                         "vertices": len(vertices), "triangles": len(triangles), "seconds": round(seconds, 3)})
            if on_frame:
                on_frame(index, count, len(indices))
    except BaseException:
        for target in done:
            target.unlink(missing_ok=True)
        raise
    return {"run": str(path), "format": fmt, "particles": max(r["particles"] for r in rows),
            "parameters": dataclasses.asdict(p),
            "frames": rows, "files": [str(t) for t in paths], "wall_s": round(time.perf_counter() - started, 3)}
