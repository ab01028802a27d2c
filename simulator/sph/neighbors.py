"""Neighbour search on uniform cells (edge h / CELL_REACH): the paper's linked lists, and a counting sort by cell.

- "linked": the paper's "new neighbour linked list": each cell holds the head of a list, a particle is pushed by an
  atomic exchange of its index into the head, and the old head becomes its `next`. No sorting, no reordering.
- "sorted": a counting sort of particles by cell (count, scan, scatter); the particle state is then reordered so
  that neighbours are near each other in memory, and cells along z form one contiguous run per (x, y) pair.

Both fill the arrays once per step with fixed shapes (no allocation), so a CUDA graph can capture them.

The sorted method's cell table is dense, 4 B a cell of h/2 (in dragon_box 11 cells a particle: 45 B of its 128).
The sort holds nothing a particle of its own (`SortedCells.build`: it works in the buffers it sorts into and from).
With TWO_LEVEL (a measurement, off for runs) it is two-level instead: each (x, y) column's first slot (4 B a
column) and each cell's first slot within its column as 16 bits (2 B a cell), walked as "sorted_columns".
"""

from __future__ import annotations

import functools
import math

import numpy as np
import warp as wp

from ..config.numerics import NEIGHBORS as METHODS
from .cells import CELL_REACH, CellGrid, cell_index, cell_of, column_entry, column_first, column_stride

#: the sorted method's cell table in two levels (the module docstring), and the wall samples' with it (wall.py): off
#: for runs until a GPU measures what its extra load costs a walk (benchmarks: `with_constant.py
#: simulator.sph.neighbors.TWO_LEVEL=True`)
TWO_LEVEL = False
#: the most particles a column of cells may hold with TWO_LEVEL (16-bit offsets within a column)
COLUMN_CAPACITY = 65535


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
def count_per_cell_in_columns(x: wp.array(dtype=wp.vec3), g: CellGrid, halves: wp.array(dtype=wp.int32),
                              rank: wp.array(dtype=wp.int32), overflow: wp.array(dtype=wp.int32)):
    """count_per_cell into 16-bit counters, two a 32-bit word (entry k in word k / 2, bits 16 (k % 2) up); a
    cell's 65,536th particle wraps its counter into the next one's, so it raises the overflow flag here (the
    column's total, which scan_columns checks, no longer tells)."""
    i = wp.tid()
    k = column_entry(cell_of(x[i], g), g)
    shift = (k % 2) * 16
    r = (wp.atomic_add(halves, k // 2, 1 << shift) >> shift) & 0xFFFF
    rank[i] = r
    if r == 0xFFFF:
        overflow[0] = 1


#: threads a column in `scan_columns` (one warp: a column holds a few dozen to a few hundred cells)
SCAN_LANES = 32


@wp.kernel
def scan_columns(g: CellGrid, halves: wp.array(dtype=wp.int32), column_start: wp.array(dtype=wp.int32),
                 overflow: wp.array(dtype=wp.int32)):
    """A block of threads a column (launch_tiled): its cells' counts become each cell's first slot within the
    column (its entry past the last cell, never counted into, the column's count), which goes to column_start for
    the scan over columns. Each lane sums a run of whole words (two entries share a word, so a word is one lane's),
    the block scans the lanes' sums, and each lane rewrites its run from its share. One thread a column, looping
    over its cells, was latency-bound: 0.33-0.37 ms at 1M particles on an H100, more than the dense table's whole
    sort (benchmarks/README.md, "The two-level table"). The CPU runs one lane a block."""
    column, lane = wp.tid()
    base = column * column_stride(g)
    entries = g.dims[2] + 1
    words_per_lane = ((entries + 1) // 2 + wp.block_dim() - 1) // wp.block_dim()
    lo = wp.min(lane * words_per_lane * 2, entries)
    hi = wp.min(lo + words_per_lane * 2, entries)
    own = int(0)
    for z in range(lo, hi):
        k = base + z
        own += (halves[k // 2] >> ((k % 2) * 16)) & 0xFFFF
    running = wp.tile_extract(wp.tile_scan_exclusive(wp.tile(own)), lane)
    for z in range(lo, hi):
        k = base + z
        shift = (k % 2) * 16
        word = halves[k // 2]
        count = (word >> shift) & 0xFFFF
        halves[k // 2] = (word & ~(0xFFFF << shift)) | ((running & 0xFFFF) << shift)
        running += count
    if lane == wp.block_dim() - 1:  # its run is empty or ends the column: running is the column's count
        column_start[column] = running
        if running > wp.static(COLUMN_CAPACITY):
            overflow[0] = 1


@wp.func_native("""asm volatile("" ::: "memory"); ((int*)a.data)[i * 3] = value;""")
def store_in_own_slot(a: wp.array2d(dtype=wp.int32), i: int, value: int):
    """a[i, 0] = value, after every load above it (a compiler barrier): `a` views an array this thread has just
    read slot i of as another type, and nothing may read that slot again from memory after the store."""
    ...


@functools.cache
def reorder_kernel(two_level: bool = False):
    """Positions and velocities to their slot by cell: the cell's first slot (the dense table's `first`, or the
    two-level one's `column_first`) plus the particle's rank in it; the slot is then left in the first word of the
    particle's own (already read) position, for `scatter_by_slot`. The cell is found again rather than kept from
    the count (4 B a particle less, for a few flops)."""

    @wp.kernel(module="unique")
    def reorder_by_cell(g: CellGrid, rank: wp.array(dtype=wp.int32), first: wp.array(dtype=wp.int32),
                        second: wp.array(dtype=wp.int32), x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3),
                        x_out: wp.array(dtype=wp.vec3), v_out: wp.array(dtype=wp.vec3),
                        slot: wp.array2d(dtype=wp.int32)):
        i = wp.tid()
        xi = x[i]
        vi = v[i]
        c = cell_of(xi, g)
        if wp.static(two_level):
            dst = column_first(first, second, g, c[0], c[1], c[2]) + rank[i]
        else:
            dst = first[cell_index(c, g)] + rank[i]
        x_out[dst] = xi
        v_out[dst] = vi
        store_in_own_slot(slot, i, dst)

    return reorder_by_cell


@wp.kernel
def scatter_by_slot(slot: wp.array2d(dtype=wp.int32), rho: wp.array(dtype=float), ids: wp.array(dtype=wp.int32),
                    rho_out: wp.array(dtype=float), ids_moved: wp.array2d(dtype=wp.int32)):
    """The density (when carried: rho has entries) and the id to the slot `reorder_by_cell` left: the id into the
    first word of that slot of a spent velocity array (`take_ids` brings it home)."""
    i = wp.tid()
    dst = slot[i, 0]
    if rho.shape[0] > 0:
        rho_out[dst] = rho[i]
    ids_moved[dst, 0] = ids[i]


@wp.kernel
def take_ids(ids_moved: wp.array2d(dtype=wp.int32), ids: wp.array(dtype=wp.int32)):
    i = wp.tid()
    ids[i] = ids_moved[i, 0]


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

    def build(self, x, v, ids, x_out, v_out, rho_out, rho=None, n=None):
        """Fills the lists for the first n (default all) positions x; leaves the state where it is (returns False:
        nothing reordered)."""
        self.head.fill_(-1)
        wp.launch(push_to_cell_lists, dim=x.shape[0] if n is None else n, device=self.device, inputs=[x, self.grid],
                  outputs=[self.head, self.next])
        return False

    def arrays(self):
        return self.head, self.next

    def overflowed(self) -> bool:
        """Lists hold any number of points a cell (SortedCells.overflowed's two-level table does not)."""
        return False


class SortedCells:
    """Counting sort by cell, then the state reordered by cell. `arrays()` gives (cell_start, cell_start): cell c's
    points are cell_start[c] … cell_start[c + 1] − 1 (one entry more than cells; walks.py reads it so)."""

    name = "sorted"
    reorders = True

    def __init__(self, grid: CellGrid, n: int, device, two_level: bool = False):
        self.grid = grid
        self.two_level = two_level
        cells = grid.dims[0] * grid.dims[1] * grid.dims[2]
        if two_level:  # the module docstring; walked as "sorted_columns"
            self.name = "sorted_columns"
            columns = grid.dims[0] * grid.dims[1]
            stride = (grid.dims[2] + 2) // 2 * 2  # cells.column_stride
            self.halves = wp.empty(columns * stride // 2, dtype=wp.int32, device=device)
            self.column_start = wp.empty(columns + 1, dtype=wp.int32, device=device)
            self.overflow = wp.zeros(1, dtype=wp.int32, device=device)
        else:
            # counted into, then scanned in place: one entry more than cells, never counted into, so that the
            # exclusive scan ends with the last cell's end, n (4 B a cell less than counts apart)
            self.cell_start = wp.empty(cells + 1, dtype=wp.int32, device=device)
        self.no_density = wp.empty(0, dtype=float, device=device)  # what the reorder gets when none is carried
        self.device = device
        self._views = {}  # (array, dtype) -> its view as that type (the buffers alternate: a few arrays)

    def _view(self, a: wp.array, dtype) -> wp.array:
        key = (a.ptr, a.shape, dtype)
        if key not in self._views:
            self._views[key] = a.view(dtype)
        return self._views[key]

    def build(self, x, v, ids, x_out, v_out, rho_out, rho=None, n=None):
        """Sorts the first n (default all) of x, v (and rho, when given) by cell into x_out, v_out (rho_out), and
        ids in place (returns True: the caller swaps x_out etc. in).

        No array of its own a particle: the ranks in the cells go into rho_out (needed even when rho is not
        carried: a summation's density, recomputed after the sort, serves), each particle's slot into its own
        spent position, the ids through the spent velocities. So x and v are left holding scratch: a sort
        consumes the state it sorts, which the solver's spare buffer then is (8 B a particle less than a rank
        array and a second id array, for two more launches)."""
        n = x.shape[0] if n is None else n
        rank = self._view(rho_out, wp.int32)
        if self.two_level:
            self.halves.zero_()
            self.column_start.zero_()
            wp.launch(count_per_cell_in_columns, dim=n, device=self.device, inputs=[x, self.grid],
                      outputs=[self.halves, rank, self.overflow])
            wp.launch_tiled(scan_columns, dim=[self.grid.dims[0] * self.grid.dims[1]], device=self.device,
                            inputs=[self.grid, self.halves], outputs=[self.column_start, self.overflow],
                            block_dim=SCAN_LANES)
            wp.utils.array_scan(self.column_start, self.column_start, inclusive=False)
        else:
            self.cell_start.zero_()
            wp.launch(count_per_cell, dim=n, device=self.device, inputs=[x, self.grid],
                      outputs=[self.cell_start, rank])
            wp.utils.array_scan(self.cell_start, self.cell_start, inclusive=False)  # CUB's scan works in place
        slot, ids_moved = self._view(x, wp.int32), self._view(v, wp.int32)
        wp.launch(reorder_kernel(self.two_level), dim=n, device=self.device,
                  inputs=[self.grid, rank, *self.arrays(), x, v], outputs=[x_out, v_out, slot])
        wp.launch(scatter_by_slot, dim=n, device=self.device,
                  inputs=[slot, self.no_density if rho is None else rho, ids], outputs=[rho_out, ids_moved])
        wp.launch(take_ids, dim=n, device=self.device, inputs=[ids_moved], outputs=[ids])
        return True

    def arrays(self):
        if self.two_level:  # walks.py's "sorted_columns": the cells' 16-bit offsets, the columns' first slots
            return self.halves, self.column_start
        return self.cell_start, self.cell_start

    def overflowed(self) -> bool:
        """Whether a column held more than COLUMN_CAPACITY particles at a build since this was made (two-level
        only: its 16-bit offsets then wrapped, and that step's neighbours were wrong)."""
        return self.two_level and bool(self.overflow.numpy()[0])


def make_neighbors(method: str, grid: CellGrid, n: int, device):
    if method == "linked":
        return LinkedCells(grid, n, device)
    if method == "sorted":
        return SortedCells(grid, n, device, two_level=TWO_LEVEL)
    raise ValueError(f"unknown neighbour method {method!r}; known: {', '.join(METHODS)}")
