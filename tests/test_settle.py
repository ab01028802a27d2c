"""Still water's settling before t = 0 (issue 15's packing step, pipeline/settle.py): which water settles by default,
what a user may ask for, and a tank at rest that breaks issue 15's still-water bound without it and meets it with it."""

import h5py
import numpy as np
import pytest
from conftest import SCENES

from foundation.errors import SceneError, SimulationError
from simulator.config import load_scene
from simulator.output.analysis import spray_scores
from simulator.pipeline.run import prepare, run_scene
from simulator.pipeline.settle import SETTLE_PERIODS, settle_periods


def settle_of(tmp_path, name, overrides=None) -> float:
    return prepare(load_scene(SCENES / f"{name}.toml", overrides or {}), device="cpu",
                   cache_directory=tmp_path / "cache").settle_s


def test_auto_settles_a_tank_and_nothing_that_would_fall_or_flow(tmp_path):
    tank = settle_of(tmp_path, "tank_at_rest")
    depth = 0.3  # the tank's water, 15 layers of 0.02
    assert tank == pytest.approx(SETTLE_PERIODS * np.sqrt(depth / 9.81), rel=1e-6), tank
    # a dam break's column has a free side; the same tank's water moving, or lifted off its floor, is not still water
    assert settle_of(tmp_path, "dam_break") == 0.0
    assert settle_of(tmp_path, "tank_at_rest", {"fluid.1.velocity": [0.1, 0.0, 0.0], "time.settle": "auto"}) == 0.0
    assert settle_of(tmp_path, "tank_at_rest", {"fluid.1.min": [0.0, 0.06, 0.0]}) == 0.0
    assert settle_of(tmp_path, "tank_at_rest", {"time.settle": 0}) == 0.0
    assert settle_of(tmp_path, "dam_break", {"time.settle": 0.05}) == 0.05  # asked for: the user's choice
    # deeper in layers, longer: the box tank at 0.005 (60 layers) kept its lattice's motion after 5.5 periods
    assert settle_periods(0.3, 0.02) == SETTLE_PERIODS and settle_periods(0.3, 0.005) == pytest.approx(18.0)


def test_a_tank_filled_by_two_blocks_side_by_side_settles(tmp_path):
    """A block's side against another block's water is held: the two halves of the tank at rest are a tank."""
    text = (SCENES / "tank_at_rest.toml").read_text()
    one = "[[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.4, 0.3, 0.2]\n"
    assert one in text
    two = "[[fluid]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.2, 0.3, 0.2]\n\n[[fluid]]\nmin = [0.2, 0.0, 0.0]\nmax = [0.4, 0.3, 0.2]\n"
    path = tmp_path / "halves.toml"
    path.write_text(text.replace(one, two))
    assert prepare(path, device="cpu", cache_directory=tmp_path / "cache").settle_s == settle_of(tmp_path, "tank_at_rest")
    path.write_text(text.replace(one, two.replace("min = [0.2, 0.0, 0.0]", "min = [0.3, 0.0, 0.0]")))  # a gap
    assert prepare(path, device="cpu", cache_directory=tmp_path / "cache").settle_s == 0.0


def test_settling_a_moving_block_is_refused_with_what_is_allowed(tmp_path):
    with pytest.raises(SceneError, match=r"settle = 0.2 .*block 1 starts moving.*allowed with a moving block"):
        load_scene(SCENES / "tank_at_rest.toml", {"time.settle": 0.2, "fluid.1.velocity": [0.1, 0.0, 0.0]})
    with pytest.raises(SceneError, match=r"settle.*\"auto\" or a number of seconds ≥ 0"):
        load_scene(SCENES / "tank_at_rest.toml", {"time.settle": "long"})


@pytest.fixture(scope="module")
def tank_runs(tmp_path_factory):
    """The shipped tank at rest (0.02, 3,000 particles) for 1 s at 100 frames/s, with and without settling."""
    tmp = tmp_path_factory.mktemp("settle")
    runs = {}
    for name, settle in (("settled", "auto"), ("unsettled", 0)):
        out = tmp / f"{name}.h5"
        summary = run_scene(load_scene(SCENES / "tank_at_rest.toml", {"time.output_rate": 100.0, "time.settle": settle}),
                            output=out, device="cpu", cache_directory=tmp / "cache")
        runs[name] = (summary, spray_scores(out), out)
    return runs


def test_a_settled_tank_starts_still_where_the_seeded_lattice_does_not(tank_runs):
    """Issue 15's still-water bound, max speed after 0.1 s below 0.05 √(gH) (0.086 m/s here): the seeded cubic
    lattice rearranges under its pressure and breaks it (measured 0.106 m/s at 0.85 s); settled for 5.5 √(H/g)
    first, the water meets it (0.073 m/s)."""
    unsettled, settled = tank_runs["unsettled"][1], tank_runs["settled"][1]
    bound = settled["still_bound_0.05_sqrt_gH"]
    assert unsettled["max_speed_after_0.1s"] > bound, (unsettled["max_speed_after_0.1s"], bound)
    assert settled["max_speed_after_0.1s"] < bound, (settled["max_speed_after_0.1s"], bound)
    assert settled["still_pressure_worst_interior"] < 0.02, settled["still_pressure_bands"]


def test_a_settled_run_starts_at_rest_at_step_zero_and_says_it_settled(tank_runs):
    summary, _, out = tank_runs["settled"]
    assert summary["settled_s"] == pytest.approx(SETTLE_PERIODS * np.sqrt(0.3 / 9.81), abs=summary["dt"])
    assert summary["quenches"] > 0 and "settled_s" not in tank_runs["unsettled"][0]
    with h5py.File(out, "r") as f:
        assert np.all(f["particles/fluid/velocity/value"][0] == 0.0)
        assert f["particles/fluid/position/step"][0] == 0 and f["particles/fluid/position/time"][0] == 0.0
        assert "settled" in f["parameters"].attrs
        start = f["particles/fluid/position/value"][0]
    # frame 0 is the settled state, not the seeded lattice
    with h5py.File(tank_runs["unsettled"][2], "r") as f:
        assert np.abs(start - f["particles/fluid/position/value"][0]).max() > 1e-4


def test_water_that_diverges_while_settling_says_so_and_writes_nothing(tmp_path):
    """A fixed dt 6× over the CFL limit: without the check the quench hid it and the run carried NaN densities. The
    error names the settling and the cause, and an existing output file (to be overwritten) is left as it was."""
    out = tmp_path / "run.h5"
    out.write_bytes(b"an earlier run")
    scene = load_scene(SCENES / "tank_at_rest.toml", {"scene.particle_spacing": 0.05, "time.end": 0.05,
                                                        "time.dt": 0.01})
    with pytest.raises(SimulationError, match=r"diverged while settling.*before t = 0.*exceeds the CFL limit.*"
                                              r"nothing was written"):
        run_scene(scene, output=out, device="cpu", cache_directory=tmp_path / "cache", overwrite=True)
    assert out.read_bytes() == b"an earlier run"


@pytest.mark.skipif(not __import__("warp").is_cuda_available(), reason="no CUDA device here")
def test_probes_after_settling_on_cuda_sample_the_water(tmp_path):
    """A CUDA graph captured while settling (observers off) must not be replayed by the run: with an even number
    of settling steps its buffers were the run's, and the probes read nothing (a review's finding; on an H100
    without the graph key's observer flag 160 of the 161 samples read 0 Pa, with it none)."""
    dt = prepare(SCENES / "submerged_block.toml", device="cuda:0", cache_directory=tmp_path / "cache").dt
    scene = load_scene(SCENES / "submerged_block.toml", {"time.settle": 400 * dt, "time.end": 0.1})
    summary = run_scene(scene, output=tmp_path / "run.h5", device="cuda:0", cache_directory=tmp_path / "cache")
    assert summary["settle_steps"] % 2 == 0, summary["settle_steps"]
    with h5py.File(tmp_path / "run.h5", "r") as f:
        pressure = f["observables/probes/column/pressure/value"][:]
    # every sample of the column (0.08-0.24 m deep: 780-2,400 Pa) reads the water, none a buffer nothing wrote
    unsampled = np.count_nonzero(~(pressure.min(axis=1) > 100.0))
    assert unsampled == 0, f"{unsampled} of {len(pressure)} samples read no water: {pressure.min(axis=1)[:20]}"
