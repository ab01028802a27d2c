"""The labels plane made by the pipeline: each solid voxel names the part (scene object) it belongs to.

Boxes on a fixed 20³ grid (voxel 0.05 over the unit cube); no box face lies on a voxel plane, so a voxel is
inside a box exactly when its centre is.
"""

import numpy as np
import pytest
import trimesh

import voxelizer
from conftest import SCENES, write_mesh
from voxelizer import fileformat, geometry, labelling, pipeline, scene

UNIT = ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))


def box_part(tmp_path, lower, upper, name, fluid_inside=False):
    lower, upper = np.asarray(lower), np.asarray(upper)
    mesh = trimesh.creation.box(upper - lower, trimesh.transformations.translation_matrix((lower + upper) / 2))
    return geometry.Part(write_mesh(tmp_path, mesh, f"{name}.ply"), fluid_inside=fluid_inside)


def unit_grid(parts, method="conservative"):
    return pipeline.build_grid(pipeline.Request(tuple(parts), method, voxel_size=0.05, domain=UNIT, margin=0),
                               device="cpu")


def centres_inside(grid, lower, upper):
    centres = grid.spec.centres()
    return np.all((centres > lower) & (centres < upper), axis=-1)


def test_two_separate_boxes_get_their_own_labels(tmp_path, cpu):
    a, b = ((0.11, 0.12, 0.13), (0.42, 0.43, 0.44)), ((0.56, 0.57, 0.58), (0.87, 0.88, 0.89))
    part_a, part_b = box_part(tmp_path, *a, "a"), box_part(tmp_path, *b, "b")
    grid = unit_grid([part_a, part_b])
    assert grid.meta["label_count"] == 2 and grid.labels.dtype == np.uint8
    # each label is exactly what its part gives alone on the same grid
    assert np.array_equal(grid.labels == 1, unit_grid([part_a]).solid())
    assert np.array_equal(grid.labels == 2, unit_grid([part_b]).solid())
    assert np.all(grid.labels[centres_inside(grid, *a)] == 1) and np.all(grid.labels[centres_inside(grid, *b)] == 2)
    assert not grid.labels[~grid.solid()].any()
    assert np.all(grid.labels[grid.solid()] > 0)


@pytest.mark.parametrize("method", ["conservative", "paper"])
def test_overlap_goes_to_the_first_part_and_every_solid_voxel_is_labelled(tmp_path, cpu, method):
    a, b = ((0.11, 0.12, 0.13), (0.62, 0.63, 0.64)), ((0.36, 0.37, 0.38), (0.87, 0.88, 0.89))
    part_a, part_b = box_part(tmp_path, *a, "a"), box_part(tmp_path, *b, "b")
    alone = {part: unit_grid([part], method).solid() for part in (part_a, part_b)}
    for first, second in ((part_a, part_b), (part_b, part_a)):
        grid = unit_grid((first, second), method)
        solid = grid.solid()
        both = centres_inside(grid, *a) & centres_inside(grid, *b)
        assert both.any() and np.all(grid.labels[both] == 1)  # whichever part is named first
        # the first part takes all of its own solid, its shell included; the second what is left of its own
        assert np.all(grid.labels[solid & alone[first]] == 1)
        assert np.any(solid & ~alone[first] & alone[second])
        assert np.all(grid.labels[solid & ~alone[first] & alone[second]] == 2)
        assert np.all(grid.labels[solid] > 0) and not grid.labels[~solid].any()


def test_voxels_no_part_holds_alone_take_the_nearest_parts_label(tmp_path, cpu):
    """Six boxes around an empty centre cell: the paper method's three views all see material on both sides of
    the centre, so the union fills it although no box alone does."""
    edges = np.array([0.21, 0.41, 0.61, 0.81])
    parts = []
    for axis in range(3):
        for side in (0, 2):
            cell = np.array([1, 1, 1])
            cell[axis] = side
            parts.append(box_part(tmp_path, edges[cell], edges[cell + 1], f"box{len(parts)}"))
    grid = unit_grid(parts, "paper")
    alone = [unit_grid([part], "paper").solid() for part in parts]
    orphans = np.argwhere(grid.solid() & ~np.any(alone, axis=0))
    assert len(orphans) == grid.meta["counts"]["label_nearest_voxels"] > 0
    assert np.all(grid.labels[grid.solid()] > 0) and not grid.labels[~grid.solid()].any()
    for voxel in orphans:  # brute force: the label's part is (one of) the nearest
        distance = [np.min(np.linalg.norm(np.argwhere(own) - voxel, axis=1)) for own in alone]
        assert distance[grid.labels[tuple(voxel)] - 1] == pytest.approx(min(distance))


def test_a_tank_labels_the_solid_around_it(tmp_path, cpu):
    tank = ((0.11, 0.12, 0.13), (0.87, 0.88, 0.89))
    rock = ((0.41, 0.42, 0.43), (0.58, 0.59, 0.61))
    grid = unit_grid([box_part(tmp_path, *tank, "tank", fluid_inside=True), box_part(tmp_path, *rock, "rock")])
    outside_tank = ~centres_inside(grid, *tank)
    assert outside_tank.any() and np.all(grid.labels[outside_tank] == 1)
    assert np.all(grid.labels[centres_inside(grid, *rock)] == 2)
    water = ~grid.solid()
    assert water.any() and not grid.labels[water].any()  # the tank's inside is free, unlabelled
    assert np.all(grid.labels[grid.solid()] > 0)


def test_one_mesh_is_all_label_1(tmp_path, cpu):
    grid = unit_grid([box_part(tmp_path, (0.11, 0.12, 0.13), (0.62, 0.63, 0.64), "a")])
    assert grid.meta["label_count"] == 1
    assert np.array_equal(grid.labels, grid.solid().astype(np.uint8))


def test_a_scene_labels_its_objects_in_file_order(cpu):
    """The dragons stand at z = -0.75 (first [[object]]) and z = +0.75 (second)."""
    request = pipeline.request_for_scene(scene.load_geometry(SCENES / "dragons_dam_break.toml"), voxel_size=0.1)
    grid = pipeline.build_grid(request, device="cpu")
    z = grid.spec.centres()[..., 2]
    assert grid.meta["label_count"] == 2
    assert np.count_nonzero(grid.labels == 1) > 100 and np.all(z[grid.labels == 1] < 0)
    assert np.count_nonzero(grid.labels == 2) > 100 and np.all(z[grid.labels == 2] > 0)
    assert np.all(grid.labels[grid.solid()] > 0) and not grid.labels[~grid.solid()].any()


def test_the_cached_file_carries_the_labels(tmp_path, cpu):
    parts = (box_part(tmp_path, (0.11, 0.12, 0.13), (0.42, 0.43, 0.44), "a"),
             box_part(tmp_path, (0.56, 0.57, 0.58), (0.87, 0.88, 0.89), "b"))
    request = pipeline.Request(parts, voxel_size=0.05, domain=UNIT, margin=0)
    outcome = pipeline.voxelize(request, cache_directory=tmp_path / "cache", device="cpu")
    assert "labels" in outcome.summary["times_s"] and outcome.summary["label_count"] == 2
    loaded = voxelizer.load(outcome.path)
    assert np.array_equal(loaded.labels, pipeline.build_grid(request, device="cpu").labels)
    assert set(np.unique(loaded.labels)) == {0, 1, 2}


def test_the_format_version_is_in_the_key(tmp_path, monkeypatch):
    request = pipeline.Request((box_part(tmp_path, (0.1,) * 3, (0.4,) * 3, "a"),), voxel_size=0.05)
    key = pipeline.request_key(request)
    monkeypatch.setattr(fileformat, "FORMAT_VERSION", 1)
    assert pipeline.request_key(request) != key


def test_voxels_only_the_union_holds_take_the_nearest_label():
    labels = np.zeros((12, 5, 5), np.uint8)
    labels[1, 2, 2], labels[10, 2, 2] = 1, 2
    orphans = np.array([[3, 2, 2], [8, 2, 2], [9, 4, 4]])
    assert labelling.fill_nearest(labels, orphans) == 3
    assert labels[3, 2, 2] == 1 and labels[8, 2, 2] == 2 and labels[9, 4, 4] == 2


def test_the_nearest_label_is_found_beyond_the_first_window():
    labels = np.zeros((40, 3, 3), np.uint8)
    labels[0, 1, 1], labels[39, 1, 1] = 1, 2
    assert labelling.fill_nearest(labels, np.array([[15, 1, 1], [16, 1, 1], [25, 1, 1]])) == 3
    assert labels[15, 1, 1] == 1 and labels[16, 1, 1] == 1 and labels[25, 1, 1] == 2


def test_a_label_in_the_window_is_not_taken_when_a_nearer_one_lies_outside_it():
    """The first window around orphans 12 and 20 holds label 2 (at 22) but not label 1 (at 9), nearer to 12."""
    labels = np.zeros((40, 3, 3), np.uint8)
    labels[9, 1, 1], labels[22, 1, 1] = 1, 2
    labelling.fill_nearest(labels, np.array([[12, 1, 1], [20, 1, 1]]))
    assert labels[12, 1, 1] == 1 and labels[20, 1, 1] == 2


def test_nothing_to_take_a_label_from_leaves_orphans_at_0():
    labels = np.zeros((4, 4, 4), np.uint8)
    assert labelling.fill_nearest(labels, np.array([[1, 1, 1]])) == 0 and not labels.any()


def test_more_parts_than_labels_is_a_scene_error(tmp_path):
    from foundation.errors import SceneError

    part = box_part(tmp_path, (0.1,) * 3, (0.4,) * 3, "a")
    with pytest.raises(SceneError, match="at most 255"):
        pipeline.build(pipeline.Request((part,) * 256, voxel_size=0.05), device="cpu")


def test_info_names_the_files_format_and_labels(tmp_path, cpu):
    from click.testing import CliRunner

    from cli.voxelize import main
    from test_vox_file import FORMAT1_FILE

    old = CliRunner().invoke(main, ["info", str(FORMAT1_FILE)])
    assert old.exit_code == 0 and "format 1" in old.stdout and "no labels plane" in old.stdout
    request = pipeline.Request((box_part(tmp_path, (0.11,) * 3, (0.42,) * 3, "a"),
                                box_part(tmp_path, (0.56,) * 3, (0.87,) * 3, "b")), voxel_size=0.05)
    path = pipeline.voxelize(request, cache_directory=tmp_path / "cache", device="cpu").path
    new = CliRunner().invoke(main, ["info", str(path)])
    assert new.exit_code == 0 and "format 2" in new.stdout and "labels plane: 2 object(s)" in new.stdout
