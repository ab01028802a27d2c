"""The scene's objects beside the fluid: a run stores its placed meshes and its XDMF sidecar shows them as
static triangle grids; `simulate export --obstacles / --voxels` writes them as meshes that line up with the
voxel file; older runs fall back to the scene's meshes; bad input is one clear line."""

import json
import warnings
import xml.etree.ElementTree as ET

import h5py
import meshio
import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from cli.simulate import main
from simulator.output.obstacles import voxel_surface
from simulator.pipeline.run import run_scene
from simulator.output.runfile import open_run

VOXEL = 0.02
SCENE = f"""
[scene]
name = "obstacle"
particle_spacing = 0.03
voxel_size = {VOXEL}
domain = {{ min = [0.0, 0.0, 0.0], max = [0.6, 0.4, 0.2] }}
[[object]]
name = "block"
mesh = "box.obj"
rotate_deg = [0.0, 30.0, 0.0]
translate = [0.4, 0.06, 0.1]
[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.18, 0.3, 0.2]
[time]
end = 0.1
output_rate = 20.0
"""
BOX = (0.1, 0.12, 0.12)


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    """420 particles against a box turned 30° about y, 3 frames on CPU (a second)."""
    out = tmp_path_factory.mktemp("obstacles")
    trimesh.creation.box(BOX).export(out / "box.obj")
    (out / "scene.toml").write_text(SCENE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_scene(out / "scene.toml", output=out / "run.h5", device="cpu", cache_directory=out / "cache")
    return out / "run.h5"


def placed_box() -> trimesh.Trimesh:
    box = trimesh.creation.box(BOX)
    box.apply_transform(trimesh.transformations.rotation_matrix(np.radians(30), [0, 1, 0]))
    box.apply_translation([0.4, 0.06, 0.1])
    return box


def test_the_sidecar_shows_the_placed_mesh_as_a_grid_a_xdmf_reader_parses(run_file, tmp_path):
    root = ET.parse(run_file.with_suffix(".xmf")).getroot()
    (series,) = root.find("Domain").findall("Grid")
    frames = series.findall("Grid")  # each time: a spatial collection of the particles and the block
    assert len(frames) == open_run(run_file).frames
    for frame in frames:
        assert frame.get("CollectionType") == "Spatial" and frame.find("Time") is not None
        assert [g.get("Name") for g in frame.findall("Grid")] == ["fluid", "obstacle block"]
    obstacle = frames[-1].findall("Grid")[1]
    with h5py.File(run_file, "r") as f:
        for item in obstacle.iter("DataItem"):
            name, dataset = item.text.strip().split(":")
            assert name == run_file.name and f[dataset].shape == tuple(int(d) for d in item.get("Dimensions").split())
    # the grid as it stands, alone in a document beside the run: what an XDMF reader (meshio here) makes of it
    (tmp_path / run_file.name).symlink_to(run_file)
    (tmp_path / "alone.xmf").write_text('<?xml version="1.0"?><Xdmf Version="3.0"><Domain>'
                                        + ET.tostring(obstacle, encoding="unicode") + "</Domain></Xdmf>")
    mesh = meshio.read(tmp_path / "alone.xmf")
    read = trimesh.Trimesh(mesh.points, mesh.cells_dict["triangle"], process=False)
    expected = placed_box()
    assert read.is_watertight and read.volume == pytest.approx(expected.volume, rel=1e-5)
    assert np.allclose(read.bounds, expected.bounds, atol=1e-6)


def test_exported_obstacles_line_up_with_the_voxel_file(run_file, tmp_path):
    result = cli("export", run_file, "-o", tmp_path, "--obstacles", "--voxels", "--json")
    assert result.exit_code == 0, result.output
    files = {item["name"]: item["file"] for item in json.loads(result.output)["obstacles"]}
    assert sorted(files) == ["block", "voxels"]
    block, voxels = (meshio.read(files[name]).points for name in ("block", "voxels"))
    assert np.allclose(block.min(axis=0), placed_box().bounds[0], atol=1e-6)
    # the voxel boundary covers the placed mesh to within a voxel on every side (the domain floor cuts it at y = 0)
    lower, upper = block.min(axis=0), block.max(axis=0)
    lower[1] = max(lower[1], 0.0)
    assert np.all(np.abs(voxels.min(axis=0) - lower) <= VOXEL + 1e-6), (voxels.min(axis=0), lower)
    assert np.all(np.abs(voxels.max(axis=0) - upper) <= VOXEL + 1e-6), (voxels.max(axis=0), upper)


def test_the_voxel_surface_faces_free_space():
    solid = np.zeros((6, 5, 4), bool)
    solid[2:4, 1:3, 1:3] = True
    solid[:, 0, :] = True  # a floor on the grid's edge: its faces on the grid's bounds are left out

    class Grid:
        origin, voxel_size = (1.0, 2.0, 3.0), 0.5

        def solid(self):
            return solid

    vertices, triangles = voxel_surface(Grid())
    corners = vertices[triangles]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    centres = corners.mean(axis=1)

    def solid_at(points):
        index = np.floor((points - Grid.origin) / Grid.voxel_size).astype(int)
        inside = np.all((index >= 0) & (index < solid.shape), axis=1)
        return inside & solid[tuple(np.clip(index, 0, np.array(solid.shape) - 1).T)]

    assert np.all(solid_at(centres - 0.25 * normals)) and not np.any(solid_at(centres + 0.25 * normals))
    # the block of 2 × 2 × 2 voxels shows 24 faces minus the 4 it rests on, the floor its top 6 × 4 minus those 4;
    # the floor's sides and bottom lie on the grid's bounds
    assert len(triangles) == 2 * ((24 - 4) + (24 - 4))


def test_a_run_without_stored_obstacles_takes_its_scenes_meshes(run_file, tmp_path):
    old = tmp_path / "old.h5"
    old.write_bytes(run_file.read_bytes())
    with h5py.File(old, "a") as f:
        del f["obstacles"]
    result = cli("export", old, "-o", tmp_path / "out", "--obstacles", "--format", "obj", "--json")
    assert result.exit_code == 0, result.output
    mesh = meshio.read(json.loads(result.output)["obstacles"][0]["file"])
    assert np.allclose(mesh.points.min(axis=0), placed_box().bounds[0], atol=1e-6)


@pytest.mark.parametrize("args, message", [
    (["--obstacles", "-o", "{out}/x.ply"], "write one file per object into a folder"),
    (["--obstacles", "--frame", "0", "--format", "obj", "-o", "{out}"], "OBJ holds meshes, not point clouds"),
])
def test_bad_input_is_one_clear_line_and_writes_nothing(run_file, tmp_path, args, message):
    result = cli("export", run_file, *[a.replace("{out}", str(tmp_path)) for a in args])
    assert result.exit_code != 0 and message in result.output and "Traceback" not in result.output, result.output
    assert not list(tmp_path.iterdir())


def test_a_scene_without_objects_says_so(tmp_path):
    (tmp_path / "pool.toml").write_text(SCENE.split("[[object]]")[0] + "[[fluid]]" + SCENE.split("[[fluid]]")[1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_scene(tmp_path / "pool.toml", output=tmp_path / "pool.h5", device="cpu", cache_directory=tmp_path / "c")
    series = ET.parse(tmp_path / "pool.xmf").getroot().find("Domain/Grid")
    assert {g.get("GridType") for g in series.findall("Grid")} == {"Uniform"}, "no objects: frames as they were"
    result = cli("export", tmp_path / "pool.h5", "-o", tmp_path / "out", "--obstacles")
    assert result.exit_code != 0 and "the scene has no [[object]]" in result.output, result.output
