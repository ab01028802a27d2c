"""The paper's swept collision: particles shot at a thin plate and at the dragon never cross, at any speed;
sampling only the new position (the failure the paper describes) lets them through."""

import numpy as np
import pytest
import trimesh
import warp as wp

from conftest import MESHES, voxelize_file, write_mesh
from simulator.sph import collision_kernels as ck
from simulator.sph.model import make_voxel_field
from voxelizer import fileformat

D = 0.05  # voxel size of the plate scene [m]


def field_of(grid):
    packed = np.frombuffer(fileformat.pack_bits(grid.solid()), np.uint8)
    return make_voxel_field(packed, grid.shape, grid.origin, grid.voxel_size, "cpu")


def shoot(grid, starts, velocity, steps, method="swept", dt=0.01):
    """Ballistic particles (no SPH forces) moved `steps` times; returns the path of each (steps + 1, N, 3)."""
    f = field_of(grid)
    x = np.asarray(starts, np.float32)
    v = np.broadcast_to(np.asarray(velocity, np.float32), x.shape).copy()
    path = [x.copy()]
    contacts = wp.zeros(2, dtype=wp.int32, device="cpu")  # [contacts, rescued]
    for _ in range(steps):
        x_prev = wp.array(x, dtype=wp.vec3, device="cpu")
        x_new = wp.array(x + v * dt, dtype=wp.vec3, device="cpu")
        v_dev = wp.array(v, dtype=wp.vec3, device="cpu")
        if method == "swept":
            wp.launch(ck.collide, dim=len(x), inputs=[x_prev, x_new, v_dev, dt, f], outputs=[contacts], device="cpu")
        else:
            wp.launch(ck.point_sample_collide, dim=len(x), inputs=[x_new, x_prev, v_dev, f], outputs=[contacts],
                      device="cpu")
        x = x_new.numpy()
        v = v_dev.numpy()
        path.append(x.copy())
    return np.array(path)


def crossings(grid, path, samples_per_voxel=20) -> int:
    """Steps whose straight path passes through a solid voxel or ends in one (checked by dense sampling)."""
    solid = grid.solid()
    origin, d = np.asarray(grid.origin), grid.voxel_size
    bad = 0
    for a, b in zip(path[:-1], path[1:]):
        length = np.linalg.norm(b - a, axis=1).max() / d
        t = np.linspace(0.0, 1.0, max(int(length * samples_per_voxel), 2))
        pts = a[None] + t[:, None, None] * (b - a)[None]
        idx = np.floor((pts - origin) / d).astype(int)
        outside = np.any((idx < 0) | (idx >= np.array(grid.shape)), axis=-1)
        idx = np.clip(idx, 0, np.array(grid.shape) - 1)
        hit = solid[idx[..., 0], idx[..., 1], idx[..., 2]] | outside
        bad += int(np.count_nonzero(hit.any(axis=0)))
    return bad


@pytest.fixture(scope="module")
def plate(tmp_path_factory):
    """A plate 0.3 voxels thick, tilted, spanning the whole grid: one side cannot reach the other."""
    box = trimesh.creation.box(extents=(3.0, 3.0, 0.3 * D))
    box.apply_transform(trimesh.transformations.rotation_matrix(0.25, (1.0, 0.3, 0.0)))
    path = write_mesh(tmp_path_factory.mktemp("plate"), box, "plate.ply")
    return voxelize_file(path, voxel_size=D, domain=((-0.6, -0.6, -0.6), (0.6, 0.6, 0.6)), margin=0), box


def plate_side(box, x):
    normal = box.face_normals[np.argmax(np.abs(box.face_normals[:, 2]))]
    return np.sign((x - box.centroid) @ normal)


@pytest.mark.parametrize("voxels_per_step", [1, 5, 20])
def test_particles_shot_at_a_thin_plate_never_cross(plate, voxels_per_step):
    grid, box = plate
    g = np.linspace(-0.45, 0.45, 10)
    starts = np.stack(np.meshgrid(g, g, [-0.35], indexing="ij"), -1).reshape(-1, 3)
    speed = voxels_per_step * D / 0.01
    path = shoot(grid, starts, (0.3 * speed, -0.2 * speed, speed), steps=8)
    assert crossings(grid, path) == 0
    assert np.all(plate_side(box, path[-1]) == plate_side(box, starts)), "a particle reached the plate's far side"


@pytest.mark.parametrize("voxels_per_step", [5, 20])
def test_point_sampling_lets_fast_particles_through_the_plate(plate, voxels_per_step):
    grid, box = plate
    g = np.linspace(-0.45, 0.45, 10)
    starts = np.stack(np.meshgrid(g, g, [-0.5], indexing="ij"), -1).reshape(-1, 3)
    speed = voxels_per_step * D / 0.01
    path = shoot(grid, starts, (0.0, 0.0, speed), steps=3 if voxels_per_step == 5 else 1, method="point")
    through = int(np.count_nonzero(plate_side(box, path[-1]) != plate_side(box, starts)))
    assert through > 0, f"expected point sampling to miss the thin plate at {voxels_per_step} voxels per step"


@pytest.fixture(scope="module")
def dragon():
    return voxelize_file(MESHES / "dragon_22k.ply", resolution=48)


@pytest.mark.parametrize("voxels_per_step", [1, 5, 20])
def test_particles_shot_at_the_dragon_never_enter_it(dragon, voxels_per_step):
    grid = dragon
    centre = np.asarray(grid.origin) + 0.5 * np.asarray(grid.shape) * grid.voxel_size
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(300, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radius = 0.45 * np.asarray(grid.shape).min() * grid.voxel_size
    starts = centre + directions * radius
    solid = grid.solid()
    idx = np.floor((starts - np.asarray(grid.origin)) / grid.voxel_size).astype(int)
    starts = starts[~solid[idx[:, 0], idx[:, 1], idx[:, 2]]]
    speed = voxels_per_step * grid.voxel_size / 0.01
    aim = centre - starts
    velocity = aim / np.linalg.norm(aim, axis=1, keepdims=True) * speed
    f = field_of(grid)
    x, v = starts.astype(np.float32), velocity.astype(np.float32)
    path = [x.copy()]
    contacts = wp.zeros(2, dtype=wp.int32, device="cpu")  # [contacts, rescued]
    for _ in range(10):
        x_prev = wp.array(x, dtype=wp.vec3, device="cpu")
        x_new = wp.array(x + velocity.astype(np.float32) * 0.01, dtype=wp.vec3, device="cpu")
        v_dev = wp.array(v, dtype=wp.vec3, device="cpu")
        wp.launch(ck.collide, dim=len(x), inputs=[x_prev, x_new, v_dev, 0.01, f], outputs=[contacts], device="cpu")
        x, v = x_new.numpy(), v_dev.numpy()
        path.append(x.copy())
    assert contacts.numpy()[0] > len(starts) // 2, "most particles should have hit the dragon"
    assert crossings(grid, np.array(path)) == 0


@wp.kernel
def count_inside(x: wp.array(dtype=wp.vec3), f: ck.VoxelField, inside: wp.array(dtype=wp.int32)):
    if ck.solid_at(x[wp.tid()], f):
        wp.atomic_add(inside, 0, 1)


def test_no_step_ends_inside_a_solid_voxel_over_random_fields_and_long_steps():
    """200,000 steps of up to ~8 voxels each, from free voxels of a field 30% solid at random, with a voxel of
    2.5 mm a metre from the origin (float32 positions, the voxel march in float64): none may end in a solid voxel,
    as the frame diagnostics count them (the regime of voxels finer than the particle spacing, where one particle
    was seen in a solid voxel in dragon_box: this does not reproduce it, so that cause is still open)."""
    rng = np.random.default_rng(7)
    shape, size, origin = (24, 24, 24), 0.0025, np.array([0.9, 1.1, -1.3])
    solid = rng.random(shape) < 0.3
    packed = np.frombuffer(fileformat.pack_bits(solid), np.uint8)
    f = make_voxel_field(packed, shape, origin, size, "cpu")
    free = np.argwhere(~solid)
    cells = free[rng.integers(0, len(free), 200_000)]
    start = (origin + (cells + 0.05 + 0.9 * rng.random((len(cells), 3))) * size).astype(np.float32)
    step = (rng.normal(size=start.shape) * 3.0 * size).astype(np.float32)
    dt = 1e-3
    x_prev = wp.array(start, dtype=wp.vec3, device="cpu")
    x_new = wp.array(start + step, dtype=wp.vec3, device="cpu")
    v = wp.array(step / dt, dtype=wp.vec3, device="cpu")
    contacts, inside = wp.zeros(2, dtype=wp.int32, device="cpu"), wp.zeros(1, dtype=wp.int32, device="cpu")
    assert not np.any(solid[tuple(np.floor((start - origin) / size).astype(int).T)]), "starts must be free"
    wp.launch(ck.collide, dim=len(start), inputs=[x_prev, x_new, v, dt, f], outputs=[contacts], device="cpu")
    wp.launch(count_inside, dim=len(start), inputs=[x_new, f], outputs=[inside], device="cpu")
    assert contacts.numpy()[0] > 10_000, "too few steps reached a solid to test anything"
    assert inside.numpy()[0] == 0, f"{inside.numpy()[0]} of {len(start):,} steps ended inside a solid voxel"
    assert contacts.numpy()[1] == 0, f"{contacts.numpy()[1]} steps needed the rescue (their march missed a solid end)"


def test_a_particle_found_in_a_solid_voxel_is_moved_to_the_nearest_free_one_and_counted():
    """Whatever put it there (issue 4's open case), a particle starting a step in a solid voxel must not stay:
    it goes to the nearest free voxel centre, at rest, and the counter says so; one buried beyond the search stays
    and is counted again each step."""
    shape, size, origin = (12, 12, 12), 1.0 / 128, np.zeros(3)  # a voxel size float32 holds exactly
    solid = np.zeros(shape, bool)
    solid[:, :, 6:] = True  # a half-space of solid from the face z = 6 voxels up
    f = make_voxel_field(np.frombuffer(fileformat.pack_bits(solid), np.uint8), shape, origin, size, "cpu")
    # on the solid face (z = 6 voxels exactly: the voxel above counts, where the GPU run left one), half a voxel
    # in, and 5.5 voxels in (beyond the search)
    start = np.array([[2.995, 7.31, 6.0], [2.995, 7.31, 6.5], [2.995, 7.31, 11.5]], np.float32) * np.float32(size)
    velocity = np.full_like(start, 0.3)
    x_prev = wp.array(start, dtype=wp.vec3, device="cpu")
    x_new = wp.array(start + velocity * 0.01, dtype=wp.vec3, device="cpu")
    v = wp.array(velocity, dtype=wp.vec3, device="cpu")
    counters = wp.zeros(2, dtype=wp.int32, device="cpu")
    wp.launch(ck.collide, dim=3, inputs=[x_prev, x_new, v, 0.01, f], outputs=[counters], device="cpu")
    x, v = x_new.numpy(), v.numpy()
    nearest = np.array([2.5, 7.5, 5.5], np.float32) * np.float32(size)  # the centre of the free voxel below
    assert np.allclose(x[:2], nearest, atol=1e-7), f"moved to {x[:2]}, expected the free centre {nearest}"
    assert np.array_equal(x[2], start[2]), f"the buried particle moved to {x[2]}"
    assert not np.any(v), f"velocities after the rescue {v}"
    assert counters.numpy()[1] == 3 and counters.numpy()[0] == 0, f"counters [contacts, rescued] {counters.numpy()}"
