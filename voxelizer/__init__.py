"""voxsph's voxelizer: meshes and scenes to compressed 1-bit boundary files (.vox).

Contract relied on outside the package: `load(path) -> VoxelGrid` (`.shape`, `.origin`, `.voxel_size`,
`.boundary`, `.solid()`, `.labels`: uint8 object per solid voxel, None from a format-1 file), `save(grid, path)`.
"""

from .fileformat import load, save  # noqa: E402
from .grid import GridSpec, VoxelGrid  # noqa: E402

__all__ = ["GridSpec", "VoxelGrid", "load", "save"]
