"""Wall samples on the device: listed and sorted by cell once per run, their densities each step.

The list is static (voxels do not move), so it is sorted once with the fluid's counting sort, on cells of edge h of
its own (walks.WALL_REACH); the fluid kernels then find the samples near a particle by those cell ranges,
whichever neighbour method the fluid uses.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp
from foundation.errors import ResourceError

from . import wall_kernels as wk
from . import neighbors
from .neighbors import COLUMN_CAPACITY, SortedCells, make_cell_grid
from .walks import WALL_REACH


class WallSamples:
    """Solid voxels within h of a free voxel, as boundary particles at rest at their centres. x: (B,) the centres
    [m], sorted by cell; rho: (B,) their densities [kg/m³] after `update`; grid: their cells (edge h,
    walks.WALL_REACH); first, second: their cell table there, of the fluid's kind (`method`: "sorted", cell c's
    samples from first[c] to first[c + 1], or "sorted_columns" with neighbors.TWO_LEVEL); near: (cells,) uint8, 1
    where a sample is within reach of the cell (`wall_kernels.mark_cells_near_samples`)."""

    def __init__(self, field, cells, constants, h: float, device):
        self.device = device
        self.constants = constants
        self.cells = cells
        pad = math.ceil(h * field.inv_size)
        padded = [field.dims[a] + 2 * pad for a in range(3)]
        voxels = padded[0] * padded[1] * padded[2]
        is_sample = wp.empty(voxels, dtype=wp.int32, device=device)
        slot = wp.empty(voxels, dtype=wp.int32, device=device)
        wp.launch(wk.mark_wall_samples, dim=voxels, device=device, inputs=[field, pad, h], outputs=[is_sample])
        wp.utils.array_scan(is_sample, slot, inclusive=False)
        self.count = int(slot[-1:].numpy()[0] + is_sample[-1:].numpy()[0])  # two values read back, at setup
        unsorted = wp.empty(self.count, dtype=wp.vec3, device=device)
        wp.launch(wk.gather_wall_samples, dim=voxels, device=device, inputs=[field, pad, is_sample, slot],
                  outputs=[unsorted])
        # cells of their own, of edge h (walks.WALL_REACH), over the fluid's grid's box
        lower = np.array(cells.origin, float)
        self.grid = make_cell_grid(lower, lower + np.array(cells.dims, float) / cells.inv_size, h, WALL_REACH)
        # the fluid's kind of table (neighbors.TWO_LEVEL): dense, or a column's first slot and a cell's 16 bits
        order = SortedCells(self.grid, self.count, device, two_level=neighbors.TWO_LEVEL)
        self.method = order.name  # what the walks over them take (walks.py)
        self.x = wp.empty(self.count, dtype=wp.vec3, device=device)
        if self.count:
            # the sort carries velocities and ids along (and spends its input): samples have neither, so zeros
            # go with them
            zeros_v = wp.zeros(self.count, dtype=wp.vec3, device=device)
            zeros_i = wp.zeros(self.count, dtype=wp.int32, device=device)
            order.build(unsorted, zeros_v, zeros_i, self.x, wp.empty_like(zeros_v),
                        wp.empty(self.count, dtype=float, device=device))
            if order.overflowed():
                raise ResourceError(f"a column of the wall samples' cells holds more than {COLUMN_CAPACITY:,} samples "
                                    "(the two-level cell table's 16-bit offsets): voxelize the scene coarser")
        else:
            for table in order.arrays():
                table.zero_()
        # cell c's samples from first[c] to first[c + 1] (dense: both are one array), or by cells.column_first
        self.first, self.second = order.arrays()
        # 1 B a cell of h: whether any sample is within reach of it, so that a particle far from every wall skips
        # the walk over them (the same sums: none would be added)
        cells_h = self.grid.dims[0] * self.grid.dims[1] * self.grid.dims[2]
        self.near = wp.empty(cells_h, dtype=wp.uint8, device=device)
        wp.launch(wk.mark_cells_near_samples, dim=cells_h, device=device,
                  inputs=[self.first, self.second, self.grid, int(order.two_level)], outputs=[self.near])
        self.rho_static = wp.empty(self.count, dtype=float, device=device)
        wp.launch(wk.compute_wall_static_density, dim=self.count, device=device, inputs=[self.x, field, constants],
                  outputs=[self.rho_static])
        self.rho = wp.clone(self.rho_static)

    def ranges(self):
        """(x, first, second, grid): what the fluid's density kernels take."""
        return self.x, self.first, self.second, self.grid

    def with_density(self):
        """(x, rho, first, second, grid, near): what the fluid's acceleration kernel takes."""
        return self.x, self.rho, self.first, self.second, self.grid, self.near

    def update(self, fluid_x, neighbors, lanes: int = 1):
        """ρ_b of every sample for the fluid at fluid_x, found through `neighbors` (its lists are current);
        `lanes` threads a sample (lanes.py: the step's, chosen from the fluid's count)."""
        kernel = wk.wall_density_kernel(neighbors.name, lanes)
        wp.launch(kernel, dim=self.count * lanes, device=self.device,
                  inputs=[self.x, self.rho_static, fluid_x, *neighbors.arrays(), self.cells, self.constants],
                  outputs=[self.rho])
