"""voxsph's voxelizer: meshes and scenes to compressed 1-bit boundary files (.vox).

Contract relied on outside the package: `load(path) -> VoxelGrid` (`.shape`, `.origin`, `.voxel_size`,
`.boundary`, `.solid()`), `save(grid, path)`.
"""

__version__ = "0.1.0"

from .fileformat import load, save  # noqa: E402
from .grid import GridSpec, VoxelGrid  # noqa: E402

__all__ = ["GridSpec", "VoxelGrid", "load", "save", "__version__"]
