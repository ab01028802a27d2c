"""`voxelize show`: the picture has the asked size and shows the grid, the enclosed cavities are the ones the
refinement finds (and the paper's depth maps fill), the counts match the file, and bad input is a clear error."""

import json

import imageio.v2 as imageio
import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

import voxelizer
from cli.voxelize import main
from conftest import SCENES
from voxelizer.show import enclosed_free_regions

INNER = 0.5  # edge of the sealed void inside the unit cube [m]


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def hollow(tmp_path_factory):
    """A unit cube with a sealed cubic void: its mesh and its .vox files by both methods."""
    out = tmp_path_factory.mktemp("hollow")
    inner = trimesh.creation.box((INNER,) * 3)
    inner.invert()  # inward normals: the void's walls face into the void
    mesh = out / "hollow.obj"
    trimesh.util.concatenate([trimesh.creation.box((1.0, 1.0, 1.0)), inner]).export(mesh)
    files = {}
    for method in ("conservative", "paper"):
        files[method] = out / f"{method}.vox"
        result = run("mesh", mesh, "--resolution", 24, "--method", method, "-o", files[method], "--no-cache",
                     "--device", "cpu")
        assert result.exit_code == 0, result.output
    return mesh, files


def test_picture_has_the_asked_size_and_shows_the_grid(hollow, tmp_path):
    _, files = hollow
    out = tmp_path / "show.png"
    result = run("show", files["conservative"], "-o", out, "--size", "640x480")
    assert result.exit_code == 0, result.output
    image = imageio.imread(out)
    assert image.shape[:2] == (480, 640)
    assert image[..., :3].std() > 20, "the picture is blank"
    # the same file at another slice differs: the slice panel shows the grid, not a fixed drawing
    other = tmp_path / "edge.png"
    assert run("show", files["conservative"], "-o", other, "--size", "640x480", "--slice", 0).exit_code == 0
    assert np.count_nonzero(np.any(imageio.imread(other) != image, axis=-1)) > 1000


def test_the_sealed_void_is_found_by_the_refinement_and_filled_by_the_depth_maps(hollow):
    ours = voxelizer.load(hollow[1]["conservative"])
    labels, sizes = enclosed_free_regions(ours)
    assert len(sizes) == 1 and sizes[0] == np.count_nonzero(labels)
    centres = ours.spec.centres()[labels > 0]
    assert np.all(np.abs(centres) < INNER / 2), "every enclosed voxel lies inside the void"
    # the void's inner 8 voxels per side: (INNER / d - 2 boundary layers, rounded) ** 3 at least
    assert sizes[0] >= (round(INNER / ours.voxel_size) - 2) ** 3
    papers = voxelizer.load(hollow[1]["paper"])
    assert enclosed_free_regions(papers)[1] == [], "six depth maps see no void hidden from all faces"


def test_json_counts_match_the_file_and_the_mesh_section_is_drawn(hollow, tmp_path):
    mesh, files = hollow
    plain, outlined = tmp_path / "plain.png", tmp_path / "outlined.png"
    result = run("show", files["conservative"], "-o", plain, "--axis", "x", "--slice", "0.5", "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    grid = voxelizer.load(files["conservative"])
    assert summary["voxels"] == grid.spec.count and summary["shape"] == list(grid.shape)
    assert summary["boundary_voxels"] == int(grid.boundary.sum())
    assert summary["solid_voxels"] == int(grid.solid().sum()) == grid.spec.count - summary["free_voxels"]
    assert summary["enclosed_regions"] == 1 and summary["enclosed_free_voxels"] == summary["enclosed_region_voxels"][0]
    assert summary["slice"] == {"axis": "x", "index": 12, "world": pytest.approx(grid.origin[0] + 12.5 * grid.voxel_size)}
    assert summary["mesh_section_segments"] == 0
    result = run("show", files["conservative"], "-o", outlined, "--axis", "x", "--slice", "0.5", "--mesh", mesh, "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["mesh_section_segments"] >= 8, "two squares, at least 4 segments each"
    differ = np.any(imageio.imread(plain) != imageio.imread(outlined), axis=-1)
    assert np.count_nonzero(differ) > 100, "the section's outline shows"


def test_a_scene_outlines_its_placed_objects(tmp_path):
    vox = tmp_path / "dragon.vox"
    scene = SCENES / "dragon_box.toml"
    assert run("mesh", scene, "--resolution", 40, "-o", vox, "--no-cache", "--device", "cpu").exit_code == 0
    result = run("show", vox, "-o", tmp_path / "d.png", "--mesh", scene, "--slice", 0.5, "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["mesh_section_segments"] > 50


@pytest.mark.parametrize("case, args, code, message", [
    ("missing", [], 3, "no such file"),
    ("not a vox", [], 7, "not a .vox file"),
    ("size", ["--size", "640x"], 2, "expected WIDTHxHEIGHT"),
    ("size", ["--size", "10x10"], 2, "64-8192 pixels"),
    ("slice", ["--slice", "99"], 2, "24 voxels along z"),
    ("slice", ["--slice", "1.5"], 2, "fraction must lie in 0.0-1.0"),
    ("slice", ["--slice", "inf"], 2, "expected a voxel index 0-23 or a fraction"),
    ("mesh", ["--mesh", "{scenes}/tank_at_rest.toml"], 2, "the scene has no [[object]] to outline"),
    ("output", ["-o", "{tmp}/show.jpg"], 2, "allowed: .png"),
    ("mesh", ["--mesh", "{tmp}/absent.obj"], 3, "no such file"),
])
def test_bad_input_is_one_clear_line_and_writes_nothing(hollow, tmp_path, case, args, code, message):
    source = hollow[1]["conservative"]
    if case == "missing":
        source = tmp_path / "absent.vox"
    elif case == "not a vox":
        source = tmp_path / "text.vox"
        source.write_text("hello, not voxels\n" * 10)
    args = [a.replace("{tmp}", str(tmp_path)).replace("{scenes}", str(SCENES)) for a in args]
    out = tmp_path / "show.png"
    result = run("show", source, *(args if "-o" in args else ["-o", out, *args]))
    assert result.exit_code == code, result.output
    assert message in result.output and "Traceback" not in result.output
    assert len([line for line in result.output.splitlines() if line.startswith("error:")]) == 1
    assert not list(tmp_path.glob("*.png")) and not list(tmp_path.glob("*.jpg")) and not list(tmp_path.glob(".*"))


def test_a_solid_that_touches_no_border_is_not_an_enclosed_region():
    """Issue 16: with no solid voxel on the grid's border, the solid itself (label 0) was counted as a cavity."""
    solid = np.zeros((20, 20, 20), bool)
    solid[5:15, 5:15, 5:15] = True  # a block in the middle: no cavity
    assert enclosed_free_regions(None, solid)[1] == [], "a solid block encloses nothing"
    solid[8:12, 8:12, 8:12] = False  # hollow it: one sealed void of 4³ voxels
    labels, sizes = enclosed_free_regions(None, solid)
    assert sizes == [64], f"the void's size: {sizes}"
    assert (labels > 0).sum() == 64 and not (labels[solid] > 0).any(), "the labels mark the void, not the solid"
