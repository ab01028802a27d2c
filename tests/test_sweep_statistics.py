"""Sweep statistics ([[statistic]] tables): each statistic against numpy on a synthetic run file in the
/observables layout (probes, gauges, forces, per-frame diagnostics), the sweep file's checks, and one sweep on the
CPU whose summary carries them, recomputed from the run files when the statistics change, never by running again."""

import csv
import json

import h5py
import numpy as np
import pytest

from conftest import SCENES
from simulator.batch import runner as batch
from simulator.output import statistics
from simulator.output.statistics import Statistic, apply, evaluate
from simulator.batch.sweep import SweepError, _observed, case_hash, load_sweep
from simulator.config import Scene, load_scene

TANK = SCENES / "tank_at_rest.toml"
#: uneven sample times (a run's steps of varying dt), 12 samples over 0-0.6 s
TIMES = np.array([0.0, 0.05, 0.08, 0.15, 0.2, 0.26, 0.3, 0.41, 0.45, 0.5, 0.58, 0.6])


def _series(group, value, unit=None):
    dataset = group.create_dataset("value", data=value)
    if unit:
        dataset.attrs["unit"] = unit
    group.create_dataset("time", data=TIMES)
    group.create_dataset("step", data=np.arange(len(TIMES), dtype=np.int64) * 10)


@pytest.fixture
def run_file(tmp_path):
    """A run file as probes, gauges and forces write it: probe S1 of 3 points (point 2 dry at first: pressure 0,
    velocity and density NaN), gauge G1, the force on the object 'wall', and the diagnostic max_speed."""
    rng = np.random.default_rng(7)
    s = len(TIMES)
    pressure = rng.uniform(0, 900, (s, 3))
    velocity = rng.normal(0, 1, (s, 3, 3))
    velocity[:4, 2] = np.nan
    velocity[7, 2] = np.nan
    pressure[:4, 2] = 0.0
    data = {"pressure": pressure, "velocity": velocity, "level": rng.uniform(0.1, 0.3, s),
            "force": rng.normal(0, 5, (s, 3)), "max_speed": rng.uniform(0, 2, s)}
    path = tmp_path / "run.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("observables/probes/S1/position", data=rng.uniform(0, 1, (3, 3)))
        _series(f.create_group("observables/probes/S1/pressure"), pressure, "Pa")
        _series(f.create_group("observables/probes/S1/velocity"), velocity, "m/s")
        _series(f.create_group("observables/gauges/G1/level"), data["level"], "m")
        _series(f.create_group("observables/forces/wall/force"), data["force"], "N")
        _series(f.create_group("observables/max_speed"), data["max_speed"])
    return path, data


def _value(path, **spec):
    return evaluate(path, [Statistic("x", **spec)])["x"]


def test_peak_min_time_of_peak_and_final_agree_with_numpy(run_file):
    path, data = run_file
    p = data["pressure"][:, 1]
    assert _value(path, series="probes/S1/pressure", stat="peak", point=1)["value"] == p.max()
    assert _value(path, series="probes/S1/pressure", stat="min", point=1)["value"] == p.min()
    assert _value(path, series="probes/S1/pressure", stat="time_of_peak", point=1)["value"] == TIMES[np.argmax(p)]
    assert _value(path, series="probes/S1/pressure", stat="final", point=1)["value"] == p[-1]
    # point 0 by default: the probe's first point; the unit comes from the file, time_of_peak's is seconds
    peak = _value(path, series="probes/S1/pressure", stat="peak")
    assert peak["value"] == data["pressure"][:, 0].max() and peak["unit"] == "Pa" and peak["note"] is None
    assert _value(path, series="probes/S1/pressure", stat="time_of_peak")["unit"] == "s"
    inside = (TIMES >= 0.2) & (TIMES <= 0.45)  # both ends are samples: both belong to the window
    assert _value(path, series="max_speed", stat="peak", window=(0.2, 0.45))["value"] == \
        data["max_speed"][inside].max()
    level = data["level"][inside]
    assert _value(path, series="gauges/G1/level", stat="time_of_peak", window=(0.2, 0.45))["value"] == \
        TIMES[inside][np.argmax(level)]
    assert _value(path, series="gauges/G1/level", stat="final", window=(0.2, 0.45))["value"] == level[-1]


def test_mean_is_time_weighted_over_the_window(run_file):
    path, data = run_file
    inside = (TIMES >= 0.1) & (TIMES <= 0.5)
    t, v = TIMES[inside], data["max_speed"][inside]
    by_hand = sum(0.5 * (v[i] + v[i + 1]) * (t[i + 1] - t[i]) for i in range(len(t) - 1)) / (t[-1] - t[0])
    mean = _value(path, series="max_speed", stat="mean", window=(0.1, 0.5))["value"]
    assert mean == pytest.approx(by_hand, rel=1e-12)
    assert mean != pytest.approx(v.mean(), rel=1e-6), "uneven samples: the time average is not the plain mean"
    # one sample in the window: that sample
    assert apply("mean", TIMES, data["max_speed"], (0.29, 0.31)) == data["max_speed"][6]


def test_nan_samples_are_left_out(run_file):
    """Point 2's velocity is NaN (no fluid in reach) at samples 0-3 and 7: peak and mean see only the others, the
    mean over the intervals whose both ends are wet; a window of only NaN samples has no value, and says why."""
    path, data = run_file
    speed = np.linalg.norm(data["velocity"][:, 2], axis=-1)
    assert _value(path, series="probes/S1/velocity", stat="peak", point=2)["value"] == np.nanmax(speed)
    assert _value(path, series="probes/S1/velocity", stat="time_of_peak", point=2)["value"] == \
        TIMES[np.nanargmax(speed)]
    wet = [i for i in range(len(TIMES) - 1) if np.isfinite(speed[i]) and np.isfinite(speed[i + 1])]
    by_hand = sum(0.5 * (speed[i] + speed[i + 1]) * (TIMES[i + 1] - TIMES[i]) for i in wet) / \
        sum(TIMES[i + 1] - TIMES[i] for i in wet)
    assert _value(path, series="probes/S1/velocity", stat="mean", point=2)["value"] == pytest.approx(by_hand, 1e-12)
    dry = _value(path, series="probes/S1/velocity", stat="peak", point=2, window=(0.0, 0.15))
    assert dry["value"] is None and "no finite sample" in dry["note"]
    empty = _value(path, series="max_speed", stat="peak", window=(0.31, 0.4))
    assert empty["value"] is None and "no sample in the window [0.31, 0.4]" in empty["note"]


def test_a_vector_series_takes_a_component(run_file):
    path, data = run_file
    force = data["force"]
    for axis, name in enumerate("xyz"):
        assert _value(path, series="forces/wall/force", stat="min", component=name)["value"] == force[:, axis].min()
    magnitude = np.linalg.norm(force, axis=-1)
    assert _value(path, series="forces/wall/force", stat="peak")["value"] == magnitude.max()  # magnitude by default
    assert _value(path, series="probes/S1/velocity", stat="final", point=1, component="y")["value"] == \
        data["velocity"][-1, 1, 1]


def test_what_the_run_lacks_is_a_note_not_an_error(run_file, tmp_path):
    path, _ = run_file
    missing = _value(path, series="probes/S2/pressure", stat="peak")
    assert missing["value"] is None
    assert missing["note"] == "the run has no series /observables/probes/S2/pressure (/observables/probes holds S1)"
    assert "no series /observables/gauges/G1/surface (/observables/gauges/G1 holds level)" in \
        _value(path, series="gauges/G1/surface", stat="peak")["note"]
    assert "has points 0-2, not point 3" in _value(path, series="probes/S1/pressure", stat="peak", point=3)["note"]
    (tmp_path / "bad.h5").write_bytes(b"not hdf5")
    results = evaluate(tmp_path / "bad.h5", [Statistic("a", "max_speed", "peak"), Statistic("b", "dt", "mean")])
    assert all(r["value"] is None and r["note"].startswith("cannot read bad.h5") for r in results.values())
    with pytest.raises(ValueError, match="probes have the quantities pressure, velocity"):
        statistics.layout("probes/S1/presure")


def write_statistics(path, tables, parameters='"physics.viscosity" = [1e-3, 1e-2]', base=TANK):
    """A sweep file over the tank with [[statistic]] tables given as TOML text each."""
    body = "\n".join(f"[[statistic]]\n{t}" for t in tables)
    path.write_text(f'[sweep]\nbase = "{base}"\n[set]\n"scene.particle_spacing" = 0.05\n"time.end" = 0.05\n'
                    f'"time.output_rate" = 200\n[parameters]\n{parameters}\n{body}\n')
    return path


def test_sweep_statistics_read_with_defaults(tmp_path):
    sweep = load_sweep(write_statistics(tmp_path / "s.toml", [
        'series = "probes/S1/pressure"\nstat = "peak"',
        'series = "probes/S1/velocity"\nstat = "mean"\npoint = 2\ncomponent = "z"\nwindow = [0.2, 0.6]',
        'name = "f_end"\nseries = "forces/domain/force"\nstat = "final"\nwindow = [0.5, inf]',
        'series = "max_speed"\nstat = "time_of_peak"']))
    assert [s.name for s in sweep.statistics] == ["S1.pressure.peak", "S1[2].velocity.z.mean@0.2-0.6", "f_end",
                                                  "max_speed.time_of_peak"]
    first, second, third, fourth = sweep.statistics
    assert (first.point, first.component, first.window) == (0, None, None)
    assert (second.point, second.component, second.window) == (2, "z", (0.2, 0.6))
    assert (third.point, third.component, third.window) == (None, "magnitude", (0.5, float("inf")))
    assert (fourth.point, fourth.component) == (None, None)
    assert third.spec()["window"] == [0.5, None]  # JSON has no infinity: an open end is null in case.json
    assert apply("final", TIMES, TIMES * 2, third.window) == TIMES[-1] * 2


@pytest.mark.parametrize("tables, message", [
    (['series = "max_speed"\nstat = "peak"\nwindw = [0, 1]'],
     "[[statistic]] 1: unknown key 'windw'; allowed: name, series, point, component, stat, window"),
    (['series = "max_speed"'], "[[statistic]] 1: needs stat = ..."),
    (['stat = "peak"'], "needs series = ..."),
    (['series = "max_speed"\nstat = "max"'], "stat = 'max' is not one of peak, min, time_of_peak, mean, final"),
    (['series = "max_speed"\nstat = "peak"\nwindow = [0.6, 0.2]'], "window = [0.6, 0.2] must have t0 < t1"),
    (['series = "max_speed"\nstat = "peak"\nwindow = [0.2, 0.2]'], "window = [0.2, 0.2] must have t0 < t1"),
    (['series = "max_speed"\nstat = "peak"\nwindow = 0.5'], "window = 0.5 must be [t0, t1]"),
    (['series = "max_speed"\nstat = "peak"\nwindow = ["a", 1]'], "window = ['a', 1] must be [t0, t1]"),
    (['series = 3\nstat = "peak"'], "series = 3 is not a string"),
    (['series = "probes/S1/presure"\nstat = "peak"'],
     "series = 'probes/S1/presure': probes have the quantities pressure, velocity, density, kernel_sum"),
    (['series = "max_sped"\nstat = "peak"'], "a series is a path under /observables: probes/<name>/pressure|"),
    (['series = "max_speed"\nstat = "peak"\npoint = 1'], "point picks one point of a probe; series 'max_speed'"),
    (['series = "probes/S1/pressure"\nstat = "peak"\npoint = -1'], "point = -1 must be an integer ≥ 0"),
    (['series = "probes/S1/pressure"\nstat = "peak"\npoint = 1.5'], "point = 1.5 must be an integer ≥ 0"),
    (['series = "probes/S1/pressure"\nstat = "peak"\ncomponent = "x"'],
     "component applies to a vector series (a probe's velocity, a gauge's surface, a force or moment); "
     "'probes/S1/pressure' is a scalar"),
    (['series = "forces/domain/force"\nstat = "peak"\ncomponent = "w"'],
     "component = 'w' is not one of x, y, z, magnitude"),
    (['series = "max_speed"\nstat = "peak"\nname = ""'], "name = '' is not a non-empty string"),
    (['series = "max_speed"\nstat = "peak"', 'series = "max_speed"\nstat = "peak"'],
     "[[statistic]] 2: the column 'max_speed.peak' is [[statistic]] 1's already"),
    (['series = "max_speed"\nstat = "peak"\nname = "max_density_error"'],
     "the column 'max_density_error' is a column of the summary already"),
    (['series = "max_speed"\nstat = "peak"\nname = "physics.viscosity"'],
     "the column 'physics.viscosity' is a column of the summary already"),
])
def test_bad_statistics_name_the_key(tmp_path, tables, message):
    with pytest.raises(SweepError) as error:
        load_sweep(write_statistics(tmp_path / "s.toml", tables))
    assert message in str(error.value) and str(tmp_path / "s.toml") in str(error.value)


def test_a_statistic_table_needs_two_brackets(tmp_path):
    (tmp_path / "s.toml").write_text(f'[sweep]\nbase = "{TANK}"\n[statistic]\nseries = "max_speed"\nstat = "peak"\n')
    with pytest.raises(SweepError, match=r"its own \[\[statistic\]\] table \(two brackets\)"):
        load_sweep(tmp_path / "s.toml")


def test_statistics_do_not_change_the_cases(tmp_path):
    plain = load_sweep(write_statistics(tmp_path / "a.toml", []))
    with_stats = load_sweep(write_statistics(tmp_path / "b.toml", ['series = "max_speed"\nstat = "peak"']))
    assert [c.case_id for c in plain.cases] == [c.case_id for c in with_stats.cases]


def _csv(path):
    with open(path) as f:
        reader = csv.DictReader(f)
        return reader.fieldnames, list(reader)


def test_a_sweep_summary_carries_statistics_recomputed_without_rerunning(tmp_path):
    """Two tank cases in this process: the statistics of max_speed and max_density_error from each run file, as the
    summary's last columns and in case.json; a probe the runs lack leaves its cell empty with a note, the cases
    done. A second sweep file with other statistics over the same output computes them from the files, running
    nothing; the same statistics again rewrite no case.json."""
    out, cache_dir = tmp_path / "runs", tmp_path / "c"
    sweep = load_sweep(write_statistics(tmp_path / "s.toml", [
        'series = "max_speed"\nstat = "peak"', 'series = "max_speed"\nstat = "time_of_peak"',
        'name = "err_mean"\nseries = "max_density_error"\nstat = "mean"\nwindow = [0.01, 0.05]',
        'series = "probes/S1/pressure"\nstat = "peak"']))
    result = batch.run_sweep(sweep, out, only=[0, 1], device="cpu", cache_directory=cache_dir)
    assert result.exit_code == 0 and result.counts["done"] == 2
    columns, rows = _csv(result.csv_path)
    assert columns[columns.index("error") + 1:] == ["max_speed.peak", "max_speed.time_of_peak", "err_mean",
                                                    "S1.pressure.peak", "statistics_note"]
    document = json.loads(result.json_path.read_text())
    assert [s["name"] for s in document["statistics"]] == columns[columns.index("error") + 1:-1]
    for row, case, cell in zip(rows, sweep.cases, document["cases"]):
        with h5py.File(out / case.case_id / batch.TRAJECTORY, "r") as f:
            speed, times = f["observables/max_speed/value"][:], f["observables/max_speed/time"][:]
            error, error_times = f["observables/max_density_error/value"][:], f["observables/max_density_error/time"][:]
        assert len(times) == 11
        assert float(row["max_speed.peak"]) == cell["max_speed.peak"] == speed.max()
        assert float(row["max_speed.time_of_peak"]) == times[np.argmax(speed)]
        inside = (error_times >= 0.01 - 1e-9) & (error_times <= 0.05 + 1e-9)
        t, v = error_times[inside], error[inside]
        expected = np.sum(0.5 * (v[1:] + v[:-1]) * np.diff(t)) / (t[-1] - t[0]) if len(t) > 1 else v[0]
        assert cell["err_mean"] == pytest.approx(expected, rel=1e-12)
        assert row["S1.pressure.peak"] == "" and cell["S1.pressure.peak"] is None
        assert row["status"] == "done" and row["error"] == ""
        assert row["statistics_note"].startswith("S1.pressure.peak: the run has no series /observables/probes/S1")
        stored = batch.read_marker(out / case.case_id)["statistics"]
        assert stored["max_speed.peak"]["value"] == speed.max() and stored["err_mean"]["spec"]["window"] == [0.01, 0.05]

    runs = [(out / c.case_id / batch.TRAJECTORY).stat().st_mtime_ns for c in sweep.cases]
    other = load_sweep(write_statistics(tmp_path / "t.toml", [
        'series = "max_speed"\nstat = "peak"', 'series = "max_speed"\nstat = "peak"\nwindow = [0.0, 0.02]',
        'name = "err_mean"\nseries = "max_density_error"\nstat = "final"']))
    again = batch.run_sweep(other, out, only=[0, 1], device="cpu", cache_directory=cache_dir)
    assert [r["reused"] for r in again.rows] == [True, True]
    assert [(out / c.case_id / batch.TRAJECTORY).stat().st_mtime_ns for c in sweep.cases] == runs, "nothing reran"
    for row, case in zip(again.rows, sweep.cases):
        with h5py.File(out / case.case_id / batch.TRAJECTORY, "r") as f:
            speed, times = f["observables/max_speed/value"][:], f["observables/max_speed/time"][:]
            error = f["observables/max_density_error/value"][:]
        assert row["max_speed.peak@0-0.02"] == speed[times <= 0.02 + 1e-9].max()
        assert row["err_mean"] == error[-1], "a statistic whose spec changed is computed again"
        assert row["statistics_note"] is None
    marks = [(out / c.case_id / batch.MARKER).stat().st_mtime_ns for c in sweep.cases]
    third = batch.run_sweep(other, out, only=[0, 1], device="cpu", cache_directory=cache_dir)
    assert [r["err_mean"] for r in third.rows] == [r["err_mean"] for r in again.rows]
    assert [(out / c.case_id / batch.MARKER).stat().st_mtime_ns for c in sweep.cases] == marks
    # a task that finds its case finished by another process (a job-array task, a second cluster) adds them too
    record = batch.run_case(sweep.cases[0], out, device="cpu", wanted=(Statistic("dt_end", "dt", "final"),))
    assert record["reused"] and record["statistics"]["dt_end"]["value"] > 0
    assert batch.read_marker(out / sweep.cases[0].case_id)["statistics"]["dt_end"] == record["statistics"]["dt_end"]
    assert "reused" not in batch.read_marker(out / sweep.cases[0].case_id)


PROBED = ('\n[[probe]]\nname = "S1"\npoints = [[0.2, 0.05, 0.1], [0.2, 0.35, 0.1]]\n'
          '[[gauge]]\nname = "G1"\nstart = [0.2, 0.05, 0.1]\nend = [0.2, 0.39, 0.1]\n[forces]\n')


def test_statistics_of_a_run_with_probes_gauges_and_forces(tmp_path):
    """The tank with a probe of two points (the upper one in the air at times), a gauge and the forces on the
    domain's walls, as the scene sections write them: each statistic equals numpy's on the case's file."""
    if "probes" not in Scene.__dataclass_fields__:
        pytest.skip("this checkout's scenes have no [[probe]] yet")
    base = tmp_path / "tank_probed.toml"
    base.write_text(TANK.read_text() + PROBED)
    sweep = load_sweep(write_statistics(tmp_path / "s.toml", [
        'series = "probes/S1/pressure"\nstat = "peak"\npoint = 1',
        'series = "probes/S1/velocity"\nstat = "mean"\ncomponent = "y"\nwindow = [0.01, 0.04]',
        'series = "gauges/G1/level"\nstat = "final"', 'series = "forces/domain/force"\nstat = "min"\ncomponent = "y"',
        'series = "forces/domain/moment"\nstat = "time_of_peak"', 'series = "probes/S9/pressure"\nstat = "peak"'],
        parameters='"physics.viscosity" = [1e-3]', base=base))
    result = batch.run_sweep(sweep, tmp_path / "runs", only=[0], device="cpu", cache_directory=tmp_path / "c")
    (row,) = result.rows
    assert row["status"] == "done", row["error"]
    with h5py.File(tmp_path / "runs" / sweep.cases[0].case_id / batch.TRAJECTORY, "r") as f:
        o = {name: (f[f"observables/{name}/time"][:], f[f"observables/{name}/value"][:]) for name in
             ("probes/S1/pressure", "probes/S1/velocity", "gauges/G1/level", "forces/domain/force",
              "forces/domain/moment")}
    assert row["S1[1].pressure.peak"] == o["probes/S1/pressure"][1][:, 1].max() > 0
    t, v = o["probes/S1/velocity"]
    inside = (t >= 0.01 - 1e-9) & (t <= 0.04 + 1e-9)
    t, vy = t[inside], v[inside, 0, 1]
    assert len(t) > 2 and np.isfinite(vy).all()
    assert row["S1.velocity.y.mean@0.01-0.04"] == pytest.approx(np.trapezoid(vy, t) / (t[-1] - t[0]), rel=1e-12)
    assert row["G1.level.final"] == o["gauges/G1/level"][1][-1]
    assert row["domain.force.y.min"] == o["forces/domain/force"][1][:, 1].min()
    t, moment = o["forces/domain/moment"]
    assert row["domain.moment.time_of_peak"] == t[np.argmax(np.linalg.norm(moment, axis=1))]
    assert row["S9.pressure.peak"] is None
    assert row["statistics_note"] == ("S9.pressure.peak: the run has no series /observables/probes/S9/pressure "
                                      "(/observables/probes holds S1)")


def test_a_probe_in_the_scene_changes_the_case(tmp_path):
    """Probes change the run file, not the physics: a case whose scene gains one must run again, not be reused
    without its samples; a scene without any keeps the hash it had before probes existed."""
    if "probes" not in Scene.__dataclass_fields__:
        pytest.skip("this checkout's scenes have no [[probe]] yet")
    run = {"neighbors": "sorted", "collision": "swept"}
    hashes = []
    for n, extra in enumerate(["", PROBED, PROBED.replace("0.35", "0.3"), PROBED.replace("[forces]\n", "")]):
        (tmp_path / f"{n}.toml").write_text(TANK.read_text() + extra)
        hashes.append(case_hash(load_scene(tmp_path / f"{n}.toml"), run))
    assert len(set(hashes)) == 4
    assert _observed(load_scene(TANK)) == {}  # nothing sampled: the hashed content is what it was before probes
    assert _observed(load_scene(TANK)) == {}  # nothing observed: the hash's content is what it always was


def test_simulate_batch_refuses_a_bad_statistic_before_running(tmp_path):
    from click.testing import CliRunner

    from cli.simulate import main

    sweep = write_statistics(tmp_path / "s.toml", ['series = "max_speed"\nstat = "median"'])
    result = CliRunner().invoke(main, ["batch", str(sweep), "-o", str(tmp_path / "runs"), "--device", "cpu"])
    assert result.exit_code == 6 and "[[statistic]] 1: stat = 'median' is not one of peak" in result.output
    assert "Traceback" not in result.output and not (tmp_path / "runs").exists()
