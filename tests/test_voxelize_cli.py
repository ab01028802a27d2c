"""The `voxelize` command: its summary, the cache, and a clear error with its exit code for each user mistake."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import voxelizer
from cli.voxelize import main
from conftest import MESHES, SCENES

ROOT = Path(__file__).parent.parent
SMALL_MESH = MESHES / "glass.obj"


def run(*args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    return result


def run_json(*args):
    result = run(*args, "--json")
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_scene_to_file_then_cache_hit(tmp_path):
    out = tmp_path / "scene.vox"
    first = run_json("mesh", SCENES / "dragon_box.toml", "-o", out, "--cache-dir", tmp_path / "cache", "--device", "cpu")
    assert not first["cache_hit"] and out.is_file()
    assert first["voxel_size"] == pytest.approx(0.01)  # one voxel per particle spacing
    assert first["shape"] == [100, 120, 60]  # the scene's domain exactly
    assert first["solid_voxels"] >= first["boundary_voxels"] > 0
    assert first["file_bytes"] < first["raw_bytes"]
    second = run_json("mesh", SCENES / "dragon_box.toml", "--cache-dir", tmp_path / "cache", "--device", "cpu")
    assert second["cache_hit"] and second["scene_key"] == first["scene_key"]
    grid = voxelizer.load(out)
    assert int(grid.solid().sum()) == first["solid_voxels"]
    info = run("info", out, "--json")
    assert info.exit_code == 0 and json.loads(info.stdout)["scene_key"] == first["scene_key"]
    text = run("mesh", SCENES / "dragon_box.toml", "--cache-dir", tmp_path / "cache")
    assert text.exit_code == 0 and "cache hit" in text.stdout


def key_of(tmp_path, *args):
    return run_json("mesh", *args, "--cache-dir", tmp_path / "cache", "--device", "cpu")["scene_key"]


def test_every_input_that_matters_changes_the_key(tmp_path):
    mesh = tmp_path / "glass.obj"
    mesh.write_bytes(SMALL_MESH.read_bytes())
    base = key_of(tmp_path, mesh, "--resolution", "24")
    assert key_of(tmp_path, mesh, "--resolution", "24") == base
    assert key_of(tmp_path, mesh, "--resolution", "25") != base
    assert key_of(tmp_path, mesh, "--resolution", "24", "--method", "paper") != base
    mesh.write_bytes(SMALL_MESH.read_bytes() + b"\n# one more byte\n")
    assert key_of(tmp_path, mesh, "--resolution", "24") != base


def test_damaged_cache_file_is_rebuilt_with_a_warning(tmp_path):
    first = run_json("mesh", SMALL_MESH, "--resolution", "24", "--cache-dir", tmp_path, "--device", "cpu")
    cached = Path(first["path"])
    data = bytearray(cached.read_bytes())
    data[len(data) // 2] ^= 0xFF
    cached.write_bytes(bytes(data))
    result = run("mesh", SMALL_MESH, "--resolution", "24", "--cache-dir", tmp_path, "--device", "cpu", "--json")
    assert result.exit_code == 0
    assert "warning" in result.stderr and "damaged" in result.stderr
    assert not json.loads(result.stdout)["cache_hit"]
    voxelizer.load(cached)  # valid again


def test_two_processes_build_one_valid_file(tmp_path):
    command = [sys.executable, "-c", "from cli.voxelize import main; main()", "mesh", str(MESHES / "dragon_22k.ply"),
               "--resolution", "48", "--cache-dir", str(tmp_path), "--device", "cpu", "--json"]
    procs = [subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    outputs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1].decode() for o in outputs]
    summaries = [json.loads(o[0]) for o in outputs]
    assert sorted(s["cache_hit"] for s in summaries) == [False, True], "one builds, the other waits and reuses"
    assert len(list(tmp_path.glob("*.vox"))) == 1
    voxelizer.load(summaries[0]["path"])
    assert not list(tmp_path.glob("*.tmp"))


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


SCENE_HEAD = '[scene]\nparticle_spacing = 0.05\n[[object]]\nmesh = "{mesh}"\n'


@pytest.mark.parametrize("case, code, message", [
    ("missing", 3, "no such file"),
    ("unknown format", 3, "unknown mesh format"),
    ("empty", 4, "no triangles"),
    ("flat", 4, "flat"),
    ("nan", 4, "NaN"),
    ("too large", 5, "GiB"),
    ("unknown scene key", 6, "unknown key 'particle_spacin'"),
    ("bad scene value", 6, "particle_spacing = -1"),
    ("both grid options", 2, "not both"),
])
def test_bad_input_is_a_clear_error_and_writes_nothing(tmp_path, case, code, message):
    extra = []
    if case == "missing":
        source = tmp_path / "absent.obj"
    elif case == "unknown format":
        source = write(tmp_path, "mesh.notamesh", "hello")
    elif case == "empty":
        source = write(tmp_path, "empty.obj", "# no faces\nv 0 0 0\n")
    elif case == "flat":
        source = write(tmp_path, "flat.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    elif case == "nan":
        source = write(tmp_path, "nan.obj", "v 0 0 0\nv 1 0 0\nv 0 nan 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    elif case == "too large":
        source, extra = SMALL_MESH, ["--resolution", "200000"]
    elif case == "unknown scene key":
        source = write(tmp_path, "s.toml", SCENE_HEAD.format(mesh=SMALL_MESH).replace("particle_spacing", "particle_spacin"))
    elif case == "bad scene value":
        source = write(tmp_path, "s.toml", SCENE_HEAD.format(mesh=SMALL_MESH).replace("0.05", "-1"))
    else:
        source, extra = SMALL_MESH, ["--resolution", "10", "--voxel-size", "0.1"]
    out = tmp_path / "out" / "result.vox"
    result = run("mesh", source, "-o", out, "--cache-dir", tmp_path / "cache", "--device", "cpu", *extra)
    assert result.exit_code == code, result.output
    assert message in result.output
    assert "Traceback" not in result.output
    assert not out.exists()
    assert not list((tmp_path / "cache").glob("*.vox")) if (tmp_path / "cache").exists() else True


def test_info_names_a_damaged_file(tmp_path):
    run_json("mesh", SMALL_MESH, "--resolution", "16", "-o", tmp_path / "g.vox", "--cache-dir", tmp_path / "c",
             "--device", "cpu")
    data = bytearray((tmp_path / "g.vox").read_bytes())
    data[-40] ^= 1
    (tmp_path / "g.vox").write_bytes(bytes(data))
    result = run("info", tmp_path / "g.vox")
    assert result.exit_code == 7 and "checksum" in result.output


def test_help_lists_the_exit_codes():
    result = run("mesh", "--help")
    assert result.exit_code == 0 and "Exit codes" in result.output and "5 too large" in result.output


def test_paper_method_says_its_shell_has_gaps(tmp_path):
    result = run("mesh", MESHES / "dragon_22k.ply", "--resolution", "40", "--method", "paper", "--cache-dir", tmp_path,
                 "--device", "cpu", "--json")
    assert result.exit_code == 0
    assert "shell has gaps" in result.stderr and "--method conservative" in result.stderr
    assert json.loads(result.stdout)["shell_gap_voxels"] > 0
    ours = run("mesh", MESHES / "dragon_22k.ply", "--resolution", "40", "--cache-dir", tmp_path, "--device", "cpu")
    assert ours.exit_code == 0 and "gaps" not in ours.stderr


@pytest.mark.parametrize("device", ["cuda:7", "gpu"])
def test_a_device_this_machine_lacks_is_one_line_and_exit_2(tmp_path, device):
    """Issue 16: `--device cuda:1` on a machine without it ended in a 40-line traceback, exit 1. Checked before
    anything runs, in both command groups; nothing is written."""
    from cli.simulate import main as simulate_main

    out = tmp_path / "t.vox"
    result = CliRunner().invoke(main, ["mesh", str(MESHES / "teapot.obj"), "--device", device, "-o", str(out)])
    assert result.exit_code == 2, result.output
    assert f"--device {device}: not on this machine; present: cpu" in result.output and "Traceback" not in result.output
    assert not out.exists()
    run = tmp_path / "run.h5"
    result = CliRunner().invoke(simulate_main, ["scene", str(SCENES / "tank_at_rest.toml"), "--device", device,
                                                "-o", str(run)])
    assert result.exit_code == 2 and f"--device {device}: not on this machine" in result.output, result.output
    assert not run.exists()


def test_a_grid_over_the_31_bit_index_limit_is_refused_with_the_voxel_size_that_fits(monkeypatch):
    """Issue 16: a grid over 2³¹ voxels that fits in memory crashed inside Warp ("Array shapes must not exceed the
    maximum representable value of a signed 32-bit integer"); now exit 5's error, before anything is allocated."""
    from foundation.errors import ResourceError
    from voxelizer.grid import GridSpec
    from voxelizer.methods import MAX_ARRAY_ELEMENTS, check_memory

    from voxelizer import methods

    monkeypatch.setattr(methods, "available_host_memory", lambda: 2**50)  # memory is not what this checks
    spec = GridSpec((1300, 1300, 1300), (0.0, 0.0, 0.0), 0.001)  # 2.197e9 voxels
    with pytest.raises(ResourceError, match=r"more than the 2,147,483,647 one Warp array can index; use a voxel "
                                            r"size of at least 0.00101\d* m") as caught:
        check_memory(spec, "cpu")
    assert caught.value.exit_code == 5
    fits = float(str(caught.value).split("at least ")[1].split(" m")[0])
    assert (0.0013 / fits) ** 3 <= MAX_ARRAY_ELEMENTS, "the voxel size offered gives a grid that fits"


@pytest.mark.parametrize("suffix", ["obj", "ply", "stl", "off"])
def test_a_mesh_of_random_bytes_is_a_clear_error_that_blames_the_file(tmp_path, suffix):
    """Issue 16's harness: random bytes as an .obj blamed a missing Python module ("No module named
    'charset_normalizer'"). Exit 3, the file named, no module, no traceback."""
    path = tmp_path / f"noise.{suffix}"
    path.write_bytes(np.random.default_rng(7).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    result = run("mesh", path, "-o", tmp_path / "noise.vox")
    assert result.exit_code in (3, 4), result.output  # unreadable (3), or read and holding no triangles (4)
    assert str(path) in result.output and "module" not in result.output and "Traceback" not in result.output
    assert not (tmp_path / "noise.vox").exists()
