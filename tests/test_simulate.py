"""The `simulate` pipeline on CPU: a tank at rest stays at rest, shipped scenes step with no particle in a solid,
the trajectory file holds the state and opens in ParaView, and user mistakes give their exit codes."""

import json
import math
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

import warp as wp
from cli.simulate import main
from conftest import SCENES
from simulator.pipeline.health import budget
from simulator.pipeline.run import prepare, run_scene, with_pressure
from simulator.config import load_scene


def frame_speeds(path):
    with h5py.File(path, "r") as f:
        v = f["particles/fluid/velocity/value"][:]
        x = f["particles/fluid/position/value"][:]
        inside = f["observables/inside_solid/value"][:]
    return np.linalg.norm(v, axis=2), x, inside


@pytest.fixture(scope="module")
def tank_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("tank")
    runs = {}
    # the defaults (consistent, continuity density), and the two formulations with the same (summation) density
    for name, physics in (("consistent", ""), ("consistent-summation", 'density = "summation"'),
                          ("muller", 'formulation = "muller"')):
        scene = out / f"tank_{name}.toml"
        scene.write_text((SCENES / "tank_at_rest.toml").read_text().replace("[physics]", f"[physics]\n{physics}"))
        summary = run_scene(scene, output=out / f"{name}.h5", device="cpu", cache_directory=out / "cache")
        runs[name] = (summary, out / f"{name}.h5")
    return runs


def test_tank_at_rest_stays_at_rest(tank_runs):
    summary, path = tank_runs["consistent"]
    speed, x, inside = frame_speeds(path)
    column = 0.3
    scale = math.sqrt(2 * 9.81 * column)  # the speed a collapsing column would reach
    assert summary["particles"] == 3000 and x.shape[1] == 3000, "no particle may be lost"
    assert np.all((x >= 0.0) & (x <= np.array([0.4, 0.4, 0.2]))), "every particle stays in the tank"
    assert inside.max() == 0
    mean = speed.mean(axis=1)
    # started at its hydrostatic density the column does not ring (tests/test_initial_state.py); the cubic lattice
    # still rearranges a little at the walls
    assert mean.max() < 0.01 * scale, f"mean speed up to {mean.max():.4f} m/s"
    assert mean[-1] < 0.02 * scale, f"mean speed {mean[-1]:.3f} m/s after 1 s"
    assert speed[-1].max() < 0.15 * scale, f"max speed {speed[-1].max():.3f} m/s after 1 s"
    assert abs(x[-1][:, 1].mean() - x[0][:, 1].mean()) < 0.01, "the pool's centre of mass must not move"


def test_papers_formulation_heats_a_tank_at_rest(tank_runs):
    """Müller's poly6 density with a spiky pressure force conserves no energy: the same tank gains speed."""
    ours, _ = frame_speeds(tank_runs["consistent-summation"][1])[:2]
    paper, _ = frame_speeds(tank_runs["muller"][1])[:2]
    assert paper[-1].mean() > 3 * ours[-1].mean(), (f"paper formulation: mean speed {paper[-1].mean():.3f} m/s, "
                                                    f"consistent: {ours[-1].mean():.3f} m/s after 1 s")


def test_trajectory_file_matches_the_state_and_xdmf_points_at_it(tmp_path):
    setup_out = tmp_path / "dam.h5"
    summary = run_scene(SCENES / "dam_break.toml", output=setup_out, end_time=2 / 30, device="cpu",
                        cache_directory=tmp_path / "cache")
    assert summary["frames_written"] == 3  # frame 0 and two more
    with h5py.File(setup_out, "r") as f:
        pos = f["particles/fluid/position"]
        assert pos["value"].shape == (3, summary["particles"], 3)
        assert np.allclose(pos["time"][:], [0.0, 1 / 30, 2 / 30])
        assert list(pos["step"][:]) == sorted(pos["step"][:]) and pos["step"][-1] == summary["steps"]
        assert f["particles/fluid/density/value"].shape == (3, summary["particles"])
        assert "scene_text" in f["parameters"].attrs and f["parameters"].attrs["vox_key"]
        params = json.loads(f["parameters"].attrs["parameters"])
        assert params["stiffness"] == pytest.approx(summary["stiffness"])
        assert f["observables/inside_solid/value"][:].max() == 0
        first = pos["value"][0]
    # frame 0 is the lattice the scene describes
    setup = prepare(SCENES / "dam_break.toml", device="cpu", cache_directory=tmp_path / "cache")
    x0, v0, rho0 = setup.solver.state()
    assert np.allclose(first, x0)
    tree = ET.parse(tmp_path / "dam.xmf")
    items = [e.text.strip() for e in tree.iter("DataItem") if e.get("Format") == "HDF"]
    grids = [g for g in tree.iter("Grid") if g.get("GridType") == "Uniform"]
    assert len(grids) == 3 and items
    with h5py.File(setup_out, "r") as f:
        for item in items:
            name, dataset = item.split(":")
            assert name == "dam.h5" and dataset in f


def test_final_frame_is_the_solver_state(tmp_path):
    setup = prepare(SCENES / "tank_at_rest.toml", device="cpu", cache_directory=tmp_path / "cache")
    setup.solver.advance(7, setup.dt)
    x, v, rho = setup.solver.state()
    from simulator.output.writer import TrajectoryWriter

    writer = TrajectoryWriter(tmp_path / "t.h5", setup.solver.n, {"tool_version": "test"})
    diag = budget(dict(setup.solver.diagnostics(), dt=setup.dt), None)
    writer.append(7 * setup.dt, 7, *with_pressure((x, v, rho), setup.params), diag)
    writer.close()
    with h5py.File(tmp_path / "t.h5", "r") as f:
        assert np.array_equal(f["particles/fluid/position/value"][0], x)
        assert np.array_equal(f["particles/fluid/velocity/value"][0], v)
        assert np.array_equal(f["particles/fluid/density/value"][0], rho)
        pressure = f["particles/fluid/pressure/value"][0]
        np.testing.assert_allclose(pressure, np.maximum(setup.params.stiffness * (rho - 1000.0), 0), rtol=1e-5, atol=1e-3)


@pytest.mark.parametrize("name", ["dam_break", "tank_at_rest", "dragon_box", "dragons_dam_break"])
@pytest.mark.parametrize("neighbors", ["sorted", "linked"])
def test_shipped_scenes_step_with_no_particle_in_a_solid(tmp_path, name, neighbors):
    setup = prepare(SCENES / f"{name}.toml", device="cpu", neighbors=neighbors, cache_directory=tmp_path)
    assert setup.solver.n > 0
    setup.solver.advance(3, setup.dt)
    diag = setup.solver.diagnostics()
    assert diag["inside_solid"] == 0 and diag["nonfinite"] == 0
    if name == "dragon_box":
        assert setup.solver.n == 65536


def test_linked_and_sorted_give_the_same_run(tmp_path):
    runs = []
    for neighbors in ("linked", "sorted"):
        setup = prepare(SCENES / "dam_break.toml", device="cpu", neighbors=neighbors, cache_directory=tmp_path)
        setup.solver.advance(20, setup.dt)
        runs.append(setup.solver.state())
    # same physics; the order of summation differs, so agreement is to float32 rounding, amplified over 20 steps
    assert np.abs(runs[0][0] - runs[1][0]).max() < 1e-4
    assert np.abs(runs[0][2] - runs[1][2]).max() < 0.5


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def test_cli_runs_a_scene_and_prints_json(tmp_path):
    result = cli("scene", SCENES / "dam_break.toml", "-o", tmp_path / "r.h5", "--end-time", 1 / 30, "--device", "cpu",
                 "--cache-dir", tmp_path / "c", "--json")
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["frames_written"] == 2 and summary["inside_solid"] == 0 and summary["particles"] == 8000


@pytest.mark.parametrize("flag, expected", [((), ("linked", "point")), (("--neighbors", "sorted"), ("sorted", "point"))])
def test_the_scenes_numerics_choose_the_neighbour_search_and_collision_unless_the_command_line_does(tmp_path, flag,
                                                                                                   expected):
    # issue 20: one name and one path per switch; before, only the command line chose them
    scene = tmp_path / "s.toml"
    scene.write_text((SCENES / "dam_break.toml").read_text().replace(
        "[time]", '[numerics]\nneighbors = "linked"\ncollision = "point"\n\n[time]'))
    result = cli("scene", scene, "-o", tmp_path / "r.h5", "--end-time", 1 / 30, "--device", "cpu",
                 "--cache-dir", tmp_path / "c", *flag)
    assert result.exit_code == 0, result.output
    with h5py.File(tmp_path / "r.h5") as f:
        used = (f["parameters"].attrs["neighbors"], f["parameters"].attrs["collision"])
    assert used == expected, f"ran with {used}, expected {expected}"


@pytest.mark.parametrize("physics, density", [
    ("", "continuity"), ('formulation = "muller"', "summation"), ('density = "summation"', "summation"),
    ('formulation = "muller"\ndensity = "summation"', "summation"), ('density = "continuity"', "continuity"),
])
def test_the_density_model_derives_from_the_formulation_unless_the_scene_names_it(tmp_path, physics, density):
    scene = tmp_path / "s.toml"
    scene.write_text((SCENES / "dam_break.toml").read_text().replace("[physics]", f"[physics]\n{physics}"))
    assert load_scene(scene).physics["density"] == density


@pytest.mark.parametrize("edit, code, message", [
    ("missing", 3, "no such scene file"),
    ("[time]\nend = 0.5", 6, "unknown key 'ned'"),
    ("[physics]\nrest_density = -3", 6, "rest_density = -3"),
    ("[[fluid]]\nmin = [5.0, 5.0, 5.0]\nmax = [6.0, 6.0, 6.0]", 6, "no fluid particle can start"),
    ("[physics]\ndensity = \"continuity\"\nformulation = \"muller\"", 6, 'needs formulation = "consistent"'),
    ("[physics]\ndensity = \"integral\"", 6, 'density = \'integral\' is not one of "summation", "continuity"'),
    # one constant under two names: stiffness silently won before issue 20
    ("[physics]\nstiffness = 400.0\nsound_speed = 30.0", 6, "sets both stiffness = 400.0 and sound_speed = 30.0"),
])
def test_cli_user_errors(tmp_path, edit, code, message):
    scene = tmp_path / "s.toml"
    if edit != "missing":
        base = (SCENES / "dam_break.toml").read_text()
        if "ned" in message:
            base = base.replace("end = 0.5", "ned = 0.5")
        elif "rest_density" in edit:
            base = base.replace("rest_density = 1000.0", "rest_density = -3")
        elif "density =" in edit or "stiffness" in edit:
            base = base.replace("[physics]", edit)
        else:
            base = base.replace("min = [0.0, 0.0, 0.0]\nmax = [0.2, 0.4, 0.1]", "min = [5.0, 5.0, 5.0]\nmax = [6.0, 6.0, 6.0]")
        scene.write_text(base)
    result = cli("scene", scene, "-o", tmp_path / "r.h5", "--device", "cpu", "--cache-dir", tmp_path / "c")
    assert result.exit_code == code, result.output
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "r.h5").exists(), "nothing is written for a bad scene"


@pytest.mark.parametrize("when", [0, 1])
def test_a_two_level_cell_table_that_overflows_stops_the_run_with_its_cause_and_keeps_frames(tmp_path, monkeypatch,
                                                                                            when):
    """The two-level table (neighbors.TWO_LEVEL) counts 16 bits a column: when a column outgrows them (here the
    flag is raised from the start, or from the first frame's steps on) the neighbours are wrong, so the run stops
    there, says why and what to do, and keeps the frames before it (at the start: writes nothing)."""
    from simulator.sph import neighbors, solver

    class Overflowing(neighbors.SortedCells):  # the fluid's table, not the wall samples' (checked at set-up)
        def overflowed(self):
            return self.builds > when

        def build(self, *args, **kwargs):
            self.builds = getattr(self, "builds", 0) + 1
            return super().build(*args, **kwargs)

    monkeypatch.setattr(neighbors, "TWO_LEVEL", True)
    monkeypatch.setattr(solver, "make_neighbors", lambda method, grid, n, device: Overflowing(grid, n, device, True))
    result = cli("scene", SCENES / "dam_break.toml", "-o", tmp_path / "r.h5", "--device", "cpu", "--end-time", "0.1",
                 "--cache-dir", tmp_path / "c")
    assert result.exit_code == 8, result.output
    assert f"overflowed in frame {when}" in result.output and "dense table" in result.output, result.output
    assert "Traceback" not in result.output
    if when == 0:
        assert "nothing was written" in result.output and not (tmp_path / "r.h5").exists()
    else:
        with h5py.File(tmp_path / "r.h5", "r") as f:
            assert f["particles/fluid/position/value"].shape[0] == 1, "frame 0 is kept, frame 1 is not written"


def test_time_step_over_the_cfl_limit_stops_with_the_cause_and_keeps_frames(tmp_path):
    scene = tmp_path / "fast.toml"
    scene.write_text((SCENES / "dam_break.toml").read_text().replace("output_rate = 30.0", "output_rate = 30.0\ndt = 0.004"))
    result = cli("scene", scene, "-o", tmp_path / "r.h5", "--device", "cpu", "--cache-dir", tmp_path / "c")
    assert result.exit_code == 8, result.output
    assert "CFL limit" in result.output and "frame" in result.output
    with h5py.File(tmp_path / "r.h5", "r") as f:
        frames = f["particles/fluid/position/value"]
        assert frames.shape[0] >= 1
        assert np.all(np.isfinite(frames[:])), "no NaN frame is written"


def test_a_killed_run_keeps_every_flushed_frame(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    from conftest import ROOT_DIR

    out = tmp_path / "killed.h5"
    command = [sys.executable, "-c", "from cli.simulate import main; main()", "scene", str(SCENES / "dam_break.toml"),
               "-o", str(out), "--device", "cpu", "--cache-dir", str(tmp_path / "c")]
    proc = subprocess.Popen(command, cwd=ROOT_DIR, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    frames, deadline = 0, time.time() + 240
    try:
        while frames < 3 and time.time() < deadline and proc.poll() is None:
            time.sleep(0.5)
            if out.exists():
                try:
                    with h5py.File(out, "r", locking=False) as f:  # readable while it runs
                        frames = f["particles/fluid/position/value"].shape[0]
                except (OSError, KeyError):
                    pass
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert frames >= 3, "the run should have written frames before it was killed"
    with h5py.File(out, "r") as f:
        value = f["particles/fluid/position/value"]
        assert value.shape[0] >= frames
        assert np.all(np.isfinite(value[:frames]))
        assert len(f["particles/fluid/position/time"]) == value.shape[0]


@pytest.mark.skipif(not wp.is_cuda_available(), reason="no CUDA device here")
def test_cpu_and_cuda_agree(tmp_path):
    try:
        wp.get_device("cpu")
        states = []
        for device in ("cpu", "cuda:0"):
            setup = prepare(SCENES / "dam_break.toml", device=device, cache_directory=tmp_path)
            setup.solver.advance(20, setup.dt)
            states.append(setup.solver.state())
    except Exception as exc:  # GPU machines without the CPU compiler cannot run both
        pytest.skip(f"cannot run both devices in one process: {exc}")
    assert np.abs(states[0][0] - states[1][0]).max() < 1e-4


@pytest.mark.skipif(not wp.is_cuda_available(), reason="no CUDA device here")
@pytest.mark.parametrize("neighbors", ["sorted", "linked"])
@pytest.mark.parametrize("density", ["summation", "continuity"])
def test_cuda_graphs_replay_what_plain_launches_do_with_odd_step_counts(tmp_path, neighbors, density):
    """A graph replays the buffers it was captured on; linked lists flip the state's buffer every step and the sort
    swaps the id arrays, so after an odd step count another graph must be used (the run loop's frames are often
    odd: 35 steps in dragons_dam_break). Compared in the original particle order, so swapped ids show too."""
    scene = tmp_path / "dam.toml"
    scene.write_text((SCENES / "dam_break.toml").read_text().replace("[physics]", f'[physics]\ndensity = "{density}"'))
    states = []
    for graph in (True, False, False):
        setup = prepare(scene, device="cuda:0", neighbors=neighbors, cache_directory=tmp_path / "c")
        for steps in (3, 41, 51, 33):  # enough steps for particles to change cells (the sort must reorder)
            setup.solver.advance(steps, setup.dt, use_graph=graph)
        states.append(setup.solver.state())
    # two plain runs differ too on a GPU (atomic ranks order each cell's particles, atomic sums the gradient
    # calibration: rounding differs run to run and grows over 128 steps; the H100 showed ~1e-7 m); the replay of a
    # wrong buffer moved particles by up to 0.37 m (emulated on the CPU)
    # floors for runs that happen to agree bit for bit: a few float32 roundings of a position (~1 m) and a density
    for k, what, floor in ((0, "positions [m]", 1e-5), (2, "densities [kg/m³]", 1e-2)):
        noise = np.abs(states[1][k] - states[2][k]).max()
        apart = np.abs(states[0][k] - states[1][k]).max()
        assert apart <= max(10 * noise, floor), f"graph and plain launches part ways in {what}: {apart:.3g} (plain twice: {noise:.3g})"


def test_an_existing_run_is_kept_set_overrides_a_key_and_a_log_sees_progress(tmp_path):
    """Issue 16: `-o` silently replaced an earlier run; `--set` had no command-line form outside sweeps; a log saw
    no progress (the bar draws only on a terminal)."""
    from click.testing import CliRunner

    from cli.simulate import main

    out = tmp_path / "tank.h5"
    args = ["scene", str(SCENES / "tank_at_rest.toml"), "--device", "cpu", "--end-time", "0.05", "-o", str(out),
            "--cache-dir", str(tmp_path / "c"), "--set", "time.output_rate=40", "--set", "physics.initial_density=uniform"]
    first = CliRunner().invoke(main, args)
    assert first.exit_code == 0, first.output
    # stderr is no terminal here: progress comes as lines (the first frame's and the last's at least)
    assert "frame 1/2: t = 0.025 of 0.05 s" in first.output and "frame 2/2: t = 0.05 of 0.05 s" in first.output
    with h5py.File(out, "r") as f:
        frames = len(f["particles/fluid/position/time"])
        text = f["parameters"].attrs["scene_text"]
    assert frames == 3, f"output_rate 40 over 0.05 s: frames 0, 1, 2, got {frames}"
    assert 'time.output_rate = 40' in text and 'initial_density = "uniform"' in text, text[:300]
    before = out.stat().st_mtime_ns
    again = CliRunner().invoke(main, args)
    assert again.exit_code == 2 and "exists (an earlier run): pass --resume to continue it, --overwrite to replace " \
        "it" in again.output, again.output
    assert out.stat().st_mtime_ns == before, "the refused run must not touch the earlier file"
    replaced = CliRunner().invoke(main, args + ["--overwrite", "--quiet"])
    assert replaced.exit_code == 0 and "frame 1/2" not in replaced.output, replaced.output
    bad = CliRunner().invoke(main, args + ["--overwrite", "--set", "physics.viscosty=1"])
    assert bad.exit_code == 6 and "physics.viscosty" in bad.output and "Traceback" not in bad.output, bad.output


def test_the_solver_holds_what_issue_17_counted(tmp_path):
    """Memory per particle at the defaults (benchmarks/README, issue 17): the particles' arrays are 60 B (two state
    buffers of positions, velocities and carried densities, one of ids: δ-SPH's rate, the gradient's traces and the
    sort's ranks borrow the spare densities), the sort 4 B a cell, a wall sample 20 B (its position, density and
    static density) and its cells 5 B each; an array added to the step shows here first."""
    solver = prepare(SCENES / "dam_break.toml", device="cpu", cache_directory=tmp_path).solver
    held, n = solver.device_bytes(), solver.n
    cells = solver.model.cells.dims[0] * solver.model.cells.dims[1] * solver.model.cells.dims[2]
    wall = solver.model.wall
    wall_cells = wall.grid.dims[0] * wall.grid.dims[1] * wall.grid.dims[2]
    # and a few counters of the frame's diagnostics (contacts, speeds, energies: 56 B)
    assert 60 * n <= held["particles"] <= 60 * n + 256, f"{held['particles'] / n:.1f} B a particle, 60 counted"
    assert held["neighbours"] == 4 * (cells + 1), f"{held['neighbours'] / n:.1f} B a particle"
    assert held["wall_samples"] == 20 * wall.count + 4 * (wall_cells + 1) + wall_cells, held["wall_samples"]
    assert held["gradient"] <= 16, f"the gradient measurement holds {held['gradient']} B"
    assert held["total"] == sum(v for k, v in held.items() if k != "total")
