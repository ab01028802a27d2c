"""`simulate batch` on CPU: sweep files expand and fail clearly, cases run on a local Dask cluster, an interrupted
sweep resumes (finished cases are not rerun, the interrupted one is), two workers voxelize a shared uncached scene
once, and a failing case is recorded while the others finish. Cases are tiny tanks at rest (≤ 400 particles)."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import h5py
import pytest
from click.testing import CliRunner

from cli.simulate import main
from conftest import ROOT_DIR, SCENES
from simulator.batch import runner as batch, pool
from simulator.batch.sweep import case_hash, expand_range, load_sweep
from simulator.config import load_scene

TANK = SCENES / "tank_at_rest.toml"


def write_sweep(path, parameters, fixed=None, base=TANK):
    """A sweep file over `base`: parameters {key: TOML text of its values}, fixed {key: TOML value}."""
    defaults = {"scene.particle_spacing": "0.05", "time.end": "0.05"}
    fixed = {**{k: v for k, v in defaults.items() if k not in parameters}, **(fixed or {})}
    lines = ["[sweep]", f'base = "{base}"', "[set]", *[f'"{k}" = {v}' for k, v in fixed.items()], "[parameters]",
             *[f'"{k}" = {v}' for k, v in parameters.items()]]
    path.write_text("\n".join(lines) + "\n")
    return path


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """Compile Warp's CPU kernels once in this process (a fresh CI machine has none cached), so that the worker
    processes only load them; this also runs one case in-process, as a job-array task does."""
    out = tmp_path_factory.mktemp("warm")
    sweep = load_sweep(write_sweep(out / "warm.toml", {"physics.viscosity": "[1e-3]"}))
    result = batch.run_sweep(sweep, out / "runs", only=[0], device="cpu", cache_directory=out / "cache")
    assert result.counts["done"] == 1, result.rows
    return out


@pytest.fixture(scope="module")
def cluster(warm):
    """A local Dask cluster of two single-threaded worker processes, shared by the tests (as --scheduler)."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      env={"CUDA_VISIBLE_DEVICES": ""}) as c:
        yield c.scheduler_address


def test_four_case_sweep_on_a_local_cluster(tmp_path, cluster):
    sweep = load_sweep(write_sweep(tmp_path / "s.toml", {"scene.particle_spacing": "[0.04, 0.05]",
                                                         "physics.viscosity": "[1e-3, 1e-2]"}))
    result = batch.run_sweep(sweep, tmp_path / "runs", scheduler=cluster, device="cpu", cache_directory=tmp_path / "c")
    assert result.exit_code == 0
    assert result.counts == {"cases": 4, "reused": 0, "done": 4, "failed": 0, "pending": 0}
    with open(result.csv_path) as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["done"] * 4
    assert len({r["case"] for r in rows}) == len({r["output"] for r in rows}) == 4
    assert json.loads(result.json_path.read_text())["counts"]["done"] == 4
    for row, case in zip(rows, sweep.cases):
        assert float(row["scene.particle_spacing"]) == case.values["scene.particle_spacing"]
        assert float(row["steps_per_s"]) > 0 and int(row["inside_solid"]) == 0
        with h5py.File(row["output"], "r") as f:  # each output holds its own case's parameters
            params = json.loads(f["parameters"].attrs["parameters"])
            assert params["spacing"] == case.values["scene.particle_spacing"]
            assert params["viscosity"] == case.values["physics.viscosity"]
            assert f["particles/fluid/position/value"].shape == (2, int(row["particles"]), 3)
            assert "physics.viscosity" in f["parameters"].attrs["scene_text"]  # the resolved scene, not the base


def test_two_workers_share_one_uncached_scene(tmp_path, cluster):
    """Two cases of one static scene start at once on an empty cache: one voxelizes (the dragon: ~0.3 s of mesh
    repair and voxelization, far longer than the two tasks' start apart), the other waits for its file."""
    sweep = load_sweep(write_sweep(tmp_path / "s.toml", {"physics.viscosity": "[1e-3, 2e-3]"},
                                   base=SCENES / "dragon_box.toml"))
    result = batch.run_sweep(sweep, tmp_path / "runs", scheduler=cluster, device="cpu", cache_directory=tmp_path / "c")
    assert result.counts["done"] == 2
    records = [batch.read_marker(tmp_path / "runs" / case.case_id) for case in sweep.cases]
    assert sorted(r["summary"]["vox_from_cache"] for r in records) == [False, True]
    assert {r["worker"] for r in records} == {0, 1} or len({r["pid"] for r in records}) == 2
    first, second = sorted(records, key=lambda r: r["started_at"])
    assert second["started_at"] < first["finished_at"], "the two cases should have run at the same time"
    assert len(list((tmp_path / "c").glob("*.vox"))) == 1


def test_failed_case_is_recorded_and_the_others_finish(tmp_path):
    """On the embedded local pool (--workers 2): a fixed dt far over the CFL limit diverges; the other case runs,
    the summary records the error, and the exit code is the simulation's (8)."""
    sweep = write_sweep(tmp_path / "s.toml", {"time.dt": "[1e-3, 0.01]"})
    result = cli("batch", sweep, "-o", tmp_path / "runs", "--device", "cpu", "--workers", 2, "--cache-dir",
                 tmp_path / "c", "--json")
    assert result.exit_code == 8, result.output
    summary = json.loads(result.stdout)
    by_dt = {row["time.dt"]: row for row in summary["cases"]}
    assert by_dt[1e-3]["status"] == "done" and by_dt[1e-3]["frames"] == 2
    assert by_dt[0.01]["status"] == "failed" and "CFL limit" in by_dt[0.01]["error"]
    assert summary["counts"]["failed"] == 1 and "Traceback" not in result.output
    again = cli("batch", sweep, "-o", tmp_path / "runs", "--device", "cpu", "--cache-dir", tmp_path / "c")
    assert again.exit_code == 8 and "2 finished by an earlier run" in again.stdout  # failures are not retried


def test_interrupted_sweep_resumes(tmp_path, cluster):
    """Kill a sweep while a case runs; the re-run skips the finished cases and redoes the interrupted one."""
    sweep_path = write_sweep(tmp_path / "s.toml", {"time.end": "[0.05, 0.1, 2.0]"})
    out = tmp_path / "runs"
    sweep = load_sweep(sweep_path)
    long = sweep.cases[2]
    command = [sys.executable, "-c", "from cli.simulate import main; main()", "batch", str(sweep_path), "-o",
               str(out), "--device", "cpu", "--workers", "1", "--cache-dir", str(tmp_path / "c")]
    # a session of its own: killing its process group takes the local pool's worker processes along
    proc = subprocess.Popen(command, cwd=ROOT_DIR, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    deadline = time.time() + 120
    try:
        while time.time() < deadline and proc.poll() is None and complete_frames(out / long.case_id) < 2:
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert (out / long.case_id / batch.TRAJECTORY).exists(), proc.stderr.read().decode()[-2000:]
    time.sleep(0.5)  # nothing may go on writing after the kill
    before = batch.statuses(sweep, out)
    assert [r and r["status"] for r in before] == ["done", "done", None], "killed in the third case"
    # the summary is the client's and lags the markers by a case that ended in the moment of the kill (its worker
    # wrote the marker and went on to the next case before the client heard of it); it never runs ahead of them
    interrupted = [r["status"] for r in json.loads((out / "summary.json").read_text())["cases"]]
    assert interrupted in (["done", "done", "pending"], ["done", "pending", "pending"]), interrupted
    marks = [(out / c.case_id / batch.MARKER).stat().st_mtime_ns for c in sweep.cases[:2]]

    listing = cli("batch", sweep_path, "-o", out, "--list", "--json")
    assert [c["status"] for c in json.loads(listing.stdout)["cases"]] == ["done", "done", "interrupted"]
    result = batch.run_sweep(sweep, out, scheduler=cluster, device="cpu", cache_directory=tmp_path / "c")
    assert [r["status"] for r in result.rows] == ["done"] * 3
    assert [r["reused"] for r in result.rows] == [True, True, False]
    assert [(out / c.case_id / batch.MARKER).stat().st_mtime_ns for c in sweep.cases[:2]] == marks
    resumed = batch.read_marker(out / long.case_id)["summary"].get("resumed_from")
    assert resumed is not None and resumed >= 1, f"the interrupted case should continue its run, from {resumed}"
    with h5py.File(out / long.case_id / batch.TRAJECTORY, "r") as f:
        assert f["particles/fluid/position/time"][-1] == pytest.approx(2.0)


def complete_frames(folder) -> int:
    try:
        with h5py.File(folder / batch.TRAJECTORY, "r", locking=False) as f:
            return int(f.attrs.get("frames_complete", 0))
    except (OSError, KeyError):
        return 0


def test_a_case_without_its_marker_continues_its_run_or_starts_again(tmp_path, cluster):
    """Issue 16: an interrupted case continues its run from the last complete frame; one whose file cannot be
    continued (here, garbage) is emptied and run from the start."""
    sweep = load_sweep(write_sweep(tmp_path / "s.toml", {"physics.viscosity": "[1e-3, 1e-2]"}))
    out = tmp_path / "runs"
    batch.run_sweep(sweep, out, scheduler=cluster, device="cpu", cache_directory=tmp_path / "c")
    kept, redo = (out / case.case_id for case in sweep.cases)
    for folder in (kept, redo):
        (folder / batch.MARKER).unlink()
        (folder / "partial.tmp").write_bytes(b"left by a killed run")
    (redo / batch.TRAJECTORY).write_bytes(b"torn beyond repair")
    result = batch.run_sweep(sweep, out, scheduler=cluster, device="cpu", cache_directory=tmp_path / "c")
    assert [r["reused"] for r in result.rows] == [False, False]
    summary = batch.read_marker(kept)["summary"]
    assert summary["resumed_from"] == summary["frames"] >= 1, f"a complete run continues with nothing to do: {summary}"
    assert not (redo / "partial.tmp").exists() and "resumed_from" not in batch.read_marker(redo)["summary"]
    assert batch.read_marker(redo)["status"] == "done"


def test_one_case_in_process_as_a_job_array_task(tmp_path):
    sweep = write_sweep(tmp_path / "s.toml", {"physics.viscosity": "[1e-3, 1e-2]"})
    listing = cli("batch", sweep, "-o", tmp_path / "runs", "--list")
    case_id = listing.stdout.splitlines()[1].split()[1]
    result = cli("batch", sweep, "-o", tmp_path / "runs", "--case", case_id, "--device", "cpu",
                 "--cache-dir", tmp_path / "c", "--json")
    assert result.exit_code == 0, result.output
    assert [r["status"] for r in json.loads(result.stdout)["cases"]] == ["pending", "done"]
    bad = cli("batch", sweep, "-o", tmp_path / "runs", "--case", "7")
    assert bad.exit_code == 2 and "cases 0-1" in bad.output


@pytest.mark.parametrize("parameters, code, message", [
    ({"physics.viscosityy": "[1.0]"}, 6, "unknown key 'physics.viscosityy'; allowed: scene.name"),
    ({"physics.viscosity": "[]"}, 6, "[parameters] physics.viscosity: the list of values is empty"),
    ({"physics.viscosity": "1e-3"}, 6, "[parameters] physics.viscosity = 0.001: give a list of values"),
    ({"physics.viscosity": "{ start = 1e-3, stop = 1e-2, num = 0 }"}, 6, "physics.viscosity: range num = 0"),
    ({"physics.viscosity": "{ start = 1e-3, stop = 1e-2, step = -1e-3 }"}, 6, "physics.viscosity: range step"),
    ({"physics.viscosity": "{ start = 1e-3, stop = 1e-2 }"}, 6, "physics.viscosity: a range needs start, stop"),
    ({"physics.viscosity": "{ start = 1e-3, stop = 1e-2, nmu = 3 }"}, 6, "unknown range key 'nmu'"),
    ({"physics.viscosity": "[1e-3, -1.0]"}, 6, "physics.viscosity = -1.0 is not a valid scene: "),
    ({"fluid.2.max": "[[0.1, 0.1, 0.1]]"}, 6, "'fluid.2.max' names [[fluid]] 2, but the scene has 1"),
    ({"numerics.neighbors": '["sorted", "fast"]'}, 6, "neighbors = 'fast' is not one of \"sorted\", \"linked\""),
    # the name before [numerics] (issue 20) is refused with the new one, not taken silently
    ({"run.neighbors": '["sorted", "linked"]'}, 6, "'run.neighbors' is now the scene key 'numerics.neighbors'"),
])
def test_bad_sweep_files_name_the_key(tmp_path, parameters, code, message):
    sweep = write_sweep(tmp_path / "s.toml", parameters)
    result = cli("batch", sweep, "-o", tmp_path / "runs", "--device", "cpu")
    assert result.exit_code == code, result.output
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "runs").exists(), "nothing runs for a bad sweep"


@pytest.mark.parametrize("text, code, message", [
    ("[sweep]\nbase = 'missing.toml'\n", 3, "base 'missing.toml' not found"),
    ("[sweeps]\nbase = 'x.toml'\n", 6, "unknown section 'sweeps'; allowed: sweep, set, parameters"),
    ("[parameters]\n'physics.viscosity' = [1.0]\n", 6, "needs a [sweep] table with base"),
    (f"[sweep]\nbase = '{TANK}'\nbsae = 1\n", 6, "unknown key 'bsae' in [sweep]"),
    ("[sweep\n", 6, "not valid TOML"),
])
def test_bad_sweep_file_structure(tmp_path, text, code, message):
    (tmp_path / "s.toml").write_text(text)
    result = cli("batch", tmp_path / "s.toml", "--list")
    assert result.exit_code == code, result.output
    assert message in result.output and "Traceback" not in result.output


def test_sweep_expands_ranges_and_names_cases_by_content(tmp_path):
    assert expand_range({"start": 0.1, "stop": 0.3, "num": 3}, "x") == [0.1, 0.2, 0.3]
    assert expand_range({"start": 0.0, "stop": 0.3, "step": 0.1}, "x") == [0.0, 0.1, 0.2, 0.3]
    assert expand_range({"start": 4, "stop": 1, "step": -1}, "x") == [4, 3, 2, 1]
    # dotted keys nested (unquoted) or quoted are the same; the product varies the last parameter fastest
    (tmp_path / "a.toml").write_text(f"[sweep]\nbase = '{TANK}'\n[parameters]\nphysics.viscosity = [1e-3, 1e-2]\n"
                                     "'time.end' = { start = 0.1, stop = 0.2, num = 2 }\n")
    sweep = load_sweep(tmp_path / "a.toml")
    assert sweep.parameters == ("physics.viscosity", "time.end")
    assert [tuple(c.values.values()) for c in sweep.cases] == [(1e-3, 0.1), (1e-3, 0.2), (1e-2, 0.1), (1e-2, 0.2)]
    assert len({c.case_id for c in sweep.cases}) == 4 and sweep.cases[0].case_id.startswith("tank_at_rest-")
    # the hash sees values, not how they are written: 1 == 1.0, a default written out == left out
    run = {"neighbors": "sorted", "collision": "swept"}
    assert case_hash(load_scene(TANK, {"physics.viscosity": 1}), run) == \
        case_hash(load_scene(TANK, {"physics.viscosity": 1.0}), run)
    assert case_hash(load_scene(TANK, {"time.cfl": 0.8}), run) == case_hash(load_scene(TANK), run)
    assert case_hash(load_scene(TANK, {"time.end": 0.5}), run) != case_hash(load_scene(TANK), run)
    with pytest.warns(UserWarning, match="1 of 2 combinations"):
        merged = load_sweep(write_sweep(tmp_path / "m.toml", {"time.cfl": "[0.4, 0.4]"}))
    assert len(merged.cases) == 1


def test_scene_overrides_pass_the_scene_checks():
    scene = load_scene(SCENES / "dragon_box.toml", {"physics.viscosity": 0.01, "fluid.1.max": [0.1, 0.9, 0.1]})
    assert scene.physics["viscosity"] == 0.01 and scene.fluid[0].upper == (0.1, 0.9, 0.1)
    assert scene.objects[0].mesh == (SCENES / "meshes" / "dragon_50k.obj").resolve()  # relative to the base
    import tomllib

    assert tomllib.loads(scene.text)["physics"]["viscosity"] == 0.01


def test_one_worker_per_visible_card_each_pinned_to_it():
    slots = pool.plan_workers(None, cuda_count=4, visible=None)
    assert [s.env["CUDA_VISIBLE_DEVICES"] for s in slots] == ["0", "1", "2", "3"]
    assert {s.device for s in slots} == {"cuda:0"}  # inside its process, each worker's only card
    assert [s.env["CUDA_VISIBLE_DEVICES"] for s in pool.plan_workers("cuda", cuda_count=2, visible="5,7")] == ["5", "7"]
    assert [s.env["CUDA_VISIBLE_DEVICES"] for s in pool.plan_workers("cuda:1", 2, cuda_count=2, visible="5,7")] == \
        ["7", "7"]
    cpu = pool.plan_workers(None, 3, cuda_count=0)
    assert [s.device for s in cpu] == ["cpu"] * 3 and cpu[0].env["CUDA_VISIBLE_DEVICES"] == ""
    with pytest.raises(pool.PoolError, match="0 CUDA device"):
        pool.plan_workers("cuda", cuda_count=0)


def _script_env(tmp_path, **extra):
    """The environment a Slurm job would give the batch scripts: this venv's commands first on PATH."""
    path = f"{os.path.dirname(sys.executable)}{os.pathsep}{os.environ['PATH']}"
    return {**os.environ, "PATH": path, "VOXSPH_CACHE": str(tmp_path / "c"), "SLURM_SUBMIT_DIR": str(tmp_path),
            **extra}


def test_slurm_array_script_runs_its_task_then_the_summary(tmp_path, warm):
    sweep = write_sweep(tmp_path / "s.toml", {"physics.viscosity": "[1e-3, 1e-2]"})
    script = ROOT_DIR / "batch" / "slurm-array.sh"
    task = subprocess.run(["bash", script, sweep, tmp_path / "runs"], env=_script_env(tmp_path, SLURM_ARRAY_TASK_ID="1"),
                          capture_output=True, text=True, timeout=600)
    assert task.returncode == 0, task.stderr[-2000:]
    cases = load_sweep(sweep).cases
    assert batch.read_marker(tmp_path / "runs" / cases[0].case_id) is None
    assert batch.read_marker(tmp_path / "runs" / cases[1].case_id)["status"] == "done"
    final = subprocess.run(["bash", script, sweep, tmp_path / "runs"], env=_script_env(tmp_path), capture_output=True,
                           text=True, timeout=600)
    assert final.returncode == 0 and "2 done" in final.stdout and "1 finished by an earlier run" in final.stdout, \
        final.stdout + final.stderr[-2000:]


def test_slurm_dask_script_with_a_stand_in_srun(tmp_path, warm):
    """No Slurm here: an `srun` that runs its command once on this machine stands in, so the scheduler, the
    node's workers (CPU: two single-threaded ones) and `simulate batch --scheduler` run as the job would."""
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "srun").write_text('#!/usr/bin/env bash\nwhile [[ "$1" == --* ]]; do shift; done\nexec "$@"\n')
    (fake / "srun").chmod(0o755)
    sweep = write_sweep(tmp_path / "s.toml", {"physics.viscosity": "[1e-3, 1e-2]"})
    env = _script_env(tmp_path, SLURM_JOB_ID="42", SLURM_CPUS_ON_NODE="2", CUDA_VISIBLE_DEVICES="")
    env["PATH"] = f"{fake}{os.pathsep}{env['PATH']}"
    proc = subprocess.Popen(["bash", ROOT_DIR / "batch" / "slurm-dask.sh", sweep, tmp_path / "runs"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=600)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the workers, which would outlive the scheduler by their death timeout
    assert proc.returncode == 0, out + err[-2000:] + (tmp_path / ".dask-42" / "workers.log").read_text()[-2000:]
    records = [batch.read_marker(tmp_path / "runs" / c.case_id) for c in load_sweep(sweep).cases]
    assert [r["status"] for r in records] == ["done", "done"]
    assert all(r["worker"] and r["worker"].startswith(os.uname().nodename.split(".")[0]) for r in records), records


def test_results_do_not_depend_on_how_many_workers_ran_them(tmp_path, cluster):
    """Issue 7's requirement on a CPU pool: the same cases on one in-process worker and on the two-worker cluster
    give bit-identical trajectories (each case runs alone on its device; nothing is shared but the voxel file)."""
    sweep = load_sweep(write_sweep(tmp_path / "s.toml", {"physics.viscosity": "[1e-3, 1e-2]"}))
    alone = batch.run_sweep(sweep, tmp_path / "one", only=[0, 1], device="cpu", cache_directory=tmp_path / "c")
    pooled = batch.run_sweep(sweep, tmp_path / "two", scheduler=cluster, device="cpu", cache_directory=tmp_path / "c")
    assert alone.counts["done"] == pooled.counts["done"] == 2
    for case in sweep.cases:
        with h5py.File(tmp_path / "one" / case.case_id / batch.TRAJECTORY, "r") as a, \
                h5py.File(tmp_path / "two" / case.case_id / batch.TRAJECTORY, "r") as b:
            for name in ("position", "velocity", "density"):
                x, y = a[f"particles/fluid/{name}/value"][:], b[f"particles/fluid/{name}/value"][:]
                assert x.shape == y.shape and (x == y).all(), f"{case.case_id} {name} differs"


def test_a_job_array_task_answers_for_its_own_cases_only(tmp_path):
    """Case 1 diverges (exit 8); the task that runs case 0 afterwards must exit 0, or Slurm marks it failed."""
    sweep = write_sweep(tmp_path / "s.toml", {"time.dt": "[1e-3, 0.01]"})
    common = ["-o", tmp_path / "runs", "--device", "cpu", "--cache-dir", tmp_path / "c"]
    assert cli("batch", sweep, "--case", 1, *common).exit_code == 8
    mine = cli("batch", sweep, "--case", 0, *common)
    assert mine.exit_code == 0, mine.output
    assert cli("batch", sweep, *common).exit_code == 8  # the whole sweep still reports the failure


def test_options_that_would_be_ignored_are_refused(tmp_path):
    sweep = write_sweep(tmp_path / "s.toml", {"physics.viscosity": "[1e-3]"})
    both = cli("batch", sweep, "--scheduler", "tcp://127.0.0.1:1", "--workers", 2)
    assert both.exit_code == 2 and "--workers sizes the local pool" in both.output
    case = cli("batch", sweep, "--scheduler", "tcp://127.0.0.1:1", "--case", 0)
    assert case.exit_code == 2 and "without Dask; leave out --scheduler" in case.output


def test_a_lost_case_never_overwrites_a_finished_marker(tmp_path):
    """A task reported lost (KilledWorker) may still have been finished by a worker meanwhile: its marker stays."""
    sweep = load_sweep(write_sweep(tmp_path / "s.toml", {"physics.viscosity": "[1e-3, 1e-2]"}))
    out = tmp_path / "runs"
    batch.run_sweep(sweep, out, only=[0], device="cpu", cache_directory=tmp_path / "c")
    kept = batch._record_lost(sweep.cases[0], out, RuntimeError("worker died"))
    assert kept["status"] == "done" and batch.read_marker(out / sweep.cases[0].case_id)["status"] == "done"
    lost = batch._record_lost(sweep.cases[1], out, RuntimeError("worker died"))
    assert lost["status"] == "failed" and "worker was lost" in lost["error"]
    assert batch.read_marker(out / sweep.cases[1].case_id)["status"] == "failed"


def test_case_folders_show_their_values_and_old_folders_are_adopted(tmp_path, cluster):
    """Issue 16: case folders were named by the hash alone (`tank_at_rest-3f2a…`): a user could not tell which
    holds which run. They now carry the varied values; a folder of the old name is renamed, not run again."""
    sweep = load_sweep(write_sweep(tmp_path / "s.toml", {"physics.viscosity": "[1e-3, 1e-2]"}))
    names = [case.case_id for case in sweep.cases]
    assert names[0].startswith("tank_at_rest-viscosity=0.001-") and names[1].startswith("tank_at_rest-viscosity=0.01-")
    assert all(case.legacy_id == f"tank_at_rest-{case.case_id[-12:]}" for case in sweep.cases)
    out = tmp_path / "runs"
    batch.run_sweep(sweep, out, scheduler=cluster, device="cpu", cache_directory=tmp_path / "c")
    old = out / sweep.cases[0].legacy_id
    (out / sweep.cases[0].case_id).rename(old)  # as an earlier voxsph left it
    result = batch.run_sweep(sweep, out, scheduler=cluster, device="cpu", cache_directory=tmp_path / "c")
    assert [r["reused"] for r in result.rows] == [True, True], "the old folder's finished case is not run again"
    assert not old.exists() and (out / sweep.cases[0].case_id / batch.MARKER).exists()


def test_case_hashes_stay_those_of_earlier_sweeps():
    """A [physics] key added later (wall_friction) changed every case's hash, so every finished case of an earlier
    sweep ran again: pinned to the hash the tank sweep's first case had at 06576ec."""
    sweep = load_sweep(ROOT_DIR / "scenes/sweeps/tank_spacing_viscosity.toml")
    assert sweep.cases[0].legacy_id == "tank_at_rest-2d19928a9609", sweep.cases[0].legacy_id


def test_an_interrupted_case_that_cannot_be_continued_starts_again(tmp_path, cluster):
    """Its file from another voxel key (a voxsph upgrade) was recorded failed ("pass --overwrite", which batch
    lacks); now the case runs from the start."""
    sweep = load_sweep(write_sweep(tmp_path / "s.toml", {"physics.viscosity": "[1e-3]"}))
    out = tmp_path / "runs"
    batch.run_sweep(sweep, out, scheduler=cluster, device="cpu", cache_directory=tmp_path / "c")
    folder = out / sweep.cases[0].case_id
    (folder / batch.MARKER).unlink()
    with h5py.File(folder / batch.TRAJECTORY, "a") as f:
        f["parameters"].attrs["vox_key"] = "0" * 32
    result = batch.run_sweep(sweep, out, scheduler=cluster, device="cpu", cache_directory=tmp_path / "c")
    record = batch.read_marker(folder)
    assert [r["status"] for r in result.rows] == ["done"], record.get("error")
    assert "resumed_from" not in record["summary"] and any("cannot be continued" in w for w in record["warnings"])
