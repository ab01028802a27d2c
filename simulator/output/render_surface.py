"""`simulate render --surface`: the fluid's reconstructed surface (surface.py) and the scene's objects as shaded
triangles, instead of particles.

Matplotlib has no depth buffer, so the triangles are drawn far to near (the painter's algorithm, by each
triangle's centre) with Lambert shading from a light above the viewer's left shoulder, lit on both sides (an
obstacle's mesh may be open or wound either way). Meshes are first thinned by vertex clustering to a cell of
about two pixels: finer detail cannot show, and matplotlib's cost grows with the triangles it is given.
"""

from __future__ import annotations

import numpy as np

from foundation.errors import RunFileError

from .obstacles import run_obstacles, voxel_surface
from .surface import reconstruct, surface_params

OBSTACLE_RGB = np.array([0.72, 0.70, 0.66])
AMBIENT = 0.35  # the share of a colour a face keeps when turned away from the light
PIXELS_PER_CELL = 2.0


def cluster(vertices: np.ndarray, triangles: np.ndarray, cell: float, values=None):
    """Vertex clustering: vertices merged per cubic cell of edge `cell` (at their mean), triangles that collapse
    dropped. Returns (vertices, triangles, values averaged the same way or None)."""
    if len(triangles) == 0:
        return vertices, triangles, values
    keys = np.floor(np.asarray(vertices, np.float64) / cell).astype(np.int64)
    _, cluster_of, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    cluster_of = cluster_of.reshape(-1)

    def mean(data):
        data = np.asarray(data, np.float64)
        total = np.zeros((len(counts), *data.shape[1:]))
        np.add.at(total, cluster_of, data)
        return total / counts.reshape(-1, *([1] * (data.ndim - 1)))

    merged = cluster_of[triangles]
    keep = (merged[:, 0] != merged[:, 1]) & (merged[:, 1] != merged[:, 2]) & (merged[:, 0] != merged[:, 2])
    return mean(vertices), merged[keep], None if values is None else mean(values)


def shade(corners: np.ndarray, rgb: np.ndarray, light: np.ndarray) -> np.ndarray:
    """RGB (T, 3) of triangles (T, 3, 3) of colour `rgb` ((3,) or (T, 3)) lit from direction `light`."""
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    lit = np.abs(normals @ light)[:, None] / np.where(length > 0, length, 1.0)
    return np.clip(np.asarray(rgb) * (AMBIENT + (1 - AMBIENT) * lit), 0.0, 1.0)


class SurfaceLayer:
    """What --surface draws for each frame: the obstacles (thinned and shaded once) and the fluid's surface."""

    def __init__(self, run, camera, grid, pixel: float):
        self.run, self.camera = run, camera
        self.cell = PIXELS_PER_CELL * pixel
        self.params = surface_params(run)
        self.light = camera.toward_viewer + 0.6 * camera.up - 0.4 * camera.right
        self.light /= np.linalg.norm(self.light)
        try:
            meshes, self.note = run_obstacles(run), "surface: splashsurf; objects: the scene's meshes"
        except RunFileError:
            meshes = {"voxels": voxel_surface(grid)} if grid is not None else {}
            self.note = "surface: splashsurf; objects: " + ("the voxel boundary" if grid is not None else "none found")
        pieces = [cluster(np.asarray(v, np.float64), np.asarray(t, np.int64), self.cell)[:2] for v, t in meshes.values()]
        corners = np.concatenate([v[t] for v, t in pieces]) if pieces else np.zeros((0, 3, 3))
        self.obstacles = corners, shade(corners, OBSTACLE_RGB, self.light)
        self.triangles = 0

    def polygons(self, frame: dict, values: np.ndarray, mappable):
        """(screen polygons (T, 3, 2), RGB (T, 3)) of the frame's surface and the obstacles, far to near;
        `values` colour the fluid (per particle, interpolated onto the surface as the speed is)."""
        vertices, triangles, fields = reconstruct(frame["position"], frame["velocity"], self.params,
                                                  self.run.rest_density(), values=values)
        vertices, triangles, colour = cluster(vertices, triangles, self.cell, fields.get("values"))
        corners = vertices[triangles]
        fluid_rgb = mappable.to_rgba(colour[triangles].mean(axis=1))[:, :3] if len(triangles) else np.zeros((0, 3))
        corners = np.concatenate([self.obstacles[0], corners])
        rgb = np.concatenate([self.obstacles[1], shade(corners[len(self.obstacles[0]):], fluid_rgb, self.light)])
        screen, depth = self.camera.project(corners.reshape(-1, 3))
        order = np.argsort(depth.reshape(-1, 3).mean(axis=1), kind="stable")
        self.triangles = len(order)
        return screen.reshape(-1, 3, 2)[order], rgb[order]
