"""Issue 15's targets in scenes written as a user writes them (benchmarks/scenes/, never tuned on), at their own
coarse spacings on the CPU: pours within 1.5× the free-fall speed with no particle rising over a spacing above its
release, still water in a mesh tank below 0.05 √(gH) after 0.1 s, and an energy budget that never gains. The two
pours that do not meet their targets yet are strict xfails with today's numbers: when a remedy fixes them, they
fail here until they are made plain tests."""


import pytest
from conftest import ROOT_DIR

from simulator.output.analysis import spray_scores
from simulator.pipeline.run import run_scene

SCENES = ROOT_DIR / "benchmarks/scenes"


@pytest.fixture(scope="module")
def scored(tmp_path_factory):
    """scored(name): the scene's scores, each scene run once for the module."""
    cache, folder = {}, tmp_path_factory.mktemp("user_scenes")

    def score(name: str) -> dict:
        if name not in cache:
            summary = run_scene(SCENES / f"{name}.toml", output=folder / f"{name}.h5", device="cpu",
                                cache_directory=folder / "cache")
            s = spray_scores(folder / f"{name}.h5")
            cache[name] = {"over_free_fall": s["speed_over_free_fall"], "risen": s["risen"],
                           "energy_gain": summary["energy_gain"], "after": s["max_speed_after_0.1s"],
                           "still_bound": s["still_bound_0.05_sqrt_gH"]}
        return cache[name]

    return score


def test_a_pour_onto_the_dragon_stays_within_free_fall(scored):
    s = scored("dragon_pour")  # measured 1.15×, 0 risen (before the remedies 1.22×, 1)
    assert s["over_free_fall"] < 1.5, f"max speed {s['over_free_fall']:.2f}× the free-fall speed"
    assert s["risen"] == 0, f"{s['risen']} particles rose over a spacing above their release"
    assert s["energy_gain"] < 0.01, f"energy gained {100 * s['energy_gain']:.2f}%"


def test_still_water_in_the_rocker_arm_starts_still(scored):
    s = scored("rocker_tank")  # measured 0.030 m/s against 0.054
    assert s["after"] < s["still_bound"], f"max speed after 0.1 s {s['after']:.3f} m/s, bound {s['still_bound']:.3f}"
    assert s["energy_gain"] < 0.01, f"energy gained {100 * s['energy_gain']:.2f}%"


@pytest.mark.parametrize("name", ["glass_pour", "funnel_bunny_pour"])
def test_the_pours_that_still_spray_never_gain_energy(scored, name):
    s = scored(name)  # the spray is energy concentrated into few particles at impacts, not energy made
    assert s["energy_gain"] < 0.01, f"{name}: energy gained {100 * s['energy_gain']:.2f}%"


@pytest.mark.xfail(strict=True, reason="issue 15 open: measured 1.83× free fall, 32 risen (thin-walled glass)")
def test_a_pour_into_a_thin_walled_glass_stays_within_free_fall(scored):
    s = scored("glass_pour")
    assert s["over_free_fall"] < 1.5 and s["risen"] == 0, (f"max speed {s['over_free_fall']:.2f}× free fall, "
                                                            f"{s['risen']} risen")


@pytest.mark.xfail(strict=True, reason="issue 15 open: measured 1.54× free fall, 10 risen (funnel onto the bunny)")
def test_a_pour_through_a_funnel_onto_the_bunny_stays_within_free_fall(scored):
    s = scored("funnel_bunny_pour")
    assert s["over_free_fall"] < 1.5 and s["risen"] == 0, (f"max speed {s['over_free_fall']:.2f}× free fall, "
                                                            f"{s['risen']} risen")


@pytest.mark.parametrize("name", ["glass_tap_pour", "dragon_tap"])
def test_a_tap_poured_into_the_glass_or_onto_the_dragon_stays_within_free_fall(scored, name):
    # the same water and meshes as glass_pour and dragon_pour, let in by a round nozzle (issue 19) in place of a
    # flat-bottomed block: measured 1.07× and 0.95× free fall, 0 risen (the dropped block into the glass: 1.83×, 32)
    s = scored(name)
    assert s["over_free_fall"] < 1.5, f"{name}: max speed {s['over_free_fall']:.2f}× the free-fall speed"
    assert s["risen"] == 0, f"{name}: {s['risen']} particles rose over a spacing above the nozzle"
    assert s["energy_gain"] < 0.01, f"{name}: energy gained {100 * s['energy_gain']:.2f}%"


def test_the_still_water_pressure_score_reads_hydrostatic_water_as_such():
    """analysis.interior_hydrostatic on a lattice block of water 0.12 m deep: at the densities of ρ0 g depth it reads
    within 0.5% (the surface estimated from the particles, half a spacing above the top layer); at ρ0 everywhere
    (no pressure) 100% off; a mesh tank's interior is found from the particles alone (no box walls)."""
    import numpy as np

    from simulator.output.analysis import interior_hydrostatic

    s, k = 0.01, 400.0
    params = {"stiffness": k, "rest_density": 1000.0, "h": 2 * s, "spacing": s}
    i = np.arange(12)
    x = (np.stack(np.meshgrid(i, i, i, indexing="ij"), -1).reshape(-1, 3) + 0.5) * s
    depth = 12 * s - x[:, 1]
    hydrostatic = interior_hydrostatic(x, 1000.0 * (1 + 9.81 * depth / k), params)
    assert hydrostatic["interior_particles"] > 100 and hydrostatic["worst_interior"] < 0.005, hydrostatic
    assert interior_hydrostatic(x, np.full(len(x), 1000.0), params)["worst_interior"] == 1.0


def test_still_water_in_the_rocker_arm_holds_hydrostatic_pressure_after_a_second(tmp_path):
    """Issue 15's still-water pressure target in a curved mesh tank: the interior's pressure over the last 0.1 s of
    a 1 s run within 2% of ρ0 g depth in every band of 2h (measured 0.34% settled, 0.46% before settle.py; the
    armadillo, 2.5 min, 1.55% settled, 1.20% before; unsettled both read 1.9-2.1% at 0.2 s)."""
    from simulator.config import load_scene

    run_scene(load_scene(SCENES / "rocker_tank.toml", {"time.end": 1.0}), output=tmp_path / "rocker.h5",
              device="cpu", cache_directory=tmp_path / "cache")
    s = spray_scores(tmp_path / "rocker.h5")
    assert s["still_pressure_worst_interior"] < 0.02, f"worst band {100 * s['still_pressure_worst_interior']:.2f}% " \
                                                      f"off ρ0 g depth: {s['still_pressure_bands']}"
    assert s["max_speed_after_0.1s"] < s["still_bound_0.05_sqrt_gH"], s["max_speed_after_0.1s"]
