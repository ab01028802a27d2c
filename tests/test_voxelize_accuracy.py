"""Voxelization against an exact inside/outside reference (libigl's winding number at voxel centres).

For each method the tests assert what it gets right and, for the paper's depth maps, where it fails.
"""

import functools

import manifold3d
import numpy as np
import pytest
import trimesh

from voxelizer import geometry
from conftest import (MESHES, leaks_from_outside, reference_inside, surface_distance, untouched_surface_points,
                      voxelize_file, write_mesh)

RESOLUTION = 56
CLOSED = ["dragon_22k.ply", "armadillo_86k.obj", "rocker-arm.obj", "glass.obj", "sealed_void"]


def sealed_void_mesh() -> trimesh.Trimesh:
    """A 2 m cube with a sealed 1 m cubic void off its centre: invisible from all six faces."""
    outer = manifold3d.Manifold.cube((2.0, 2.0, 2.0), center=True)
    void = manifold3d.Manifold.cube((1.0, 1.0, 1.0), center=True).translate((0.13, -0.07, 0.11))
    out = (outer - void).to_mesh64()
    return trimesh.Trimesh(out.vert_properties[:, :3], out.tri_verts, process=False)


@functools.cache
def case(name: str, method: str, tmp_root: str):
    """(grid, vertices, faces, reference inside at voxel centres) for a closed test mesh."""
    from pathlib import Path

    if name == "sealed_void":
        mesh = sealed_void_mesh()
        path = write_mesh(Path(tmp_root), mesh, "sealed_void.ply")
    else:
        path = MESHES / name
        mesh = geometry.read_mesh(path)
    assert mesh.is_watertight, f"{name} must be closed for this reference"
    grid = voxelize_file(path, method, resolution=RESOLUTION)
    inside = reference_inside(mesh.vertices, mesh.faces, grid.spec.centres()).reshape(grid.shape)
    return grid, np.asarray(mesh.vertices), np.asarray(mesh.faces), inside


@pytest.fixture(scope="module")
def tmp_root(tmp_path_factory):
    return str(tmp_path_factory.mktemp("meshes"))


@pytest.mark.parametrize("name", CLOSED)
def test_no_wrong_voxel_farther_than_one_voxel_from_the_surface(name, tmp_root):
    grid, vertices, faces, inside = case(name, "conservative", tmp_root)
    solid = grid.solid()
    assert np.count_nonzero(inside & ~solid) == 0, "voxels inside the mesh must all be solid"
    wrong = np.argwhere(solid != inside)
    centres = grid.spec.centres()[tuple(wrong.T)]
    far = surface_distance(vertices, faces, centres) > grid.voxel_size
    assert np.count_nonzero(far) == 0, f"{np.count_nonzero(far)} of {len(wrong)} wrong voxels lie > 1 voxel from the surface"
    interior_outside = grid.interior & ~inside
    assert np.count_nonzero(interior_outside) == 0, "interior voxels must have their centre inside"


@pytest.mark.parametrize("name", CLOSED)
def test_shell_is_conservative_and_leak_free(name, tmp_root):
    grid, vertices, faces, inside = case(name, "conservative", tmp_root)
    assert untouched_surface_points(grid, vertices, faces) == 0, "a surface point lies in a non-boundary voxel"
    assert leaks_from_outside(grid.boundary, inside) == 0, "a flood fill from outside reached an inside voxel"
    assert grid.meta["counts"]["shell_gap_voxels"] == 0, "the tool's own gap check must agree"


def test_sealed_void_is_found_and_left_empty(tmp_root):
    grid, _, _, inside = case("sealed_void", "conservative", tmp_root)
    void_centre = np.floor((np.array([0.13, -0.07, 0.11]) - grid.origin) / grid.voxel_size).astype(int)
    assert not inside[tuple(void_centre)]
    assert not grid.solid()[tuple(void_centre)], "the sealed void must not be filled"


def test_paper_method_fills_the_sealed_void(tmp_root):
    grid, _, _, inside = case("sealed_void", "paper", tmp_root)
    void = ~inside
    void[[0, -1], :, :] = void[:, [0, -1], :] = void[:, :, [0, -1]] = False
    from scipy import ndimage

    labels, _ = ndimage.label(~inside)
    centre = np.floor((np.array([0.13, -0.07, 0.11]) - grid.origin) / grid.voxel_size).astype(int)
    cavity = labels == labels[tuple(centre)]
    filled = np.count_nonzero(cavity & grid.solid()) / np.count_nonzero(cavity)
    assert filled == 1.0, f"the paper's depth maps cannot see the void; expected it filled, got {filled:.1%}"


@pytest.mark.parametrize("name", ["dragon_22k.ply", "armadillo_86k.obj"])
def test_paper_method_misses_grazing_surfaces(name, tmp_root):
    paper, vertices, faces, inside = case(name, "paper", tmp_root)
    ours, *_ = case(name, "conservative", tmp_root)
    missed = untouched_surface_points(paper, vertices, faces)
    leaks = leaks_from_outside(paper.boundary, inside)
    # The six depth maps mark one voxel per column and face; slanted surfaces fall between columns.
    assert missed > 1000, f"expected the depth maps to miss grazing surfaces, missed only {missed} of 200000 points"
    assert leaks > 0, "expected a flood fill to leak through the paper's shell"
    assert np.count_nonzero(paper.boundary) < np.count_nonzero(ours.boundary)
    assert paper.meta["counts"]["shell_gap_voxels"] > 0, "the tool must report the paper method's gaps"


@pytest.mark.parametrize("name", ["dragon_22k.ply", "armadillo_86k.obj"])
def test_paper_method_interior_is_the_six_view_hull(name, tmp_root):
    """Its inside is where all three axis spans agree: it never drops an inside voxel, it adds concavities."""
    paper, _, _, inside = case(name, "paper", tmp_root)
    assert np.count_nonzero(inside & ~paper.solid()) == 0
    assert np.count_nonzero(paper.interior & ~inside) > 0
