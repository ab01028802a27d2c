"""Issue 16's bad-input families, a corpus of our own: options, scene values, absurd work, grids, output paths.
Each case is refused with its exit code and one line naming the problem and what is allowed; no traceback, and
nothing written."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from cli.simulate import main as simulate
from cli.voxelize import main as voxelize

SCENE = """
[scene]
name = "small"
particle_spacing = 0.02
domain = { min = [0.0, 0.0, 0.0], max = [0.4, 0.3, 0.1] }

[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.1, 0.2, 0.1]

[time]
end = 0.2
"""

TETRAHEDRON = "v 0 0 0\nv R 0 0\nv 0 R 0\nv 0 0 R\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


@pytest.mark.parametrize("args, code, message", [
    (["--end-time", "nan"], 2, "nan is not allowed: a finite number > 0"),
    (["--end-time", "inf"], 2, "inf is not allowed: a finite number > 0"),
    (["--end-time", "-1"], 2, "-1 is not allowed: a finite number > 0"),
    (["--device", "nonsense"], 2, "--device nonsense: not on this machine"),
    (["--device", "cuda:99"], 2, "--device cuda:99: not on this machine"),
    (["--set", "physics.stiffness=1e30"], 6, "steps of dt = 3.2e-17 s, more than 1e+08"),
    (["--set", "time.dt=1e-12"], 6, "steps of dt = 1e-12 s, more than 1e+08"),
    (["--set", "time.output_rate=1e9"], 6, "200,000,000 frames, more than 100,000"),
    (["--set", "physics.smoothing_ratio=0.5"], 6, "smoothing_ratio = 0.5 is not a number above 1 and at most 5"),
    (["--set", "scene.name=a/b"], 6, "name = 'a/b' is not a name of 1-200 printable characters without /"),
    (["--set", "scene.particle_spacing=0.0005", "--set", "fluid.1.max=[0.4,0.3,0.1]"], 5,
     "particles, about"),
    (["--set", "scene.voxel_size=1e-9", "--set", "scene.domain={min=[0,0,0],max=[1e10,1e10,1e10]}"], 4,
     "cannot be resolved to voxels of 1e-09"),
    (["-o", "{tmp}/scene.toml/run.h5"], 2, "scene.toml is a file, not a folder"),
    (["-o", "{tmp}/" + "a" * 300 + ".h5"], 2, "bytes long; file systems allow 255"),
    (["-o", "{tmp}"], 2, "is a directory"),
])
def test_simulate_refuses_with_one_line(tmp_path, args, code, message, monkeypatch):
    monkeypatch.setattr("simulator.pipeline.run.PARTICLE_HOST_BYTES", 10**6)  # 4 M particles "need" 4 TB: refused here too
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE)
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    if "-o" not in args:
        args += ["-o", str(tmp_path / "run.h5")]
    before = set(tmp_path.iterdir())
    result = CliRunner().invoke(simulate, ["scene", str(scene), "--device", "cpu", "--cache-dir", str(tmp_path / "c"),
                                           *args])
    assert result.exit_code == code and message in result.output, f"exit {result.exit_code}: {result.output[-400:]}"
    assert "Traceback" not in result.output
    assert {p for p in tmp_path.iterdir() if p.name != "c"} == {p for p in before if p.name != "c"}, "nothing written"


def test_a_scene_nested_thousands_deep_is_a_scene_error(tmp_path):
    scene = tmp_path / "deep.toml"
    scene.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    result = CliRunner().invoke(simulate, ["scene", str(scene), "--device", "cpu", "-o", str(tmp_path / "r.h5")])
    assert result.exit_code == 6 and "nested too deeply" in result.output and "Traceback" not in result.output, \
        result.output[-400:]


@pytest.mark.parametrize("radius, args, code, message", [
    ("1", ["--voxel-size", "nan"], 2, "nan is not allowed"),
    ("1", ["--voxel-size", "inf"], 2, "inf is not allowed"),
    ("1e10", ["--voxel-size", "1e-9"], 4, "cannot be resolved to voxels of 1e-09"),
    ("1", ["--voxel-size", "1e-12"], 4, "cannot be resolved to voxels"),
    ("1", ["--voxel-size", "1e-6"], 5, "more than 80% of this machine's free memory"),
])
def test_voxelize_refuses_impossible_grids(tmp_path, radius, args, code, message):
    """A grid whose voxel count overflowed an integer was written (exit 0); one finer than float32 positions
    resolve was voxelized wrongly without a word."""
    mesh = tmp_path / "tetra.obj"
    mesh.write_text(TETRAHEDRON.replace("R", radius))
    out = tmp_path / "t.vox"
    result = CliRunner().invoke(voxelize, ["mesh", str(mesh), "-o", str(out), "--device", "cpu", "--no-cache", *args])
    assert result.exit_code == code and message in result.output and "Traceback" not in result.output, \
        f"exit {result.exit_code}: {result.output[-400:]}"
    assert not out.exists()


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    from simulator.pipeline.run import run_scene

    folder = tmp_path_factory.mktemp("run")
    (folder / "scene.toml").write_text(SCENE)
    run_scene(folder / "scene.toml", output=folder / "run.h5", device="cpu", cache_directory=folder / "c")
    return folder / "run.h5"


@pytest.mark.parametrize("command, target", [
    (["render", "{run}", "-o"], "{file}/x.png"),
    (["export", "{run}", "-o"], "{file}/x"),
    (["render", "{run}", "-o"], "{tmp}/" + "a" * 300 + ".png"),
])
def test_outputs_that_cannot_be_written_are_one_line(small_run, tmp_path, command, target):
    """Issue 16: an output path under an existing file, or a name too long, ended in OSError tracebacks."""
    (tmp_path / "file").write_text("a file, not a folder")
    fill = {"{run}": str(small_run), "{file}": str(tmp_path / "file"), "{tmp}": str(tmp_path)}
    args = [fill.get(a, a) for a in command] + [target.replace("{file}", fill["{file}"]).replace("{tmp}", str(tmp_path))]
    result = CliRunner().invoke(simulate, args)
    assert result.exit_code == 3 and result.output.startswith("error: ") and "Traceback" not in result.output, \
        f"exit {result.exit_code}: {result.output[-400:]}"


def test_a_movie_at_a_file_size_limit_says_so_and_leaves_nothing(small_run, tmp_path):
    import resource
    import subprocess
    import sys

    from conftest import ROOT_DIR

    out = tmp_path / "movie.gif"
    limit = 10_000
    done = subprocess.run([sys.executable, "-c", "from cli.simulate import main; main()", "render", str(small_run),
                           "--frames", "0:7", "-o", str(out)], cwd=ROOT_DIR, capture_output=True, text=True,
                          timeout=300, preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit)))
    assert done.returncode == 5 and "the disk is full or a file-size limit reached" in done.stderr, done.stderr[-500:]
    assert "Traceback" not in done.stderr, done.stderr[-800:]
    assert list(tmp_path.iterdir()) == [], "no partial movie left"


@pytest.mark.parametrize("args, message", [
    (["--end-time", "1e300", "--set", "time.output_rate=1e300"], "inf frames, more than 100,000"),
    (["--set", "time.end=1e308", "--set", "time.output_rate=1e10"], "inf frames, more than 100,000"),
    (["--set", "time.output_rate=1e-305", "--set", "time.dt=1e-5"], "holds inf steps"),
])
def test_absurd_times_are_scene_errors_not_overflows(tmp_path, args, message):
    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE)
    result = CliRunner().invoke(simulate, ["scene", str(scene), "--device", "cpu", "--cache-dir", str(tmp_path / "c"),
                                           "-o", str(tmp_path / "r.h5"), *args])
    assert result.exit_code == 6 and message in result.output and "Traceback" not in result.output, result.output


def test_a_second_run_on_a_file_being_written_is_refused(tmp_path):
    """Resuming (or overwriting) a file another simulate is still writing tore it: every frame was lost."""
    from simulator.pipeline.run import output_lock

    scene = tmp_path / "scene.toml"
    scene.write_text(SCENE)
    out = tmp_path / "r.h5"
    with output_lock(out):  # as a run in progress holds it
        result = CliRunner().invoke(simulate, ["scene", str(scene), "--device", "cpu", "-o", str(out), "--overwrite",
                                               "--cache-dir", str(tmp_path / "c")])
    assert result.exit_code == 2 and "is being written by another simulate run" in result.output, result.output
    assert not out.exists()
