"""The uniform cells neighbour search runs on (edge h / CELL_REACH), as the kernels see them."""

import warp as wp

from .fetch import half_at, int_at

#: cells per support radius h: cells of h/2 and a 5 × 5 × 5 stencil test 2.2× fewer candidate pairs than cells
#: of h and 3 × 3 × 3 (15.6 h³ of space searched instead of 27 h³, for a ball of 4.2 h³)
CELL_REACH = wp.constant(2)


@wp.struct
class CellGrid:
    """Uniform cells of edge h / CELL_REACH [m] from `origin`; `dims` cells per axis."""

    origin: wp.vec3
    inv_size: float
    dims: wp.vec3i


@wp.func
def in_cells(x: wp.vec3, g: CellGrid) -> wp.vec3:
    """x in cell units from the grid's origin (cell_of's floor, the walks' distances to cells)."""
    return (x - g.origin) * g.inv_size


@wp.func
def cell_of(x: wp.vec3, g: CellGrid) -> wp.vec3i:
    q = in_cells(x, g)
    return wp.vec3i(wp.clamp(int(wp.floor(q[0])), 0, g.dims[0] - 1), wp.clamp(int(wp.floor(q[1])), 0, g.dims[1] - 1),
                    wp.clamp(int(wp.floor(q[2])), 0, g.dims[2] - 1))


@wp.func
def cell_index(c: wp.vec3i, g: CellGrid) -> int:
    return (c[0] * g.dims[1] + c[1]) * g.dims[2] + c[2]


@wp.func
def column_stride(g: CellGrid) -> int:
    """Entries a column of the two-level table holds: its cells and one more (the column's end), rounded up to an
    even count so that no two columns share a 32-bit word (the count's atomics and the scan write whole words)."""
    return (g.dims[2] + 2) // 2 * 2


@wp.func
def column_entry(c: wp.vec3i, g: CellGrid) -> int:
    return (c[0] * g.dims[1] + c[1]) * column_stride(g) + c[2]


@wp.func
def column_first(offsets: wp.array(dtype=wp.int32), column_start: wp.array(dtype=wp.int32), g: CellGrid, cx: int,
                 cy: int, z: int) -> int:
    """The first point of cell (cx, cy, z) in the two-level table (neighbors.TWO_LEVEL): its column's first point
    plus its 16-bit offset within the column; z = dims_z (the column's entry past its last cell) gives the
    column's end."""
    column = cx * g.dims[1] + cy
    return int_at(column_start, column) + half_at(offsets, column * column_stride(g) + z)


@wp.func
def near_samples(xi: wp.vec3, g: CellGrid, near: wp.array(dtype=wp.uint8)) -> bool:
    """Whether a walk over the wall samples from x_i (cells g of edge h) can find any: near holds a flag per cell
    (wall_kernels.mark_cells_near_samples)."""
    return near[cell_index(cell_of(xi, g), g)] != wp.uint8(0)
