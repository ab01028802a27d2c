"""Wall samples in Warp kernels: the solid voxels within h of a free voxel, each a boundary particle at rest at its
voxel's centre with its own density and pressure (the fluid kernels' `density_pair` and `wall_push_pair` in
sph_kernels.py say why).

Once per run: `mark_wall_samples` and `gather_wall_samples` list them (voxels outside the grid count, the domain's
walls being solid), then `compute_wall_static_density` sums their solid neighbours. Each step:
`wall_density_kernel(method)` adds the fluid near them, its particles found as the fluid kernels find them.
"""

import functools

import warp as wp

from .cells import CELL_REACH, CellGrid, cell_index, column_first
from .collision_kernels import VoxelField, is_solid
from .lanes import lane_sum
from .sph_kernels import Constants, density_pair, w_density
from .walks import WALL_REACH, generated_kernel, lane_walk, points_of


@wp.func
def padded_voxel(tid: int, f: VoxelField, pad: int) -> wp.vec3i:
    """Voxel (i, j, k) of the grid grown by `pad` voxels on every side, from its flat index (z fastest)."""
    nz = f.dims[2] + 2 * pad
    ny = f.dims[1] + 2 * pad
    return wp.vec3i(tid / (ny * nz) - pad, (tid / nz) % ny - pad, tid % nz - pad)


@wp.func
def is_free(f: VoxelField, i: int, j: int, k: int) -> bool:
    """A voxel a particle can be in: inside the grid and not solid."""
    if i < 0 or j < 0 or k < 0 or i >= f.dims[0] or j >= f.dims[1] or k >= f.dims[2]:
        return False
    return not is_solid(f, i, j, k)


@wp.func
def solid_voxel_density(xi: wp.vec3, f: VoxelField, c: Constants) -> float:
    """Σ_b m_b W(|x_i − x_b|) over every solid voxel within h (voxels outside the grid count: the domain's walls),
    the voxel itself included: the static part of a wall sample's density."""
    p = (xi - f.origin) * f.inv_size
    reach = c.h * f.inv_size
    total = float(0.0)
    for i in range(int(wp.floor(p[0] - reach)), int(wp.floor(p[0] + reach)) + 1):
        for j in range(int(wp.floor(p[1] - reach)), int(wp.floor(p[1] + reach)) + 1):
            for k in range(int(wp.floor(p[2] - reach)), int(wp.floor(p[2] + reach)) + 1):
                if is_solid(f, i, j, k):
                    xb = f.origin + wp.vec3(float(i) + 0.5, float(j) + 0.5, float(k) + 0.5) * f.size
                    total += w_density(wp.length_sq(xi - xb), c)
    return c.boundary_mass * total


@wp.kernel
def mark_wall_samples(f: VoxelField, pad: int, h: float, is_sample: wp.array(dtype=wp.int32)):
    """1 for a solid voxel whose centre is within h of some point of a free voxel (a particle can be anywhere in
    it), else 0; over the grid grown by pad = ceil(h / voxel) voxels, so the domain's walls get samples too."""
    tid = wp.tid()
    v = padded_voxel(tid, f, pad)
    is_sample[tid] = 0
    if not is_solid(f, v[0], v[1], v[2]):
        return
    reach2 = (h * f.inv_size) * (h * f.inv_size)
    for di in range(-pad, pad + 1):
        for dj in range(-pad, pad + 1):
            for dk in range(-pad, pad + 1):
                # distance from this centre to the nearest point of voxel v + (di, dj, dk), in voxels
                gi = wp.max(float(wp.abs(di)) - 0.5, 0.0)
                gj = wp.max(float(wp.abs(dj)) - 0.5, 0.0)
                gk = wp.max(float(wp.abs(dk)) - 0.5, 0.0)
                if gi * gi + gj * gj + gk * gk < reach2 and is_free(f, v[0] + di, v[1] + dj, v[2] + dk):
                    is_sample[tid] = 1
                    return


@wp.kernel
def gather_wall_samples(f: VoxelField, pad: int, is_sample: wp.array(dtype=wp.int32),
                        slot: wp.array(dtype=wp.int32), x: wp.array(dtype=wp.vec3)):
    """Voxel centres of the marked voxels, packed at their exclusive-scan slots."""
    tid = wp.tid()
    if is_sample[tid] == 1:
        v = padded_voxel(tid, f, pad)
        x[slot[tid]] = f.origin + wp.vec3(float(v[0]) + 0.5, float(v[1]) + 0.5, float(v[2]) + 0.5) * f.size


@wp.func
def first_in_cell(first: wp.array(dtype=wp.int32), second: wp.array(dtype=wp.int32), g: CellGrid, x: int, y: int,
                  z: int, two_level: int) -> int:
    """The first sample of cell (x, y, z), z up to dims_z (its column's end), in either kind of cell table."""
    if two_level != 0:
        return column_first(first, second, g, x, y, z)
    return first[cell_index(wp.vec3i(x, y, 0), g) + z]


@wp.kernel
def mark_cells_near_samples(first: wp.array(dtype=wp.int32), second: wp.array(dtype=wp.int32), g: CellGrid,
                            two_level: int, near: wp.array(dtype=wp.uint8)):
    """near[c] = 1 when a sample lies within WALL_REACH cells of wall cell c (its 26 neighbours: the cells a walk
    from a point in c visits), else 0: a particle in a cell marked 0 would find no sample in its walk."""
    c = wp.tid()
    nz = g.dims[2]
    ny = g.dims[1]
    cx = c / (ny * nz)
    cy = (c / nz) % ny
    cz = c % nz
    near[c] = wp.uint8(0)
    for dx in range(-wp.static(WALL_REACH), wp.static(WALL_REACH) + 1):
        for dy in range(-wp.static(WALL_REACH), wp.static(WALL_REACH) + 1):
            x = cx + dx
            y = cy + dy
            if x >= 0 and x < g.dims[0] and y >= 0 and y < g.dims[1]:
                low = wp.max(cz - wp.static(WALL_REACH), 0)
                high = wp.min(cz + wp.static(WALL_REACH), nz - 1)
                if first_in_cell(first, second, g, x, y, high + 1, two_level) > \
                        first_in_cell(first, second, g, x, y, low, two_level):
                    near[c] = wp.uint8(1)
                    return


@wp.kernel
def compute_wall_static_density(x: wp.array(dtype=wp.vec3), f: VoxelField, c: Constants,
                                rho_static: wp.array(dtype=float)):
    """The solid part of a sample's density (itself included, as a particle's own mass is in its density): the
    voxels never move, so once per run."""
    b = wp.tid()
    rho_static[b] = solid_voxel_density(x[b], f, c)


@functools.cache
def wall_density_kernel(method: str, lanes: int = 1):
    """ρ_b = static part + Σ_j m W(|x_b − x_j|) over the fluid, its particles found by `method`; `lanes` threads
    a sample (lanes.py)."""
    fluid_sum = lane_walk(density_pair, method, CELL_REACH, lanes)

    @generated_kernel
    def compute_wall_density(wall_x: wp.array(dtype=wp.vec3), rho_static: wp.array(dtype=float),
                             x: wp.array(dtype=wp.vec3), first: wp.array(dtype=wp.int32),
                             second: wp.array(dtype=wp.int32), g: CellGrid, c: Constants,
                             wall_rho: wp.array(dtype=float)):
        t = wp.tid()
        b = t // wp.static(lanes)
        lane = t - b * wp.static(lanes)
        fluid = points_of(x)
        total = fluid_sum(float(0.0), wall_x[b], fluid, first, second, g, c, lane)
        if wp.static(lanes > 1):
            total = lane_sum(total, wp.static(lanes))
            if lane != 0:
                return
        wall_rho[b] = rho_static[b] + c.mass * total

    return compute_wall_density
