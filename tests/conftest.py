"""Shared helpers: voxelize in memory on the CPU, and an inside/outside reference independent of our code."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
import warp as wp

wp.config.quiet = True
if hasattr(wp, "LOG_WARNING"):
    wp.config.log_level = wp.LOG_WARNING

from voxelizer import geometry, pipeline  # noqa: E402

MESHES = Path(__file__).parent / "data" / "meshes"
ROOT_DIR = Path(__file__).parent.parent
SCENES = ROOT_DIR / "scenes"


def voxelize_file(path, method="conservative", **grid):
    """VoxelGrid of a mesh file on the CPU; grid: resolution=, voxel_size=, domain=, margin=."""
    margin = grid.pop("margin", 1)
    request = pipeline.Request((geometry.Part(Path(path)),), method, margin=margin, **grid)
    return pipeline.build_grid(request, device="cpu")


def write_mesh(tmp_path: Path, mesh: trimesh.Trimesh, name="mesh.ply") -> Path:
    path = tmp_path / name
    mesh.export(path)
    return path


def reference_inside(vertices, faces, points) -> np.ndarray:
    """Exact generalized winding number (libigl) at `points`: |w| > ½ is inside. Independent of voxelizer code."""
    import igl

    w = igl.winding_number(np.asarray(vertices, np.float64), np.asarray(faces, np.int64),
                           np.asarray(points, np.float64).reshape(-1, 3))
    return np.abs(w) > 0.5


def surface_distance(vertices, faces, points) -> np.ndarray:
    import igl

    sq, _, _ = igl.point_mesh_squared_distance(np.asarray(points, np.float64).reshape(-1, 3),
                                               np.asarray(vertices, np.float64), np.asarray(faces, np.int64))
    return np.sqrt(sq)


def leaks_from_outside(boundary: np.ndarray, inside: np.ndarray) -> int:
    """Inside voxels a 26-connected flood fill from the grid's border reaches without crossing boundary voxels."""
    from scipy import ndimage

    free = ~boundary
    labels, _ = ndimage.label(free, structure=np.ones((3, 3, 3), bool))
    border = np.zeros_like(free)
    border[[0, -1], :, :] = border[:, [0, -1], :] = border[:, :, [0, -1]] = True
    outside_labels = np.unique(labels[border & free])
    reached = np.isin(labels, outside_labels[outside_labels > 0])
    return int(np.count_nonzero(reached & inside & free))


def untouched_surface_points(grid, vertices, faces, count=200_000, seed=1) -> int:
    """Surface sample points whose voxel is not boundary (0 for a conservative shell)."""
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    points, _ = trimesh.sample.sample_surface(mesh, count, seed=seed)
    idx = np.floor((points - np.asarray(grid.origin)) / grid.voxel_size).astype(int)
    idx = np.clip(idx, 0, np.asarray(grid.shape) - 1)
    return int(np.count_nonzero(~grid.boundary[idx[:, 0], idx[:, 1], idx[:, 2]]))


@pytest.fixture(scope="session")
def cpu():
    wp.init()
    return "cpu"
