"""Cases whose exact voxels are known by hand: aligned faces, sub-voxel plates, unions, flipped faces."""

import numpy as np
import pytest
import trimesh

from conftest import leaks_from_outside, voxelize_file, write_mesh

D = 0.25  # a power of two: voxel planes and mesh coordinates are exact in binary
PLATE_WINDOW = ((-0.6, -0.6, -0.6), (0.6, 0.6, 0.6))  # inside the plate's outline


def box_mesh(lower, upper) -> trimesh.Trimesh:
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    box = trimesh.creation.box(extents=upper - lower)
    box.apply_translation((lower + upper) / 2)
    return box


def expected_box(shape, origin, lower, upper):
    """Voxels whose centre lies inside [lower, upper], and the outermost layer of them."""
    centres = [origin[a] + (np.arange(shape[a]) + 0.5) * D for a in range(3)]
    inside_axis = [(c > lower[a]) & (c < upper[a]) for a, c in enumerate(centres)]
    solid = inside_axis[0][:, None, None] & inside_axis[1][None, :, None] & inside_axis[2][None, None, :]
    core = np.zeros_like(solid)
    core[1:-1, 1:-1, 1:-1] = solid[1:-1, 1:-1, 1:-1] & solid[:-2, 1:-1, 1:-1] & solid[2:, 1:-1, 1:-1] \
        & solid[1:-1, :-2, 1:-1] & solid[1:-1, 2:, 1:-1] & solid[1:-1, 1:-1, :-2] & solid[1:-1, 1:-1, 2:]
    return solid, solid & ~core


@pytest.mark.parametrize("method", ["conservative", "paper"])
@pytest.mark.parametrize("upper", [(1.0, 1.0, 1.0), (1.0, 2.0, 0.5)], ids=["cube", "non-cubic"])
def test_box_on_voxel_planes_is_exact(tmp_path, method, upper):
    lower = (-1.0, -0.5, -1.5)
    path = write_mesh(tmp_path, box_mesh(lower, upper))
    domain = ((-2.0, -1.5, -2.0), (2.0, 2.5, 1.0))  # non-cubic grid, margins of whole voxels
    grid = voxelize_file(path, method, voxel_size=D, domain=domain, margin=0)
    assert grid.shape == (16, 16, 12)
    solid, shell = expected_box(grid.shape, grid.origin, lower, upper)
    assert np.array_equal(grid.solid(), solid), f"{np.count_nonzero(grid.solid() != solid)} voxels off"
    assert np.array_equal(grid.boundary, shell), f"{np.count_nonzero(grid.boundary != shell)} boundary voxels off"


def test_plate_thinner_than_a_voxel_is_a_closed_shell(tmp_path):
    # 0.3 voxels thick, tilted so that it grazes the voxel planes
    plate = box_mesh((-1.0, -1.0, -0.3 * D / 4), (1.0, 1.0, 0.3 * D / 4))
    plate.apply_transform(trimesh.transformations.rotation_matrix(0.3, (1, 0.2, 0)))
    path = write_mesh(tmp_path, plate)
    grid = voxelize_file(path, voxel_size=D / 2, domain=PLATE_WINDOW, margin=0)  # the plate cuts the whole grid
    from scipy import ndimage

    labels, count = ndimage.label(~grid.boundary, structure=np.ones((3, 3, 3), bool))
    assert count == 2, f"the plate must split the free voxels into the two sides, found {count} regions"


def test_paper_method_leaves_gaps_in_a_thin_tilted_plate(tmp_path):
    plate = box_mesh((-1.0, -1.0, -0.3 * D / 4), (1.0, 1.0, 0.3 * D / 4))
    plate.apply_transform(trimesh.transformations.rotation_matrix(1.2, (1, 0.2, 0)))  # steep: grazing columns
    path = write_mesh(tmp_path, plate)
    grid = voxelize_file(path, "paper", voxel_size=D / 2, domain=PLATE_WINDOW, margin=0)
    from scipy import ndimage

    _, count = ndimage.label(~grid.boundary, structure=np.ones((3, 3, 3), bool))
    assert count == 1, f"expected the depth maps to leave a gap a particle can cross, found {count} regions"


def test_two_overlapping_cubes_are_their_union(tmp_path):
    a, b = ((-1.0, -1.0, -1.0), (0.5, 0.5, 0.5)), ((-0.5, -0.5, -0.5), (1.0, 1.0, 1.0))
    both = trimesh.util.concatenate([box_mesh(*a), box_mesh(*b)])
    path = write_mesh(tmp_path, both)
    grid = voxelize_file(path, voxel_size=D, domain=((-1.5,) * 3, (1.5,) * 3), margin=0)
    solid_a, _ = expected_box(grid.shape, grid.origin, *a)
    solid_b, _ = expected_box(grid.shape, grid.origin, *b)
    union = solid_a | solid_b
    assert np.array_equal(grid.solid(), union)
    # the union's surface only: no boundary along the faces buried inside the other cube
    from scipy import ndimage

    buried = ndimage.binary_erosion(union, structure=np.ones((3, 3, 3), bool))  # all 26 neighbours solid
    assert np.count_nonzero(grid.boundary & buried) == 0
    assert np.count_nonzero(grid.boundary) > 0


@pytest.mark.parametrize("flip", ["some", "all"])
def test_flipped_faces_give_the_same_voxels(tmp_path, flip):
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    reference = voxelize_file(write_mesh(tmp_path, mesh, "ok.ply"), voxel_size=0.1)
    faces = mesh.faces.copy()
    chosen = np.random.default_rng(3).random(len(faces)) < 0.3 if flip == "some" else np.ones(len(faces), bool)
    faces[chosen] = faces[chosen][:, ::-1]
    flipped = trimesh.Trimesh(mesh.vertices, faces, process=False)
    grid = voxelize_file(write_mesh(tmp_path, flipped, "flipped.ply"), voxel_size=0.1)
    assert np.array_equal(grid.solid(), reference.solid())
    assert np.array_equal(grid.boundary, reference.boundary)


def test_open_mesh_still_voxelizes_and_reports_what_it_could_not_decide(tmp_path):
    from conftest import MESHES

    grid = voxelize_file(MESHES / "bunny_zipper_res2.ply", resolution=40)
    part = grid.meta["repair"]["parts"][0]
    assert part["open_edges"] > 0 and not part["closed_solid"]
    assert np.count_nonzero(grid.boundary) > 0
    assert "undecided_voxels" in grid.meta["counts"]
    # the body is still solid where the three axes agree: most of the bunny's box is decided inside or out
    assert np.count_nonzero(grid.interior) > 0.5 * np.count_nonzero(grid.boundary)


def test_teapot_open_surfaces_become_boundary(tmp_path):
    from conftest import MESHES, untouched_surface_points
    from voxelizer import geometry

    mesh = geometry.read_mesh(MESHES / "teapot.obj")
    grid = voxelize_file(MESHES / "teapot.obj", resolution=48)
    assert untouched_surface_points(grid, np.asarray(mesh.vertices), np.asarray(mesh.faces)) == 0
    assert leaks_from_outside(grid.boundary, np.zeros(grid.shape, bool)) == 0
