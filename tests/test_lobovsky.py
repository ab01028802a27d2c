"""Lobovský et al. 2014's dam break (H = 300 mm) at the coarsest spacing, read through the run's pressure probes:
when the surge hits sensor 1 on the far wall, against the experiment (every measure, finer: benchmarks/lobovsky.py,
benchmarks/README.md "Lobovský et al. 2014 pressure")."""

import math
import sys

from conftest import ROOT_DIR

sys.path.insert(0, str(ROOT_DIR / "benchmarks"))
import lobovsky  # noqa: E402

SPACING = 0.02
#: the impact's bound at this spacing: measured +56.4% (3,600 particles, on the grid's lattice; +48.0% with 3,150 on
#: the block's own before) on the CPU, the surge's thin front slowed by the wall friction, which scales with h
#: (without it +4.0%: `test_surge_without_wall_friction_arrives_on_time`); +17.5% at 0.01;
#: issue 14's 5% is for the benchmark's resolutions (benchmarks/README.md)
BOUND = 0.60


def impact_error(tmp_path, end_T: float, **overrides) -> tuple:
    """(relative error of sensor 1's impact time, simulated T, the experiment's T, the probe's (T, P), summary)."""
    path, summary = lobovsky.simulate(SPACING, "cpu", lobovsky.end_time(end_T), 20.0, tmp_path, overrides=overrides)
    probe = lobovsky.read_probes(path, SPACING)["S1"]
    measured = lobovsky.impact_time(*lobovsky.read_curve(lobovsky.CURVES / lobovsky.SENSORS["S1"]))
    simulated = lobovsky.impact_time(probe["T"], probe["wall"])
    return (simulated - measured) / measured, simulated, measured, (probe["T"], probe["wall"]), summary


def test_surge_reaches_sensor_1_at_coarse_spacing(tmp_path):
    # to t √(g/H) = 4.2: past the simulated impact (3.59), not the plateau window (to 5.5), which would double the
    # test's minute on the 2-core CPU
    error, simulated, measured, (T, P), summary = impact_error(tmp_path, 4.2)
    assert math.isfinite(simulated), f"sensor 1 never rose through p/(ρgH) = {lobovsky.IMPACT_LEVEL} by T = {T[-1]:.2f}"
    assert abs(error) < BOUND, (
        f"impact at sensor 1 (first rise through p/(ρgH) = {lobovsky.IMPACT_LEVEL}) at t √(g/H) = {simulated:.3f}, "
        f"the experiment's at {measured:.3f}: {error:+.1%} (spacing {SPACING}, {summary['particles']} particles)")
    # before the surge arrives the probe is dry and reads exactly 0 (its first nonzero sample comes 0.07 before
    # the impact): nothing but the surge sets the time
    assert (P[T < simulated - 0.2] == 0.0).all(), "sensor 1 read a pressure before the surge reached the wall"


def test_impact_check_fails_when_the_physics_is_wrong(tmp_path):
    """Half the gravity, read in the experiment's units: the same check must fail, or it tests nothing (measured:
    impact at T = 5.18, +113%)."""
    error, simulated, _, _, _ = impact_error(tmp_path, 5.6, **{"physics.gravity": [0.0, -4.905, 0.0]})
    assert not abs(error) < BOUND, f"half gravity still hit sensor 1 at T = {simulated:.3f} ({error:+.1%})"


#: without the walls' friction the surge arrives on time (measured +4.0% at this spacing, against +56.4% with the
#: default α = 0.05 against the walls; +0.5% at 0.01 against +17.5%: benchmarks/README.md, "The wall's friction is
#: what makes the surge late")
FREE_SLIP_BOUND = 0.10


def test_surge_without_wall_friction_arrives_on_time(tmp_path):
    """wall_friction = 0 (free slip): sensor 1's impact within 10% of the experiment's, where the default's is
    +56%: the friction against the walls, not the case or the probes, is what delays the surge."""
    error, simulated, measured, _, summary = impact_error(tmp_path, 3.2, **{"physics.wall_friction": 0.0})
    assert math.isfinite(simulated) and abs(error) < FREE_SLIP_BOUND, (
        f"free slip: impact at sensor 1 at t √(g/H) = {simulated:.3f}, the experiment's at {measured:.3f}: "
        f"{error:+.1%} (spacing {SPACING}, {summary['particles']} particles; bound ±{FREE_SLIP_BOUND:.0%})")
