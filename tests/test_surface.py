"""`simulate surface` on CPU: the surface of still water is a closed, flat-topped sheet at the water's height
enclosing the water's volume; every format reads back (meshio) with the same mesh; bad input is one clear line
and writes nothing."""

import json
import warnings

import meshio
import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from cli.simulate import main
from simulator.pipeline.run import run_scene
from simulator.output.runfile import open_run
from simulator.output.surface import SurfaceParams, reconstruct

SPACING = 0.02
TANK = f"""
[scene]
name = "tank"
particle_spacing = {SPACING}
domain = {{ min = [0.0, 0.0, 0.0], max = [0.4, 0.4, 0.2] }}
[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.3, 0.2]
[time]
end = 0.2
output_rate = 10.0
"""


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def tank_run(tmp_path_factory):
    """3,000 particles of still water, 0.3 m deep in a 0.4 × 0.2 m tank, 0.2 s on CPU (a few seconds)."""
    out = tmp_path_factory.mktemp("surface")
    (out / "tank.toml").write_text(TANK)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_scene(out / "tank.toml", output=out / "tank.h5", device="cpu", cache_directory=out / "cache")
    return out / "tank.h5"


def test_still_water_surface_is_closed_flat_at_the_water_height_and_holds_its_volume(tank_run, tmp_path):
    result = cli("surface", tank_run, "-o", tmp_path / "last.ply", "--frame", "-1", "--json")
    assert result.exit_code == 0, result.output
    mesh = meshio.read(tmp_path / "last.ply")
    surface = trimesh.Trimesh(mesh.points, mesh.cells_dict["triangle"], process=False)
    run = open_run(tank_run)
    positions = run.frame(run.frames - 1)["position"]
    volume = len(positions) * SPACING**3  # each particle stands for a lattice cell of water
    height = volume / (0.4 * 0.2)  # the water's height in the tank from its volume: 0.3 m
    assert surface.is_watertight, "the surface has holes"
    assert abs(surface.volume / volume - 1) < 0.05, f"encloses {surface.volume:.5f} m³, the water is {volume:.5f} m³"
    normals = mesh.point_data["ny"]
    away = np.all((mesh.points[:, [0, 2]] > SPACING) & (mesh.points[:, [0, 2]] < [0.4 - SPACING, 0.2 - SPACING]), axis=1)
    top = mesh.points[(normals > 0.9) & away, 1]
    assert len(top) > 100, f"only {len(top)} upward-facing vertices away from the walls"
    assert np.all(np.abs(top - height) < 0.5 * SPACING), \
        f"the top sheet spans {top.min():.4f}-{top.max():.4f} m, the water height is {height:.4f} m (± {SPACING / 2} m)"


@pytest.mark.parametrize("fmt", ["ply", "obj", "vtk"])
def test_every_format_reads_back_as_the_same_closed_mesh_with_outward_normals(tank_run, tmp_path, fmt):
    result = cli("surface", tank_run, "-o", tmp_path / f"s_{{frame}}.{fmt}", "--frames", "0:2", "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert [row["frame"] for row in summary["frames"]] == [0, 1]
    for row in summary["frames"]:
        mesh = meshio.read(row["file"])
        assert len(mesh.points) == row["vertices"] and len(mesh.cells_dict["triangle"]) == row["triangles"] > 0
        normals = mesh.point_data["obj:vn"] if fmt == "obj" else \
            np.column_stack([mesh.point_data[k] for k in ("nx", "ny", "nz")]) if fmt == "ply" else mesh.point_data["normals"]
        assert np.allclose(np.linalg.norm(normals, axis=1), 1, atol=1e-3)
        outward = np.einsum("ij,ij->i", normals, mesh.points - mesh.points.mean(axis=0)) > 0
        assert outward.mean() > 0.95, f"{1 - outward.mean():.1%} of the normals point inwards"
        if fmt != "obj":  # OBJ holds no scalars
            speed = mesh.point_data["speed"]
            assert np.all(np.isfinite(speed)) and speed.max() < 1.0  # still water


def test_particles_of_a_diverged_run_are_left_out_not_a_crash():
    spacing = 0.02
    block = np.stack(np.meshgrid(*[np.arange(6) * spacing] * 3, indexing="ij"), -1).reshape(-1, 3)
    positions = np.concatenate([block, [[np.nan, 0.0, 0.0], [np.inf, 1.0, 1.0]]])
    vertices, triangles, fields = reconstruct(positions, np.zeros_like(positions),
                                              SurfaceParams(spacing / 2, 2 * spacing, spacing / 4), 1000.0)
    assert np.all(np.isfinite(vertices)) and len(triangles) > 0
    assert vertices.max() < 6 * spacing, "a non-finite particle made it into the mesh"


@pytest.mark.parametrize("args, message", [
    (["--iso", "1.5"], "--iso 1.5: the colour field's level must lie between 0 and 1"),
    (["--cell-size", "0.5"], "--cell-size 0.5 m: must not exceed the kernel radius"),
    (["--kernel-radius", "0.005"], "--kernel-radius 0.005 m: must exceed the particle radius"),
    (["--smoothing", "-1"], "--smoothing -1: iterations must be 0 or more"),
    (["--frame", "7"], "--frame 7 is out of range: the run has 3 frames"),
    (["--frame", "-1", "--format", "ply", "-o", "{out}/x.obj"], "the file ends in .obj but the format is ply"),
])
def test_bad_input_is_one_clear_line_and_writes_nothing(tank_run, tmp_path, args, message):
    args = [a.replace("{out}", str(tmp_path)) for a in args]
    output = [] if "-o" in args else ["-o", tmp_path / "out"]
    result = cli("surface", tank_run, *output, *args)
    assert result.exit_code != 0 and message in result.output, result.output
    assert "Traceback" not in result.output
    assert not list(tmp_path.rglob("*.*")), "something was written"


def test_a_file_that_is_not_a_run_is_named(tmp_path):
    (tmp_path / "notes.h5").write_text("not hdf5")
    result = cli("surface", tmp_path / "notes.h5", "-o", tmp_path / "out")
    assert result.exit_code != 0 and "not an HDF5 file" in result.output, result.output
