"""Fluid blocks to particles on a lattice at the scene's spacing; those that cannot start are removed and counted."""

from __future__ import annotations

import numpy as np

from voxelizer.grid import VoxelGrid


def lattice(lower, upper, spacing: float) -> np.ndarray:
    """Points lower + (i + ½)·s filling the box [lower, upper] [m], (N, 3) float64."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    counts = np.maximum(np.round((upper - lower) / spacing).astype(int), 0)
    axes = [lower[a] + (np.arange(counts[a]) + 0.5) * spacing for a in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def grid_lattice(lower, upper, spacing: float, grid: VoxelGrid) -> np.ndarray:
    """Points origin + ½ d + k s (d the voxel size, s the spacing, k integers) inside the box [lower, upper) [m]:
    the block's lattice aligned with the voxel grid, so that with d = s every particle starts at a voxel centre.

    Why: the wall samples sit at the centres of solid voxels, and a particle that starts off the grid's lattice
    starts nearer to some of them than a spacing. In a tank whose fluid block is not a multiple of the voxel size
    away from the grid's origin (any mesh tank), 5% of the armadillo's wall samples started over 1% denser than
    ρ0, up to 16%: their pressure blasted the still water to 4.4 m/s within 10 ms. On the grid's lattice every
    sample starts at ρ0 and the water stays still (0.12 m/s, benchmarks/README.md "Start")."""
    o, first, last = _lattice_range(lower, upper, spacing, grid)
    axes = [o[a] + np.arange(first[a], last[a] + 1) * spacing for a in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _lattice_range(lower, upper, spacing: float, grid: VoxelGrid):
    """(the lattice's point 0, the first and the last k along each axis) of `grid_lattice`."""
    o = np.asarray(grid.origin, float) + 0.5 * grid.voxel_size
    first = np.ceil((np.asarray(lower, float) - o) / spacing - 1e-9)
    last = np.ceil((np.asarray(upper, float) - o) / spacing - 1e-9) - 1
    return o, first, last


def lattice_count(lower, upper, spacing: float, grid: VoxelGrid) -> int:
    """How many points `grid_lattice` gives, without making them (a scene may ask for more than memory holds)."""
    _, first, last = _lattice_range(lower, upper, spacing, grid)
    return int(np.prod(np.maximum(last - first + 1, 0), dtype=np.float64))


def in_domain(block, grid: VoxelGrid) -> tuple[np.ndarray, np.ndarray]:
    """The part of a fluid block inside the grid, (lower, upper) [m] (empty when min ≥ max on an axis)."""
    top = grid.upper
    return np.maximum(block.lower, grid.origin), np.minimum(block.upper, top)


def where_free(points: np.ndarray, grid: VoxelGrid, solid=None) -> tuple[np.ndarray, np.ndarray]:
    """(inside the grid, inside it and in a free voxel) masks (N,) of points (N, 3) [m]. The kernels hold
    positions in float32 and find voxels as (x - origin) · (1 / d) in float64: decided here the same way, or a point
    on a voxel face could start in a voxel the kernels call solid. solid: grid.solid(), when the caller has it."""
    points = np.asarray(points, np.float32).astype(np.float64)
    idx = grid.voxel_of(points)
    inside = np.all((idx >= 0) & (idx < np.asarray(grid.shape)), axis=1)
    free = inside.copy()
    solid = grid.solid() if solid is None else solid
    free[inside] = ~solid[tuple(idx[inside].T)]
    return inside, free


def seed(blocks, spacing: float, grid: VoxelGrid):
    """Particles of all fluid blocks, on the grid's lattice (`grid_lattice`). Returns (positions (N, 3),
    velocities (N, 3), removed counts dict, the index of each particle's block (N,)).

    A particle is removed when it starts outside the grid (the domain) or in a solid voxel; a user sees how many.
    """
    positions, velocities, block_of = [], [], []
    removed = {"outside_domain": 0, "inside_solid": 0}
    solid = grid.solid()
    for index, block in enumerate(blocks):
        # only the points within the domain are made: those beyond it are counted, never allocated
        points = grid_lattice(*in_domain(block, grid), spacing, grid).astype(np.float32).astype(np.float64)
        beyond = lattice_count(block.lower, block.upper, spacing, grid) - len(points)
        inside_grid, free = where_free(points, grid, solid)
        removed["outside_domain"] += beyond + int(np.count_nonzero(~inside_grid))
        points = points[inside_grid]
        free = free[inside_grid]
        removed["inside_solid"] += int(np.count_nonzero(~free))
        positions.append(points[free])
        velocities.append(np.broadcast_to(np.asarray(block.velocity, float), (int(free.sum()), 3)))
        block_of.append(np.full(int(free.sum()), index))
    if not positions:
        return np.zeros((0, 3)), np.zeros((0, 3)), removed, np.zeros(0, int)
    return np.concatenate(positions), np.concatenate(velocities), removed, np.concatenate(block_of)


def hydrostatic_densities(positions, velocities, block_of, spacing: float, grid: VoxelGrid, gravity,
                          rest_density: float, stiffness: float) -> np.ndarray:
    """Each seeded particle's density under the still water above it: ρ0 + ρ0 |g| depth / k (p = k (ρ − ρ0) =
    ρ0 |g| depth), for the particles that rest on something; ρ0 for the rest. (N,) float64.

    Depth is from the top of the particle's block (its highest particle + s/2: a block's top is flat) down to it,
    along gravity. A particle rests when its block starts still and the run of particles below it in its lattice
    column (gaps under 1.5 s) ends on a solid voxel or the domain's wall within a spacing: water released in the
    air is in free fall, at zero pressure, and starts at ρ0.

    Why: a block that starts at ρ0 everywhere falls under gravity until its pressure holds it, and rings: the
    acoustic oscillation of a column of height H reaches ~g H / c0 (0.06 m/s in a 0.3 m tank) and needs a second
    to calm. Started at its hydrostatic density (the continuity density carries it) still water starts still."""
    x = np.asarray(positions, float)
    rho = np.full(len(x), float(rest_density))
    g = np.asarray(gravity, float)
    g_norm = float(np.linalg.norm(g))
    if g_norm == 0.0 or len(x) == 0:
        return rho
    up = -g / g_norm
    # two axes across gravity: columns are the particles sharing both lattice coordinates (the lattice's own
    # axes when gravity is along one, as in every shipped scene)
    axis = int(np.argmax(np.abs(up)))
    across = (np.eye(3)[[a for a in range(3) if a != axis]] if np.isclose(abs(up[axis]), 1.0)
              else np.linalg.svd(up[None, :])[2][1:])
    height = x @ up
    column = np.round(x @ across.T / spacing).astype(np.int64)
    solid = grid.solid()
    shape = np.asarray(grid.shape)
    still = np.linalg.norm(np.asarray(velocities, float), axis=1) == 0.0
    for block in np.unique(block_of):
        members = np.flatnonzero((block_of == block) & still)
        if len(members) == 0:
            continue
        top = height[members].max() + 0.5 * spacing
        order = members[np.lexsort((height[members], column[members, 1], column[members, 0]))]
        key = column[order]
        new_run = np.ones(len(order), bool)  # a run starts at a new column or above a gap
        new_run[1:] = np.any(key[1:] != key[:-1], axis=1) | (np.diff(height[order]) > 1.5 * spacing)
        run_id = np.cumsum(new_run) - 1
        bottoms = order[new_run]
        below = x[bottoms] - up * spacing
        idx = grid.voxel_of(below)
        outside = np.any((idx < 0) | (idx >= shape), axis=1)
        inside = np.clip(idx, 0, shape - 1)
        supported = outside | solid[inside[:, 0], inside[:, 1], inside[:, 2]]
        resting = order[supported[run_id]]
        rho[resting] = rest_density * (1.0 + g_norm * (top - height[resting]) / stiffness)
    return rho
