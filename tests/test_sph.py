"""SPH building blocks: smoothing kernels by their moments, neighbour sets against brute force."""

import numpy as np
import pytest
import warp as wp

from simulator.sph import sph_kernels as sk
from simulator.sph import walks
from simulator.sph.cells import CellGrid
from simulator.sph.neighbors import COLUMN_CAPACITY, SortedCells, make_cell_grid, make_neighbors
from simulator.sph.params import SimParams, gradient_scale, lattice_mass, w_density_numpy
from simulator.pipeline.particles import lattice
from simulator.sph.model import make_constants
from simulator.sph.solver import Solver

H = 0.1


def constants(formulation="consistent"):
    p = SimParams(spacing=H / 2, h=H, mass=1.0, rest_density=1000.0, stiffness=1.0, sound_speed=1.0,
                  viscosity=0.0, gravity=(0.0, 0.0, 0.0), dt=1e-3, dt_limit=1e-3, fixed_dt=False, frame_dt=0.1,
                  end_time=1.0, column_height=1.0, cfl=0.4, artificial_viscosity=0.0, formulation=formulation,
                  gradient_scale=1.0)
    return make_constants(p, voxel_size=H / 2)


@wp.kernel
def sample_kernels(points: wp.array(dtype=wp.vec3), c: sk.Constants, w6: wp.array(dtype=float),
                   wsp: wp.array(dtype=float), grad: wp.array(dtype=wp.vec3), lap: wp.array(dtype=float)):
    i = wp.tid()
    d = points[i]
    r = wp.length(d)
    w6[i] = sk.w_poly6(r * r, c)
    wsp[i] = sk.w_spiky(r * r, c)
    grad[i] = sk.grad_w_spiky(d, r, c)
    lap[i] = sk.lap_w_viscosity(r, c)


@pytest.fixture(scope="module")
def moments():
    n = 96  # midpoint rule on a cube [-h, h]^3
    axis = (np.arange(n) + 0.5) / n * 2 * H - H
    pts = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    dv = (2 * H / n) ** 3
    arrays = [wp.zeros(len(pts), dtype=t, device="cpu") for t in (float, float, wp.vec3, float)]
    wp.launch(sample_kernels, dim=len(pts), inputs=[wp.array(pts, dtype=wp.vec3, device="cpu"), constants()],
              outputs=arrays, device="cpu")
    w6, wsp, grad, lap = (a.numpy() for a in arrays)
    return pts, dv, w6, wsp, grad, lap


def test_density_kernels_integrate_to_one(moments):
    pts, dv, w6, wsp, *_ = moments
    assert w6.sum() * dv == pytest.approx(1.0, abs=2e-3)
    assert wsp.sum() * dv == pytest.approx(1.0, abs=2e-3)
    assert np.all(w6 >= 0) and np.all(wsp >= 0)
    assert np.all(w6[np.linalg.norm(pts, axis=1) >= H] == 0)


def test_spiky_gradient_moments(moments):
    """∫∇W = 0 and ∫ x ⊗ ∇W = −I: the gradient of a linear field is reproduced exactly."""
    pts, dv, _, _, grad, _ = moments
    assert np.abs(grad.sum(axis=0) * dv).max() < 1e-6 / H
    first = np.einsum("na,nb->ab", pts, grad) * dv
    assert np.allclose(first, -np.eye(3), atol=5e-3)


def test_viscosity_laplacian_is_positive_with_known_integral(moments):
    pts, dv, _, _, _, lap = moments
    inside = np.linalg.norm(pts, axis=1) < H
    assert np.all(lap[inside] > 0)
    assert lap.sum() * dv == pytest.approx(15.0 / H**2, rel=5e-3)  # 45/(π h⁶) ∫ 4π r² (h − r) dr


@pytest.mark.parametrize("formulation", ["consistent", "muller"])
def test_lattice_mass_gives_rest_density(formulation):
    s, h, rho0 = 0.02, 0.04, 1000.0
    m = lattice_mass(s, h, rho0, formulation)
    offsets = np.arange(-3, 4) * s
    grid = np.stack(np.meshgrid(offsets, offsets, offsets, indexing="ij"), -1).reshape(-1, 3)
    assert m * w_density_numpy(np.linalg.norm(grid, axis=1), h, formulation).sum() == pytest.approx(rho0)
    # the summation overestimates a lattice's density (the spiky kernel by 24% at h = 2s: its peak at r = 0),
    # which the calibration absorbs; a mass far from ρ0 s³ would mean a wrong kernel normalisation
    assert m == pytest.approx(rho0 * s**3, rel=0.25)


@wp.struct
class Listing:
    """The test pair's view: the points walked, and where it writes each query's neighbours."""

    x: wp.array(dtype=wp.vec3)
    out: wp.array2d(dtype=wp.int32)
    visited: wp.array2d(dtype=wp.int32)


@wp.struct
class Query:
    q: int
    count: int
    visits: int


@wp.func
def list_pair(acc: Query, xq: wp.vec3, j: int, points: Listing, h: float) -> Query:
    """Records every point the walk visits, and those within h (the walk may visit more: they add nothing)."""
    if acc.visits < points.visited.shape[1]:
        points.visited[acc.q, acc.visits] = j
    acc.visits += 1
    if wp.length(xq - points.x[j]) < h:
        points.out[acc.q, acc.count] = j
        acc.count += 1
    return acc


def list_kernel(method, reach, lanes=1):
    """Each query's neighbours by the walk the passes use (walks.lane_walk; one lane: stencil_walk's), thread t
    lane t % lanes of query t // lanes, each lane's into its own row t (the CPU has no warp shuffles to add them)."""
    walk = walks.lane_walk(list_pair, method, reach, lanes)

    @wp.kernel
    def list_neighbors(queries: wp.array(dtype=wp.vec3), x: wp.array(dtype=wp.vec3),
                       first: wp.array(dtype=wp.int32), second: wp.array(dtype=wp.int32), g: CellGrid, h: float,
                       out: wp.array2d(dtype=wp.int32), visited: wp.array2d(dtype=wp.int32),
                       count: wp.array(dtype=wp.int32)):
        t = wp.tid()
        q = t // lanes
        points = Listing()
        points.x = x
        points.out = out
        points.visited = visited
        acc = Query()
        acc.q = t
        count[t] = walk(acc, queries[q], points, first, second, g, h, t - q * lanes).count

    return list_neighbors


def _structure(method, grid, n):
    """The neighbour structure a walk method reads: "sorted_columns" is the sorted one with its two-level table."""
    if method == "sorted_columns":
        return SortedCells(grid, n, "cpu", two_level=True)
    return make_neighbors(method, grid, n, "cpu")


@pytest.mark.parametrize("method, reach", [("linked", 2), ("sorted", 2), ("sorted", walks.WALL_REACH),
                                           ("sorted_columns", 2), ("sorted_columns", walks.WALL_REACH)])
def test_neighbor_walks_find_every_point_within_h(method, reach):
    """The walks every neighbour pass is made from (walks.py) against brute force: particles inside the grid, on
    its faces and corners, beyond it (cell_of clamps them into the edge cells), and query points up to 1.5 h
    beyond the grid, as wall samples in the solid pad are (the clipped stencil must neither miss a point nor read
    outside the lists). Reach 2 is the fluid's cells (h / 2), walks.WALL_REACH the wall samples' (h)."""
    rng = np.random.default_rng(7)
    n, h = 1500, 0.1
    lower, upper = np.zeros(3), np.array([1.0, 0.6, 0.45])
    pts = rng.random((n, 3)) * upper
    pts[:20] = upper - 1e-7  # particles on the far faces and corners of the domain
    pts[20:40] = 0.0
    pts[40:80] = rng.random((40, 3)) * (upper + 0.1 * h) - 0.05 * h  # a little beyond the faces
    queries_outside = rng.random((400, 3)) * (upper + 3 * h) - 1.5 * h
    grid = make_cell_grid(lower, upper, h, reach)
    structure = _structure(method, grid, n)
    x = wp.array(pts.astype(np.float32), dtype=wp.vec3, device="cpu")
    v = wp.zeros(n, dtype=wp.vec3, device="cpu")
    ids = wp.array(np.arange(n, dtype=np.int32), device="cpu")
    x2, v2, rho2 = wp.empty_like(x), wp.empty_like(v), wp.empty(n, dtype=float, device="cpu")
    x_in = wp.clone(x)  # a sort consumes its input (neighbors.SortedCells.build)
    reordered = structure.build(x_in, v, ids, x2, v2, rho2)
    xs, order = (x2, ids.numpy()) if reordered else (x, np.arange(n))
    p32 = xs.numpy().astype(np.float64)
    queries = np.concatenate([p32, queries_outside.astype(np.float32)])
    out = wp.full((len(queries), 200), -1, dtype=wp.int32, device="cpu")
    visited = wp.full((len(queries), 400), -1, dtype=wp.int32, device="cpu")
    count = wp.zeros(len(queries), dtype=wp.int32, device="cpu")
    wp.launch(list_kernel(method, reach), dim=len(queries), device="cpu",
              inputs=[wp.array(queries.astype(np.float32), dtype=wp.vec3, device="cpu"), xs, *structure.arrays(),
                      grid, h], outputs=[out, visited, count])
    found, seen = out.numpy(), visited.numpy()
    dims = np.array([grid.dims[0], grid.dims[1], grid.dims[2]])
    cell = lambda p: np.clip(np.floor((p - np.array(grid.origin)) * grid.inv_size).astype(int), 0, dims - 1)  # noqa: E731
    point_cells = np.array([cell(p) for p in p32])
    dist = np.linalg.norm(queries.astype(np.float32).astype(np.float64)[:, None, :] - p32[None, :, :], axis=-1)
    for i in range(len(queries)):
        expected = set(np.nonzero(dist[i] < h)[0].tolist())
        got = set(found[i][found[i] >= 0].tolist())
        # compare in original ids, so the sorted variant's reordering is accounted for
        assert {order[j] for j in got} == {order[j] for j in expected}, f"query {i} at {queries[i]}"
        # and it reads nothing beyond the query's stencil (no list of a cell it did not mean to walk)
        visits = seen[i][seen[i] >= 0]
        assert np.all(visits < n), f"query {i} read point indices beyond the lists"
        far = np.abs(point_cells[visits] - cell(queries[i])).max(initial=0)
        assert far <= reach, f"query {i} at {queries[i]} walked a cell {far} cells from its own"
    assert count.numpy().max() < 200
    if reordered:
        assert sorted(order.tolist()) == list(range(n))
        cells = np.array([_cell(p, grid) for p in p32])
        assert np.all(np.diff(cells) >= 0), "the sorted state must be ordered by cell"


def test_two_level_table_sorts_as_the_dense_one_in_less_memory():
    """neighbors.TWO_LEVEL's table (each column's first slot, each cell's 16-bit offset in its column) puts every
    particle in the slot the dense table does, in fewer bytes, and says so when a column outgrows 16 bits."""
    rng = np.random.default_rng(11)
    n, h = 3000, 0.1
    upper = np.array([1.0, 0.6, 0.45])
    grid = make_cell_grid(np.zeros(3), upper, h)
    x = wp.array((rng.random((n, 3)) * upper).astype(np.float32), dtype=wp.vec3, device="cpu")
    v, ids = wp.zeros(n, dtype=wp.vec3, device="cpu"), wp.array(np.arange(n, dtype=np.int32), device="cpu")
    dense, two = SortedCells(grid, n, "cpu"), SortedCells(grid, n, "cpu", two_level=True)
    sorted_ids = []
    for structure in (dense, two):
        moved = wp.clone(ids)  # sorted in place, and x and v consumed (neighbors.SortedCells.build)
        structure.build(wp.clone(x), wp.clone(v), moved, wp.empty_like(x), wp.empty_like(v),
                        wp.empty(n, dtype=float, device="cpu"))
        sorted_ids.append(moved.numpy())
    assert np.array_equal(*sorted_ids), "the two tables sort the particles differently"
    dense_bytes = dense.cell_start.capacity
    two_bytes = two.halves.capacity + two.column_start.capacity
    assert two_bytes < 0.75 * dense_bytes, f"two-level {two_bytes} B against the dense {dense_bytes} B"
    assert not two.overflowed()
    # one column of cells holding more than 16 bits can count
    crowd = COLUMN_CAPACITY + 100
    column = np.zeros((crowd, 3), np.float32)
    column[:, 2] = rng.random(crowd) * upper[2]
    xc = wp.array(column + 0.01, dtype=wp.vec3, device="cpu")
    vc, idc = wp.zeros(crowd, dtype=wp.vec3, device="cpu"), wp.array(np.arange(crowd, dtype=np.int32), device="cpu")
    full = SortedCells(grid, crowd, "cpu", two_level=True)
    full.build(xc, vc, idc, wp.empty_like(xc), wp.empty_like(vc), wp.empty(crowd, dtype=float, device="cpu"))
    assert full.overflowed(), f"{crowd} particles in one column did not raise the overflow flag"


@pytest.mark.parametrize("method, reach, lanes", [("sorted", 2, 2), ("sorted", 2, 4), ("linked", 2, 8),
                                                  ("sorted", walks.WALL_REACH, 4)])
def test_lanes_share_the_stencil_without_gap_or_overlap(method, reach, lanes):
    """A particle's lanes (walks.lane_walk, several threads a particle on CUDA) between them find every point
    within h once: each lane walked alone here (the CPU has no warp shuffles; lanes.lane_sum adds on the GPU)."""
    rng = np.random.default_rng(3)
    n, h = 800, 0.1
    upper = np.array([0.6, 0.5, 0.4])
    pts = rng.random((n, 3)) * upper
    grid = make_cell_grid(np.zeros(3), upper, h, reach)
    structure = make_neighbors(method, grid, n, "cpu")
    x = wp.array(pts.astype(np.float32), dtype=wp.vec3, device="cpu")
    v, ids = wp.zeros(n, dtype=wp.vec3, device="cpu"), wp.array(np.arange(n, dtype=np.int32), device="cpu")
    x2, v2, rho2 = wp.empty_like(x), wp.empty_like(v), wp.empty(n, dtype=float, device="cpu")
    xs = x2 if structure.build(wp.clone(x), v, ids, x2, v2, rho2) else x
    p = xs.numpy()
    out = wp.full((n * lanes, 200), -1, dtype=wp.int32, device="cpu")
    visited = wp.full((n * lanes, 400), -1, dtype=wp.int32, device="cpu")
    count = wp.zeros(n * lanes, dtype=wp.int32, device="cpu")
    wp.launch(list_kernel(method, reach, lanes), dim=n * lanes, device="cpu",
              inputs=[xs, xs, *structure.arrays(), grid, h], outputs=[out, visited, count])
    found = out.numpy().reshape(n, lanes, -1)
    dist = np.linalg.norm(p[:, None, :].astype(np.float64) - p[None, :, :], axis=-1)
    busy = 0
    for i in range(n):
        by_lane = [set(row[row >= 0].tolist()) for row in found[i]]
        expected = set(np.nonzero(dist[i] < h)[0].tolist())
        assert set().union(*by_lane) == expected, f"point {i}: the lanes missed {expected - set().union(*by_lane)}"
        assert sum(len(s) for s in by_lane) == len(expected), f"point {i}: a neighbour found by two lanes"
        busy += sum(1 for s in by_lane if s)
    assert busy > n * min(lanes, 4) // 2, f"only {busy} lane walks of {n * lanes} found anything: lanes idle"


def _cell(p, grid):
    dims = np.array([grid.dims[0], grid.dims[1], grid.dims[2]])
    c = np.clip(np.floor((p - np.array(grid.origin)) * grid.inv_size).astype(int), 0, dims - 1)
    return (c[0] * dims[1] + c[1]) * dims[2] + c[2]



def test_wall_does_no_net_work_and_holds_the_fluid_off_it():
    """A blob thrown at the floor without viscosity, artificial viscosity or gravity: kinetic plus compression
    energy (of the particles and of the wall samples) stays constant through the bounce, and the wall's pressure
    stops every particle before the collision step has to. A wall that pushes harder than its energy gradient
    (a mirror pressure) gains energy here; one that pushes too little lets particles reach the wall, where the
    collision step takes energy out."""
    s, h, rho0, k, dt = 0.02, 0.04, 1000.0, 100.0, 2e-4
    m = lattice_mass(s, h, rho0)
    scale = gradient_scale(s, h, m, rho0)
    p = SimParams(spacing=s, h=h, mass=m, rest_density=rho0, stiffness=k, sound_speed=k**0.5, viscosity=0.0,
                  gravity=(0.0, 0.0, 0.0), dt=dt, dt_limit=dt, fixed_dt=True, frame_dt=0.01, end_time=1.0,
                  column_height=0.1, cfl=0.4, artificial_viscosity=0.0, formulation="consistent",
                  gradient_scale=scale)
    x = lattice((0.06, 0.08, 0.06), (0.18, 0.20, 0.18), s)
    v = np.tile([0.0, -0.3, 0.0], (len(x), 1))
    free = np.zeros(12 * 12 * 2, np.uint8)  # a 12³ grid of free voxels: its bounds are the walls
    solver = Solver(p, x, v, free, (12, 12, 12), (0, 0, 0), s, (np.zeros(3), np.full(3, 0.24)), device="cpu")

    def energy():
        def e(rho):  # compression energy per mass, ∫ p/ρ² dρ for p = k (ρ − ρ0) ≥ 0
            rho = np.maximum(rho, rho0)
            return k * (np.log(rho / rho0) + rho0 / rho - 1.0)
        _, vel, rho = solver.state()
        stored = m * e(rho).sum() + solver.model.constants.boundary_mass * e(solver.model.wall.rho.numpy()).sum()
        return 0.5 * m * (vel**2).sum() + scale * stored  # the pressure forces are scaled by `scale`

    start = energy()
    lowest = 1.0
    for _ in range(8):  # 0.4 s: falls 0.06 m to the wall's reach, bounces, leaves
        solver.advance(250, dt)
        solver._update_density()  # densities of the current positions, for the energy
        lowest = min(lowest, float(solver.state()[0][:, 1].min()))
        assert energy() == pytest.approx(start, rel=0.01)
        assert solver.diagnostics()["wall_contacts"] == 0
    assert lowest > 0.25 * s, f"a particle came within {lowest:.4f} m of the floor"


@pytest.mark.parametrize("method", ["sorted", "linked"])
def test_gradient_calibration_reproduces_the_lattice_value_and_skips_the_surface(method):
    """A block of lattice in free space: the particles at least h inside it have a full support and measure the
    lattice's own correction; the outer layer, whose support the block's faces cut, is left out."""
    s, h, rho0 = 0.02, 0.04, 1000.0
    m = lattice_mass(s, h, rho0)
    scale = gradient_scale(s, h, m, rho0)
    p = SimParams(spacing=s, h=h, mass=m, rest_density=rho0, stiffness=100.0, sound_speed=10.0, viscosity=0.0,
                  gravity=(0.0, 0.0, 0.0), dt=1e-4, dt_limit=1e-4, fixed_dt=True, frame_dt=0.01, end_time=1.0,
                  column_height=0.1, cfl=0.4, artificial_viscosity=0.0, formulation="consistent",
                  gradient_scale=scale)
    x = lattice((0.1, 0.1, 0.1), (0.26, 0.26, 0.26), s)  # 8³ particles, far from the walls
    free = np.zeros(18 * 18 * 3, np.uint8)
    solver = Solver(p, x, np.zeros_like(x), free, (18, 18, 18), (0, 0, 0), s, (np.zeros(3), np.full(3, 0.36)),
                    neighbors=method, device="cpu")
    solver.gradient.scale.fill_(1.05 * scale)  # a wrong value: the measurement must replace it
    solver._measure_gradient()
    measured = solver.gradient.value()
    assert measured == pytest.approx(scale, rel=1e-4), f"calibrated {measured}, lattice value {scale}"
    order = solver.fluid.ids.numpy() if solver.neighbors.reorders else np.arange(solver.n)
    trace = np.empty(solver.n)
    trace[order] = solver.gradient.trace.numpy()
    inside = np.min(np.minimum(x - 0.1, 0.26 - x), axis=1)  # distance to the block's faces
    assert np.all(trace[inside >= h - 1e-6] >= 0), "a particle h inside the block was taken for a surface one"
    assert np.all(trace[inside < 0.5 * s + 1e-6] < 0), "an outer-layer particle was counted as full support"


def _falling_block(density, x, v, method="sorted"):
    s, h, rho0, k, dt = 0.02, 0.04, 1000.0, 400.0, 2e-4
    m = lattice_mass(s, h, rho0)
    p = SimParams(spacing=s, h=h, mass=m, rest_density=rho0, stiffness=k, sound_speed=k**0.5, viscosity=1e-3,
                  gravity=(0.0, -9.81, 0.0), dt=dt, dt_limit=dt, fixed_dt=True, frame_dt=0.01, end_time=1.0,
                  column_height=0.1, cfl=0.4, artificial_viscosity=0.05, formulation="consistent",
                  gradient_scale=gradient_scale(s, h, m, rho0), density=density)
    free = np.zeros(12 * 12 * 2, np.uint8)
    return Solver(p, x, v, free, (12, 12, 12), (0, 0, 0), s, (np.zeros(3), np.full(3, 0.24)), neighbors=method,
                  device="cpu")


@pytest.mark.parametrize("method", ["sorted", "linked"])
def test_continuity_density_changes_as_the_summation_would(method):
    """dρ/dt = Σ m v_ij · ∇W is the time derivative of Σ m W: a block slumping onto the floor for 200 steps
    changes each particle's integrated density as its summation density changes between the two states (measured:
    within 3.3% of the largest change), although it starts from ρ0 where the summation counts missing neighbours."""
    x0 = lattice((0.02, 0.0, 0.02), (0.18, 0.16, 0.18), 0.02)
    solver = _falling_block("continuity", x0, np.zeros_like(x0), method)
    assert np.all(solver.state()[2] == 1000.0), "the integrated density starts at ρ0"
    solver.advance(200, solver.model.params.dt)
    x, v, rho = solver.state()
    before = _falling_block("summation", x0, np.zeros_like(x0)).state()[2]
    after = _falling_block("summation", x, v).state()[2]
    change, integrated = after - before, rho - 1000.0
    assert np.abs(change).max() > 5.0, f"the block barely compressed ({np.abs(change).max():.2f} kg/m³): no test"
    worst = np.abs(integrated - change).max()
    assert worst < 0.1 * np.abs(change).max(), (f"integrated and summed density changes differ by up to "
                                                 f"{worst:.2f} kg/m³ (largest change {np.abs(change).max():.2f})")


def test_wall_samples_are_the_solid_voxels_next_to_free_ones_placed_at_their_centres():
    """The wall samples are the centres of exactly the solid voxels within h of a free one, padding (the domain's
    walls) included, in float32, after the sort that orders them by cell (which spends its input)."""
    from simulator.sph.wall import WallSamples
    from simulator.sph.model import make_voxel_field

    s, h = 0.02, 0.04
    solid = np.zeros((10, 10, 10), bool)
    solid[4:7, 3:8, 5:6] = True  # a plate in the middle
    packed = np.packbits(solid, axis=2, bitorder="little")
    field = make_voxel_field(packed, solid.shape, (0.0, 0.0, 0.0), s, "cpu")
    p = SimParams(spacing=s, h=h, mass=lattice_mass(s, h, 1000.0), rest_density=1000.0, stiffness=100.0,
                  sound_speed=10.0, viscosity=0.0, gravity=(0.0, 0.0, 0.0), dt=1e-4, dt_limit=1e-4, fixed_dt=True,
                  frame_dt=0.01, end_time=1.0, column_height=0.1, cfl=0.4, artificial_viscosity=0.0,
                  formulation="consistent", gradient_scale=1.0)
    cells = make_cell_grid(np.zeros(3), np.full(3, 0.2), h)
    wall = WallSamples(field, cells, make_constants(p, s), h, wp.get_device("cpu"))
    # the expected samples: solid voxels (the plate, and the pad of 2 voxels around the grid) whose centre lies
    # within h of some point of a free voxel
    pad = 2
    grown = np.ones((14, 14, 14), bool)
    grown[pad:-pad, pad:-pad, pad:-pad] = solid
    free = np.argwhere(~grown)
    expected = []
    for v in np.argwhere(grown):
        gap = np.maximum(np.abs(free - v) - 0.5, 0.0)
        if np.any((gap**2).sum(axis=1) < (h / s) ** 2):
            expected.append(v - pad)
    expected = np.array(expected, np.float32)
    got = wall.x.numpy()
    assert got.dtype == np.float32 and len(got) == len(expected) == wall.count
    centres = (expected + np.float32(0.5)) * np.float32(s)
    key = lambda a: np.lexsort(a.T)  # noqa: E731
    assert np.array_equal(got[key(got)], centres[key(centres)])
