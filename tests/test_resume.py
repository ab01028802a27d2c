"""Issue 16: `simulate scene --resume` continues a run from its last complete frame, and the continued file equals
the uninterrupted run's, dataset for dataset, bit for bit on the CPU: after a run cut short by --end-time, after
SIGKILL at random frames (the torn last frame cut off), and in a sweep's interrupted case. Refusals lose nothing."""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from cli.simulate import main
from conftest import ROOT_DIR
from simulator.pipeline.run import run_scene

#: 250 particles, 50 frames with a probe and a gauge: each run takes about a second on the CPU
SCENE = """
[scene]
name = "small_dam"
particle_spacing = 0.02
domain = { min = [0.0, 0.0, 0.0], max = [0.4, 0.3, 0.1] }

[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.1, 0.2, 0.1]

[physics]
density = "DENSITY"

[[probe]]
name = "corner"
point = [0.05, 0.03, 0.05]

[[gauge]]
name = "wall"
start = [0.39, 0.0, 0.05]
end = [0.39, 0.3, 0.05]

[time]
end = 0.5
output_rate = 100.0
"""


def write_scene(tmp_path, density="continuity"):
    path = tmp_path / "small_dam.toml"
    path.write_text(SCENE.replace("DENSITY", density))
    return path


def differences(a_path, b_path) -> list:
    """Datasets of a that b lacks or holds with other shapes or values (NaN equal to NaN)."""
    found = []
    with h5py.File(a_path, "r") as a, h5py.File(b_path, "r") as b:
        def visit(name, item):
            if not isinstance(item, h5py.Dataset):
                return
            if name not in b:
                found.append(f"{name}: missing")
                return
            x, y = item[()], b[name][()]
            if x.shape != y.shape:
                found.append(f"{name}: shape {x.shape} vs {y.shape}")
            elif not np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
                found.append(f"{name}: max |Δ| {np.nanmax(np.abs(np.asarray(x, float) - y)):.3g}")
        a.visititems(visit)
    return found


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    directory = tmp_path_factory.mktemp("whole")
    runs = {}
    for neighbors, density in (("sorted", "continuity"), ("linked", "summation")):
        out = directory / f"{neighbors}-{density}.h5"
        run_scene(write_scene(directory, density), output=out, device="cpu", neighbors=neighbors,
                  cache_directory=directory / "cache")
        runs[neighbors, density] = out
    return runs


@pytest.mark.parametrize("neighbors,density", [("sorted", "continuity"), ("linked", "summation")])
def test_a_run_cut_short_and_resumed_equals_the_uninterrupted_run(tmp_path, uninterrupted, neighbors, density):
    scene = write_scene(tmp_path, density)
    out = tmp_path / "resumed.h5"
    first = run_scene(scene, output=out, end_time=0.17, device="cpu", neighbors=neighbors,
                      cache_directory=tmp_path / "cache")
    assert first["frames"] == 17
    second = run_scene(scene, output=out, device="cpu", neighbors=neighbors, cache_directory=tmp_path / "cache",
                       resume=True, overwrite=False)
    assert second["resumed_from"] == 17 and second["frames"] == 50, second
    found = differences(uninterrupted[neighbors, density], out)
    assert not found, f"the resumed run differs from the uninterrupted one in {len(found)} datasets: {found[:6]}"
    whole = run_scene(scene, output=tmp_path / "again.h5", device="cpu", neighbors=neighbors,
                      cache_directory=tmp_path / "cache")
    for key in ("max_compression", "max_expansion", "energy_gain", "energy_change", "wall_contacts", "steps"):
        assert second[key] == whole[key], f"summary {key}: resumed {second[key]} vs uninterrupted {whole[key]}"


def frames_complete(path) -> int:
    try:
        with h5py.File(path, "r", locking=False) as f:
            return int(f.attrs.get("frames_complete", 0))
    except (OSError, KeyError):
        return 0


def test_a_run_killed_at_random_frames_resumes_to_the_uninterrupted_run(tmp_path, uninterrupted):
    seed = random.randrange(10**6)
    kill_after = sorted(random.Random(seed).sample(range(2, 45), 2))
    scene = write_scene(tmp_path)
    out = tmp_path / "killed.h5"
    command = [sys.executable, "-c", "from cli.simulate import main; main()", "scene", str(scene), "-o", str(out),
               "--device", "cpu", "--cache-dir", str(tmp_path / "cache"), "--quiet"]
    killed_at = []
    for attempt, frames in enumerate(kill_after):
        extra = ["--resume"] if attempt else []
        proc = subprocess.Popen(command + extra, cwd=ROOT_DIR, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.time() + 120
        while proc.poll() is None and time.time() < deadline and frames_complete(out) < frames:
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        killed_at.append(frames_complete(out))
    where = f"seed {seed}: killed after frames {killed_at} (aimed at {kill_after})"
    assert killed_at[-1] < 50, f"{where}: the run finished before it could be killed"
    done = subprocess.run(command + ["--resume"], cwd=ROOT_DIR, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{where}: resume failed: {done.stderr[-800:]}"
    found = differences(uninterrupted["sorted", "continuity"], out)
    assert not found, f"{where}: the resumed run differs in {len(found)} datasets: {found[:6]}"


def test_resume_refusals_name_the_cause_and_keep_the_file(tmp_path):
    scene = write_scene(tmp_path)
    out = tmp_path / "run.h5"
    base = ["scene", str(scene), "-o", str(out), "--device", "cpu", "--cache-dir", str(tmp_path / "cache"), "--quiet"]
    runner = CliRunner()
    missing = runner.invoke(main, base + ["--resume"])
    assert missing.exit_code == 2 and "does not exist (no run to continue)" in missing.output, missing.output
    assert not out.exists()
    assert runner.invoke(main, base + ["--end-time", "0.05"]).exit_code == 0
    stamp = out.stat().st_mtime_ns
    both = runner.invoke(main, base + ["--resume", "--overwrite"])
    assert both.exit_code == 2 and "not both" in both.output, both.output
    other = runner.invoke(main, base + ["--resume", "--set", "physics.viscosity=0.002"])
    assert other.exit_code == 2 and "was made from another scene" in other.output \
        and "viscosity" in other.output and "Traceback" not in other.output, other.output
    two = ["--set", "physics.viscosity=0.002", "--set", "time.output_rate=50"]
    assert runner.invoke(main, base + ["--overwrite", "--end-time", "0.04", *two]).exit_code == 0
    swapped = runner.invoke(main, base + ["--resume", "--end-time", "0.08", *two[2:], *two[:2]])
    assert swapped.exit_code == 0 and "resumed" in swapped.output, f"the same --set in another order: {swapped.output}"
    assert runner.invoke(main, base + ["--overwrite", "--end-time", "0.05"]).exit_code == 0
    stamp = out.stat().st_mtime_ns
    linked = runner.invoke(main, base + ["--resume", "--neighbors", "linked"])
    assert linked.exit_code == 2 and "ran with --neighbors sorted, not linked" in linked.output, linked.output
    assert out.stat().st_mtime_ns == stamp, "a refused resume must leave the run's file as it was"
    import shutil

    shutil.copy(out, tmp_path / "before.h5")
    finished = runner.invoke(main, base + ["--resume", "--end-time", "0.05"])
    assert finished.exit_code == 0 and "nothing to do" in finished.output, finished.output
    found = differences(tmp_path / "before.h5", out) + differences(out, tmp_path / "before.h5")
    assert not found, f"a resume with nothing to do changed the run: {found[:4]}"
    with h5py.File(out, "a") as f:  # a run written before resume existed
        del f["particles/fluid/solver_order"]
    old = runner.invoke(main, base + ["--resume"])
    assert old.exit_code == 2 and "lacks /particles/fluid/solver_order" in old.output, old.output


def test_a_full_disk_stops_the_run_with_its_frames_readable_and_resume_finishes_it(tmp_path, uninterrupted):
    """Issue 16: at a file-size limit the run printed a traceback, then segfaulted, and left an .h5 no tool could
    open. Now it stops before a frame that may not fit (exit 5, saying so), every frame before readable, and
    --resume finishes it once there is room."""
    import resource

    scene = write_scene(tmp_path)
    out = tmp_path / "full.h5"
    command = [sys.executable, "-c", "from cli.simulate import main; main()", "scene", str(scene), "-o", str(out),
               "--device", "cpu", "--cache-dir", str(tmp_path / "cache"), "--quiet"]
    limit = 1_000_000
    capped = subprocess.run(command, cwd=ROOT_DIR, capture_output=True, text=True, timeout=300,
                            preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit)))
    assert capped.returncode == 5, f"exit {capped.returncode}: {capped.stderr[-600:]}"
    assert "the disk is full or the file-size limit reached" in capped.stderr and "Traceback" not in capped.stderr, \
        capped.stderr[-600:]
    with h5py.File(out, "r") as f:
        kept = int(f.attrs["frames_complete"])
        positions = f["particles/fluid/position/value"][:kept]
    assert 2 <= kept < 50 and np.all(np.isfinite(positions)), f"{kept} frames kept of 50"
    assert f"frames 0-{kept - 1} are kept" in capped.stderr, capped.stderr[-400:]
    done = subprocess.run(command + ["--resume"], cwd=ROOT_DIR, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-600:]
    found = differences(uninterrupted["sorted", "continuity"], out)
    assert not found, f"stopped after {kept} frames, resumed: differs in {len(found)} datasets: {found[:6]}"
