"""The scene's static objects as surfaces a viewer can draw beside the fluid: the meshes as placed (scale, rotate,
translate: what the user wrote), and the voxel boundary the run really felt (the faces of solid voxels that
touch free ones).

A run stores its placed meshes in its trajectory file (/obstacles/<name>/vertices, triangles: writer.py), so its
XDMF sidecar can show them in ParaView with no file beside it, and `simulate export --obstacles` writes them as
mesh files (meshfile.py), from the run file, or from the scene's mesh files for a run made before they were
stored.
"""

from __future__ import annotations

import numpy as np

from foundation.errors import GeometryError, InputFileError, OptionError, RunFileError, SceneError
from foundation.files import write_atomic
from voxelizer import geometry
from voxelizer import scene as voxelizer_scene

from . import meshfile
from .runfile import Run, find_voxel_file, open_run

GROUP = "obstacles"


def geometry_scene(raw: dict, path) -> voxelizer_scene.Scene:
    """The geometry of a run's stored scene (parsed TOML), its mesh paths relative to `path`."""
    return voxelizer_scene.Scene(text="", **voxelizer_scene.geometry_from_dict(raw, path))


def placed_meshes(scene: voxelizer_scene.Scene) -> dict:
    """{object name: (vertices (V, 3) float32 [m], triangles (T, 3) int32)} of the scene's objects, placed."""
    meshes = {}
    for obj in scene.objects:
        mesh = geometry.read_mesh(obj.mesh)
        mesh.apply_transform(np.asarray(obj.transform, dtype=np.float64))
        meshes[obj.name] = (np.asarray(mesh.vertices, np.float32), np.asarray(mesh.faces, np.int32))
    return meshes


def voxel_surface(grid) -> tuple[np.ndarray, np.ndarray]:
    """(vertices [m], triangles) of the solid voxels' faces that touch a free voxel, two triangles a face, wound
    so that their normals point into the free space. Faces on the grid's outer bounds are left out: beyond them
    lies no fluid (the domain's walls)."""
    solid = np.asarray(grid.solid(), bool)
    quads = []
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        for side in (-1, 1):
            neighbour = np.roll(solid, -side, axis=axis)
            edge = [slice(None)] * 3
            edge[axis] = -1 if side == 1 else 0  # np.roll wrapped these: no neighbour inside the grid
            exposed = solid & ~neighbour
            exposed[tuple(edge)] = False
            cells = np.argwhere(exposed)
            if not len(cells):
                continue
            base = cells.astype(np.int64)
            base[:, axis] += side == 1  # the face's plane: the voxel's low or high side along `axis`
            du, dv = np.eye(3, dtype=np.int64)[u], np.eye(3, dtype=np.int64)[v]
            four = np.stack([base, base + du, base + du + dv, base + dv], axis=1)  # counter-clockwise about +axis
            if side == -1:
                four = four[:, ::-1]
            quads.append(four)
    if not quads:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32)
    quads = np.concatenate(quads)  # (Q, 4, 3) corner indices on the voxel lattice
    unique, index = np.unique(quads.reshape(-1, 3), axis=0, return_inverse=True)
    index = index.reshape(-1, 4)
    triangles = np.concatenate([index[:, [0, 1, 2]], index[:, [0, 2, 3]]]).astype(np.int32)
    vertices = np.asarray(grid.origin, np.float64) + unique * grid.voxel_size
    return vertices.astype(np.float32), triangles


def run_obstacles(run: Run) -> dict:
    """The run's placed meshes: from its file, else from its scene's mesh files. Raises RunFileError where
    neither holds them."""
    import h5py

    with h5py.File(run.path, "r", locking=False) as f:
        if GROUP in f:
            return {name: (f[GROUP][name]["vertices"][:], f[GROUP][name]["triangles"][:]) for name in f[GROUP]}
    raw = run.scene()
    if not raw:
        raise RunFileError(f"{run.path}: the run stores neither its obstacles nor its scene; --voxels draws the "
                           "voxel boundary instead")
    try:
        # the geometry alone: a stored scene the simulator's sections now refuse still has its meshes
        return placed_meshes(geometry_scene(raw, run.attributes.get("scene_path", run.path)))
    except (SceneError, InputFileError, GeometryError) as exc:  # a mesh file moved or changed since the run
        raise RunFileError(f"{run.path}: made before runs stored their obstacles, and its scene's meshes are not "
                           f"where they were ({exc}); --voxels draws the voxel boundary instead") from None


def export_obstacles(path, folder, *, meshes=True, voxels=False, fmt="ply", cache_directory=None) -> dict:
    """Write the run's obstacles into `folder`: <run stem>_<object>.<fmt> per placed mesh, and with voxels
    <run stem>_voxels.<fmt>, the voxel boundary. Raises InputFileError, RunFileError, OptionError."""
    if fmt not in meshfile.FORMATS:
        raise OptionError(f"format {fmt!r}: expected one of {', '.join(meshfile.FORMATS)}")
    run = open_run(path)
    surfaces = dict(run_obstacles(run)) if meshes else {}
    if voxels:
        grid, _, note = find_voxel_file(run, cache_directory)
        if grid is None:
            raise InputFileError(f"{run.path}: --voxels needs the run's voxel file: {note}")
        surfaces["voxels"] = voxel_surface(grid)
    if not surfaces:
        raise OptionError(f"{run.path}: the scene has no [[object]]; there is nothing to export but the domain "
                          "(--voxels draws the voxel boundary)")
    encode, files = meshfile.ENCODERS[fmt], []
    for name, (vertices, triangles) in surfaces.items():
        target = folder / f"{run.path.stem}_{name}.{fmt}"
        write_atomic(target, encode(vertices, triangles, {}, f"voxsph {run.name} obstacle {name}"))
        files.append({"name": name, "file": str(target), "vertices": len(vertices), "triangles": len(triangles)})
    return {"run": str(path), "format": fmt, "obstacles": files}
