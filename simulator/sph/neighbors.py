"""Neighbour search on uniform cells (edge h / CELL_REACH): the paper's linked lists, and a counting sort by cell.

- "linked": the paper's "new neighbour linked list": each cell holds the head of a list, a particle is pushed by an
  atomic exchange of its index into the head, and the old head becomes its `next`. No sorting, no reordering.
- "sorted": a counting sort of particles by cell (count, scan, scatter); the particle state is then reordered so
  that neighbours are near each other in memory, and cells along z form one contiguous run per (x, y) pair.

Both fill the arrays once per step with fixed shapes (no allocation), so a CUDA graph can capture them.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from ..config.numerics import NEIGHBORS as METHODS
from .cells import CELL_REACH, CellGrid, cell_index, cell_of


@wp.kernel
def push_to_cell_lists(x: wp.array(dtype=wp.vec3), g: CellGrid, head: wp.array(dtype=wp.int32),
                       next_in_cell: wp.array(dtype=wp.int32)):
    """The paper's insert: atomically swap this particle in as the cell's head; the old head becomes its next."""
    i = wp.tid()
    next_in_cell[i] = wp.atomic_exch(head, cell_index(cell_of(x[i], g), g), i)


@wp.kernel
def count_per_cell(x: wp.array(dtype=wp.vec3), g: CellGrid, counts: wp.array(dtype=wp.int32),
                   rank: wp.array(dtype=wp.int32)):
    i = wp.tid()
    rank[i] = wp.atomic_add(counts, cell_index(cell_of(x[i], g), g), 1)


@wp.kernel
def reorder_by_cell(g: CellGrid, rank: wp.array(dtype=wp.int32),
                    cell_start: wp.array(dtype=wp.int32), x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3),
                    ids: wp.array(dtype=wp.int32), rho: wp.array(dtype=float), x_out: wp.array(dtype=wp.vec3),
                    v_out: wp.array(dtype=wp.vec3), ids_out: wp.array(dtype=wp.int32),
                    rho_out: wp.array(dtype=float)):
    """The state to its slot by cell; `rho` too when it has entries (a carried density: the continuity's). The
    cell is found again rather than kept from `count_per_cell` (4 B a particle less, for a few flops)."""
    i = wp.tid()
    dst = cell_start[cell_index(cell_of(x[i], g), g)] + rank[i]
    x_out[dst] = x[i]
    v_out[dst] = v[i]
    ids_out[dst] = ids[i]
    if rho.shape[0] > 0:
        rho_out[dst] = rho[i]


def make_cell_grid(lower, upper, h: float, reach: int = CELL_REACH) -> CellGrid:
    """Cells of edge h / reach covering the box [lower, upper] [m]."""
    g = CellGrid()
    size = h / reach
    extent = np.asarray(upper, float) - np.asarray(lower, float)
    g.origin = wp.vec3(*np.asarray(lower, float))
    g.inv_size = 1.0 / size
    g.dims = wp.vec3i(*[max(int(math.ceil(e / size)), 1) for e in extent])
    return g


class LinkedCells:
    """Per-cell linked lists (the paper's). `arrays()` gives (head, next) for the kernels walks.py makes for "linked"."""

    name = "linked"
    reorders = False

    def __init__(self, grid: CellGrid, n: int, device):
        self.grid = grid
        cells = grid.dims[0] * grid.dims[1] * grid.dims[2]
        self.head = wp.empty(cells, dtype=wp.int32, device=device)
        self.next = wp.empty(n, dtype=wp.int32, device=device)
        self.device = device

    def build(self, x, v, ids, x_out, v_out, ids_out, rho=None, rho_out=None, n=None):
        """Fills the lists for the first n (default all) positions x; leaves the state where it is (returns False:
        nothing reordered)."""
        self.head.fill_(-1)
        wp.launch(push_to_cell_lists, dim=x.shape[0] if n is None else n, device=self.device, inputs=[x, self.grid],
                  outputs=[self.head, self.next])
        return False

    def arrays(self):
        return self.head, self.next


class SortedCells:
    """Counting sort by cell, then the state reordered by cell. `arrays()` gives (cell_start, cell_start): cell c's
    points are cell_start[c] … cell_start[c + 1] − 1 (one entry more than cells; walks.py reads it so)."""

    name = "sorted"
    reorders = True

    def __init__(self, grid: CellGrid, n: int, device):
        self.grid = grid
        cells = grid.dims[0] * grid.dims[1] * grid.dims[2]
        # counted into, then scanned in place: one entry more than cells, never counted into, so that the
        # exclusive scan ends with the last cell's end, n (4 B a cell less than counts apart)
        self.cell_start = wp.empty(cells + 1, dtype=wp.int32, device=device)
        self.rank = wp.empty(n, dtype=wp.int32, device=device)
        self.no_density = wp.empty(0, dtype=float, device=device)  # what the reorder gets when none is carried
        self.device = device

    def build(self, x, v, ids, x_out, v_out, ids_out, rho=None, rho_out=None, n=None):
        """Sorts the first n (default all) of x, v, ids (and rho, when given) by cell into the *_out arrays
        (returns True: the caller swaps them in)."""
        self.cell_start.zero_()
        n = x.shape[0] if n is None else n
        wp.launch(count_per_cell, dim=n, device=self.device, inputs=[x, self.grid],
                  outputs=[self.cell_start, self.rank])
        wp.utils.array_scan(self.cell_start, self.cell_start, inclusive=False)  # CUB's scan works in place
        none = self.no_density
        wp.launch(reorder_by_cell, dim=n, device=self.device,
                  inputs=[self.grid, self.rank, self.cell_start, x, v, ids, none if rho is None else rho],
                  outputs=[x_out, v_out, ids_out, none if rho_out is None else rho_out])
        return True

    def arrays(self):
        return self.cell_start, self.cell_start


def make_neighbors(method: str, grid: CellGrid, n: int, device):
    if method == "linked":
        return LinkedCells(grid, n, device)
    if method == "sorted":
        return SortedCells(grid, n, device)
    raise ValueError(f"unknown neighbour method {method!r}; known: {', '.join(METHODS)}")
