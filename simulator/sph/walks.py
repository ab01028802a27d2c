"""Neighbour walks, generated from a pair interaction written once.

A pair interaction is a wp.func `pair(acc, xi, j, points, c) -> acc`: `acc` is what particle i carries through its
walk (its own values and its sums, a struct or a number), `j` a neighbour candidate's index in `points` (a
`Points` struct: the fluid or the wall samples), `c` the run's constants. `stencil_walk(pair, method)` makes the
wp.func that folds the pair over every point in the cells within reach of x_i, by either neighbour method
(neighbors.py); `column_walk` over one (x, y) column of that stencil (a probe spreads its columns over threads).

- "sorted": points sorted by the fluid's cells, cell c's from start[c] to start[c + 1] (both arrays are `start`:
  the second is not read); cells along z are adjacent in memory, so a column of 2 CELL_REACH + 1 cells is one
  contiguous run of points.
- "linked": the paper's per-cell linked lists (head, next): a cell's points, one list per cell.
- "sorted_columns": "sorted" with the two-level cell table (neighbors.TWO_LEVEL, a measurement): first holds each
  cell's first point within its (x, y) column as 16 bits, second each column's first point.

Every method takes its two int32 arrays in the same places, so each pass's kernel is written once and made for
any method (`functools.cache`: once per method). The wall samples are sorted by cells of their own, of edge h
(wall.py, `WALL_REACH`): their walk is the "sorted" one with reach 1. The pair is called through wp.static, so
after code generation the loop and the pair are one function body, as when every kernel wrote its loops out.
Each kernel made so is a module of its own (`module="unique"`): in its defining module, every kernel made later would change that module's
hash, so it would be compiled again with all the others (CPU: seconds each time; CUDA: tens of seconds).
"""

from __future__ import annotations

import functools
from typing import Any

import warp as wp

from ..config.numerics import NEIGHBORS as METHODS
from .approx import sqrt_approx
from .cells import CELL_REACH, CellGrid, cell_index, cell_of, column_first, in_cells
from .fetch import int_at

#: what every generated kernel is compiled with beyond the defaults: wp.kernel's keywords (`module_options`, e.g.
#: {"fast_math": True}; `cuda_max_registers`). Empty for runs; a benchmark sets it before the first kernel is made
#: (each is made once, when first asked for), to measure what compiler options buy (step_breakdown.py).
KERNEL_SETTINGS: dict = {}
#: the wall samples' cells are h (reach 1), not h / 2: their cell table is 8× smaller (it was 4 B a fluid cell,
#: 44 B a particle in dragon_box), for 2.5× the candidates a particle at a wall tests
WALL_REACH = 1


@wp.struct
class Points:
    """What a pair reads of its neighbours: positions [m], velocities [m/s] and densities [kg/m³] (an array left
    unset is empty: the wall samples have no velocity, a density pass reads positions only)."""

    x: wp.array(dtype=wp.vec3)
    v: wp.array(dtype=wp.vec3)
    rho: wp.array(dtype=float)


@wp.func
def points_of(x: wp.array(dtype=wp.vec3)) -> Points:
    """Positions only (a density or support sum)."""
    p = Points()
    p.x = x
    return p


@wp.func
def points_of(x: wp.array(dtype=wp.vec3), rho: wp.array(dtype=float)) -> Points:  # noqa: F811  (a wp.func overload)
    """Positions and densities (the wall samples, at rest)."""
    p = Points()
    p.x = x
    p.rho = rho
    return p


@wp.func
def points_of(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3)) -> Points:  # noqa: F811
    """Positions and velocities (the density rate)."""
    p = Points()
    p.x = x
    p.v = v
    return p


@wp.func
def points_of(x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), rho: wp.array(dtype=float)) -> Points:  # noqa: F811
    """The fluid's whole state (v and ρ as the pass reads them)."""
    p = Points()
    p.x = x
    p.v = v
    p.rho = rho
    return p


#: the methods a walk can take: the user's (config.numerics.NEIGHBORS) and the sorted one's two-level table
#: (neighbors.TWO_LEVEL)
WALKED = (*METHODS, "sorted_columns")


#: the margin on the support radius squared (in cells) so that rounding never leaves out a point within h: a point a
#: little beyond it adds exactly zero to every pair sum (the kernels vanish at h)
REACH_MARGIN = 1.0001


@wp.func
def gap_in_cells(q: float, cell: int, own: int) -> float:
    """How far the points of cell `cell` lie at least from q along one axis, in cells (q: the query point in cell
    units, `own` its cell). An edge cell also holds the points beyond the grid (cell_of clamps), so only the gap on
    the side facing q counts, and a point's own cell has none."""
    if cell > own:
        return float(cell) - q
    if cell < own:
        return q - float(cell + 1)
    return 0.0


def generated_kernel(function, **settings):
    """wp.kernel for a kernel made by a factory: a module of its own (module docstring), with the kernel's own
    `settings` (wp.kernel's keywords) and KERNEL_SETTINGS over them."""
    return wp.kernel(function, module="unique", **{**settings, **KERNEL_SETTINGS})


@functools.cache
def column_walk(pair, method: str, reach: int = CELL_REACH):
    """wp.func (acc, xi, q, ci, cx, cy, points, first, second, g, c) -> acc: `pair` folded over the points of
    column (cx, cy) within reach of x_i: the cells along z that the ball of radius h around x_i meets, at most
    `reach` from its own cell ci (q: x_i in cell units; g's cells are h / reach). (first, second) are the method's
    arrays (the sorted one reads only first).

    Why clip: the full 5 × 5 × 5 stencil is 125 cells of (h/2)³ around a ball of 33.5; the corner columns miss the
    ball and the others need fewer cells along z: 84 cells on average, and every pair visited reads its
    neighbour's data whether within h or not."""
    if method not in WALKED:
        raise ValueError(f"unknown neighbour method {method!r}; known: {', '.join(METHODS)}")
    linked = method == "linked"
    columns = method == "sorted_columns"
    reach_squared = float(reach * reach) * REACH_MARGIN

    @wp.func
    def column(acc: Any, xi: wp.vec3, q: wp.vec3, ci: wp.vec3i, cx: int, cy: int, points: Any,
               first: wp.array(dtype=wp.int32), second: wp.array(dtype=wp.int32), g: CellGrid, c: Any):
        if cx >= 0 and cx < g.dims[0] and cy >= 0 and cy < g.dims[1]:
            gx = gap_in_cells(q[0], cx, ci[0])
            gy = gap_in_cells(q[1], cy, ci[1])
            left = wp.static(reach_squared) - gx * gx - gy * gy
            if left > 0.0:
                half = sqrt_approx(left)  # the ball's half-height over this column, in cells (REACH_MARGIN's 1e-4
                # covers the approximation's 1e-7)
                low = wp.max(wp.max(int(wp.floor(q[2] - half)), ci[2] - wp.static(reach)), 0)
                high = wp.min(wp.min(int(wp.floor(q[2] + half)), ci[2] + wp.static(reach)), g.dims[2] - 1)
                # a point beyond the grid (a wall sample in the pad) may reach no cell of the column: low > high
                if wp.static(linked):  # first: each cell's list head, second: each point's next in its cell
                    for z in range(low, high + 1):
                        j = int_at(first, cell_index(wp.vec3i(cx, cy, z), g))
                        while j >= 0:
                            acc = wp.static(pair)(acc, xi, j, points, c)
                            j = int_at(second, j)
                elif wp.static(columns):  # first: each cell's first point within its column (16 bits), second:
                    # each column's first point (neighbors.py, TWO_LEVEL); a column's entry past high is high's end
                    if low <= high:
                        for j in range(column_first(first, second, g, cx, cy, low),
                                       column_first(first, second, g, cx, cy, high + 1)):
                            acc = wp.static(pair)(acc, xi, j, points, c)
                else:  # first: each cell's first point, the next cell's its end; cells along z adjacent
                    if low <= high:
                        for j in range(int_at(first, cell_index(wp.vec3i(cx, cy, low), g)),
                                       int_at(first, cell_index(wp.vec3i(cx, cy, high), g) + 1)):
                            acc = wp.static(pair)(acc, xi, j, points, c)
        return acc

    return column


@functools.cache
def lane_walk(pair, method: str, reach: int = CELL_REACH, lanes: int = 1):
    """wp.func (acc, xi, points, first, second, g, c, lane) -> acc: `pair` folded over the points within h of x_i
    in the stencil's columns k (x, then y) with k % lanes == lane; `lanes` threads share a particle's walk and
    `lane_sum` adds their sums (a kernel's thread t is lane t % lanes of particle t // lanes). One lane: every
    column, in the order `stencil_walk` has always taken them.

    Why: at 65,536 particles the GPU holds twice the warps the particles fill (132 SMs × 32 resident warps
    against 2,048), and each thread walks its 84 candidates one dependent load after another. Measured (H100,
    benchmarks/README.md): two lanes take 6% off the step at 65,536 particles and cost 12% at 99,937; four
    and eight cost more everywhere (lanes.py chooses)."""
    column = column_walk(pair, method, reach)
    side = 2 * reach + 1

    @wp.func
    def walk(acc: Any, xi: wp.vec3, points: Any, first: wp.array(dtype=wp.int32), second: wp.array(dtype=wp.int32),
             g: CellGrid, c: Any, lane: int):
        q = in_cells(xi, g)
        ci = cell_of(xi, g)
        if wp.static(lanes == 1):
            for dx in range(-wp.static(reach), wp.static(reach) + 1):
                for dy in range(-wp.static(reach), wp.static(reach) + 1):
                    acc = column(acc, xi, q, ci, ci[0] + dx, ci[1] + dy, points, first, second, g, c)
        else:
            for k in range(lane, wp.static(side * side), wp.static(lanes)):
                dx = k // wp.static(side) - wp.static(reach)
                dy = k - (k // wp.static(side)) * wp.static(side) - wp.static(reach)
                acc = column(acc, xi, q, ci, ci[0] + dx, ci[1] + dy, points, first, second, g, c)
        return acc

    return walk


@functools.cache
def stencil_walk(pair, method: str, reach: int = CELL_REACH):
    """wp.func (acc, xi, points, first, second, g, c) -> acc: `pair` folded over every point within h of x_i
    (`column_walk`), column by column (x, then y, then along z), on cells of h / reach (g's): `lane_walk`'s one lane."""
    one_lane = lane_walk(pair, method, reach, 1)

    @wp.func
    def walk(acc: Any, xi: wp.vec3, points: Any, first: wp.array(dtype=wp.int32), second: wp.array(dtype=wp.int32),
             g: CellGrid, c: Any):
        return one_lane(acc, xi, points, first, second, g, c, 0)

    return walk
