"""A voxel grid is storage plus a transform: index space (i, j, k) apart from world space.

Voxel (i, j, k) covers [origin + (i, j, k)·d, origin + (i+1, j+1, k+1)·d); its centre is origin + (i + ½)·d.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from foundation.errors import GeometryError

#: Empty voxels kept on every side of the geometry, so each column starts and ends outside the object.
DEFAULT_MARGIN_VOXELS = 1


@dataclasses.dataclass(frozen=True)
class GridSpec:
    """Where the voxels are.

    shape: (nx, ny, nz) voxel counts.
    origin: world position of voxel (0, 0, 0)'s lower corner [m].
    voxel_size: edge length d of the cubic voxels [m].
    """

    shape: tuple[int, int, int]
    origin: tuple[float, float, float]
    voxel_size: float

    @property
    def count(self) -> int:
        return self.shape[0] * self.shape[1] * self.shape[2]

    @property
    def upper(self) -> np.ndarray:
        """World position of the grid's upper corner (3,) [m]: origin + shape · voxel_size."""
        return np.asarray(self.origin) + np.asarray(self.shape) * self.voxel_size

    def voxel_of(self, points: np.ndarray) -> np.ndarray:
        """The voxel (i, j, k) (N, 3) int64 holding each world point (N, 3) [m], found as the simulator's kernels
        find it, ⌊(x − origin) · (1 / d)⌋ in float64 (outside the grid: indices below 0 or ≥ shape)."""
        return np.floor((np.asarray(points, np.float64) - np.asarray(self.origin)) * (1.0 / self.voxel_size)).astype(np.int64)

    def to_index_space(self, points: np.ndarray) -> np.ndarray:
        """World points (N, 3) [m] to continuous voxel coordinates (N, 3), float64; voxel i spans [i, i+1)."""
        return (np.asarray(points, dtype=np.float64) - np.asarray(self.origin)) / self.voxel_size

    def centres(self) -> np.ndarray:
        """World positions of all voxel centres, shape (nx, ny, nz, 3) [m]."""
        axes = [self.origin[a] + (np.arange(self.shape[a]) + 0.5) * self.voxel_size for a in range(3)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


#: the most voxels a float32 coordinate can tell apart across its magnitude (2²³: its mantissa, with a bit in hand)
FLOAT32_STEPS = 2**22


def fit_grid(lower, upper, *, voxel_size: float | None = None, resolution: int | None = None,
             margin: int = DEFAULT_MARGIN_VOXELS) -> GridSpec:
    """The grid that covers the box [lower, upper] with `margin` empty voxels around it, centred on the box.

    Give exactly one of `voxel_size` [m] or `resolution` (voxels along the longest side, margins included).
    """
    lower = np.asarray(lower, dtype=np.float64)
    upper = np.asarray(upper, dtype=np.float64)
    extent = upper - lower
    if not np.all(np.isfinite(extent)) or extent.max() <= 0.0:
        raise GeometryError(f"the geometry's bounding box has no extent ({extent.tolist()})")
    if (voxel_size is None) == (resolution is None):
        raise ValueError("give exactly one of voxel_size or resolution")
    if resolution is not None:
        if resolution < 2 * margin + 1:
            raise GeometryError(f"resolution {resolution} is too small: at least {2 * margin + 1} voxels are needed")
        voxel_size = float(extent.max()) / (resolution - 2 * margin)
    if not (voxel_size > 0.0 and math.isfinite(voxel_size)):
        raise GeometryError(f"voxel size must be a positive finite number, not {voxel_size}")
    # the box first (the grid only grows it): an absurd one must not overflow an integer on the way
    check_resolvable(float(np.max(np.abs(np.concatenate([lower, upper])))), voxel_size)
    # ceil with a relative tolerance: an extent of exactly n voxels must not become n + 1 through rounding; the
    # check above bounds the count (< 2²³ a side), so no integer overflows here (1e19 voxels a side did)
    cells = np.ceil(extent / voxel_size - 1e-9).astype(np.int64)
    shape = np.maximum(cells, 1) + 2 * margin
    if resolution is not None:
        shape[int(np.argmax(extent))] = resolution
    centre = 0.5 * (lower + upper)
    origin = centre - 0.5 * shape * voxel_size
    spec = GridSpec(tuple(int(n) for n in shape), tuple(float(o) for o in origin), float(voxel_size))
    check_resolvable(grid_reach(spec.origin, spec.shape, spec.voxel_size), voxel_size)  # as a .vox header is checked
    return spec


def grid_reach(origin, shape, voxel_size: float) -> float:
    """The largest |coordinate| of a grid's corners [m]."""
    return max(max(abs(o), abs(o + n * voxel_size)) for o, n in zip(origin, shape))


def check_resolvable(reach: float, voxel_size: float) -> None:
    """GeometryError when coordinates up to `reach` cannot tell voxels of `voxel_size` apart in float32."""
    if reach / voxel_size > FLOAT32_STEPS:
        raise GeometryError(f"coordinates up to {reach:.3g} cannot be resolved to voxels of {voxel_size:.3g}: the kernels "
                            f"hold positions in float32 (about 1 part in {FLOAT32_STEPS:,.0f}); move the geometry "
                            f"near the origin or use a voxel size of at least {reach / FLOAT32_STEPS:.3g}")


def pack_along_z(plane: np.ndarray) -> np.ndarray:
    """bool (nx, ny, nz) -> uint8 (nx, ny, ceil(nz/8)): bits along z, LSB first, the last byte padded with zeros
    (the .vox file's bitplanes and the simulator's voxel field)."""
    return np.packbits(plane.astype(bool, copy=False), axis=2, bitorder="little")


@dataclasses.dataclass(frozen=True)
class VoxelGrid:
    """A voxelized scene: two bitplanes on one grid, which object each solid voxel belongs to, and what made it.

    boundary: bool (nx, ny, nz), voxels the surface passes through (the paper's boundary texture).
    interior: bool (nx, ny, nz), voxels inside material and not boundary; the boundary alone cannot tell
        a sealed cavity or a closed tank's inside from solid material.
    meta: the header of the file (scene key, method, versions, counts, label_count); informative only.
    labels: uint8 (nx, ny, nz): k (1-based) where a solid voxel belongs to the k-th part of the request (a scene's
        k-th [[object]]), 0 for free voxels and solid ones attributed to no object; None when unknown (a grid read
        from a format-1 file). Raises ValueError on a wrong shape or dtype.
    """

    spec: GridSpec
    boundary: np.ndarray
    interior: np.ndarray
    meta: dict = dataclasses.field(default_factory=dict)
    labels: np.ndarray | None = None
    #: the bitplanes as a file stores them ({"boundary", "interior"}: bytes packed along z), when read from one
    packed: dict | None = dataclasses.field(default=None, repr=False, compare=False)

    def __post_init__(self):
        # The label plane is stored byte for byte: a wrong dtype would silently wrap or mis-size the file.
        if self.labels is not None and (self.labels.shape != tuple(self.spec.shape) or self.labels.dtype != np.uint8):
            raise ValueError(f"labels must be uint8 of shape {tuple(self.spec.shape)}, "
                             f"not {self.labels.dtype} {self.labels.shape}")

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.spec.shape

    @property
    def origin(self) -> tuple[float, float, float]:
        return self.spec.origin

    @property
    def voxel_size(self) -> float:
        return self.spec.voxel_size

    @property
    def upper(self) -> np.ndarray:
        return self.spec.upper

    def voxel_of(self, points: np.ndarray) -> np.ndarray:
        return self.spec.voxel_of(points)

    def solid(self) -> np.ndarray:
        """Voxels no fluid may enter: interior ∪ boundary, bool (nx, ny, nz)."""
        return self.boundary | self.interior

    def solid_packed(self) -> np.ndarray:
        """The solid plane packed along z, LSB first (uint8, nx·ny·ceil(nz/8): what the simulator's kernels read):
        the file's two packed planes OR-ed, without unpacking them; packed from `solid()` for a grid not read from
        a file. (Both planes pad their last byte with zeros, so the two agree bit for bit.)"""
        if self.packed is not None:
            return np.bitwise_or(np.frombuffer(self.packed["boundary"], np.uint8),
                                 np.frombuffer(self.packed["interior"], np.uint8))
        return pack_along_z(self.solid()).reshape(-1)

    def summary(self) -> dict:
        return {
            "shape": list(self.shape),
            "origin": list(self.origin),
            "voxel_size": self.voxel_size,
            "boundary_voxels": int(np.count_nonzero(self.boundary)),
            "solid_voxels": int(np.count_nonzero(self.solid())),
        }
