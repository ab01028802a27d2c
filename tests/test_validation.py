"""Accuracy against experiment and hydrostatics at coarse resolution (finer in benchmarks/validate.py), and the
named stability cases of issue 4: each asserts with its numbers in the message."""

import warnings

import numpy as np
import pytest

from conftest import ROOT_DIR, SCENES
from simulator.output import analysis
from simulator.pipeline.run import prepare, run_scene

VALIDATION = ROOT_DIR / "tests" / "data" / "validation"
MARTIN_MOYCE = VALIDATION / "martin_moyce_n2_2_a2.25in_pysph.csv"


def scene_variant(tmp_path, name, **replace):
    text = (SCENES / f"{name}.toml").read_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def dam_break_front_error(tmp_path, **replace):
    scene = scene_variant(tmp_path, "dam_break", **{"particle_spacing = 0.01": "particle_spacing = 0.02",
                                                     "end = 0.5": "end = 0.35", "output_rate = 30.0": "output_rate = 100.0",
                                                     **replace})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_scene(scene, output=tmp_path / "db.h5", device="cpu", cache_directory=tmp_path / "c")
    t, x, _, _ = analysis.read_run(tmp_path / "db.h5")
    return analysis.martin_moyce_error(t, analysis.surge_front(x), 0.2, MARTIN_MOYCE)


def test_dam_break_front_follows_martin_and_moyce_at_coarse_resolution(tmp_path):
    error = dam_break_front_error(tmp_path)
    # measured 5.5% at spacing 0.02 (1,000 particles, CFL 0.4); issue 4's 5% is for the benchmark resolutions
    assert error["rms_relative_error"] < 0.15, (
        f"surge front RMS error {error['rms_relative_error']:.1%} over {error['points']} points for T ≤ 3 "
        f"(simulated Z {np.round(error['Z_simulated'], 2)}, experiment {np.round(error['Z_reference'], 2)})")


def test_dam_break_check_fails_when_the_physics_is_wrong(tmp_path):
    """Half the gravity: the same check must fail, or it tests nothing."""
    error = dam_break_front_error(tmp_path, **{"[physics]": "[physics]\ngravity = [0.0, -4.905, 0.0]"})
    assert error["rms_relative_error"] > 0.15, f"half gravity still gave {error['rms_relative_error']:.1%}"


@pytest.mark.parametrize("density", ["summation", "continuity"])
def test_tank_settles_to_hydrostatic_pressure(tmp_path, density):
    out = tmp_path / "tank.h5"
    scene = scene_variant(tmp_path, "tank_at_rest", **{"[physics]": f'[physics]\ndensity = "{density}"'})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_scene(scene, output=out, end_time=2.0, device="cpu", cache_directory=tmp_path / "c")
    t, x, rho, params = analysis.read_run(out)
    # the column starts at uniform density and oscillates about hydrostatics while it settles (±40% per frame in
    # the first second): the state it settles to is the mean over the frames of the second half
    profiles = [analysis.hydrostatic_profile(x[i], rho[i], params, (0, 0, 0), (0.4, 0.4, 0.2))
                for i in range(len(t)) if t[i] >= 0.5 * t[-1] - 1e-9]
    interior = np.mean([[b["interior"] for b in p["bands"]] for p in profiles], axis=0)
    near_wall = np.mean([[b["near_wall"] for b in p["bands"]] for p in profiles], axis=0)
    surface = np.mean([p["surface"] for p in profiles])
    # measured over 1-2 s, spacing 0.02, at the earlier c0 = 10 √(2gH) (issue 4's targets: interior 2%, near walls
    # 5%, surface 1%; at today's 20 × and over 10 s: benchmarks/README.md):
    # summation: interior +3.0%, near walls +3.5%, surface 0.2954 m: the top layers pack denser (benchmarks/README.md);
    # continuity: interior -0.4%, near walls -0.0%, surface 0.2990 m. Before: the lattice's gradient correction
    # instead of the calibrated one gave +5%; wall samples without a pressure of their own +18% near walls
    bound = {"summation": (0.04, 0.05, 0.01), "continuity": (0.02, 0.05, 0.003)}[density]
    where = f"{density} density, mean over 1-2 s"
    assert np.abs(interior - 1).max() < bound[0], f"interior pressure / hydrostatic {interior} ({where})"
    assert np.abs(near_wall - 1).max() < bound[1], f"near-wall pressure / hydrostatic {near_wall} ({where})"
    assert abs(surface - 0.3) < bound[2], f"free surface at {surface:.4f} m ({where}), started at 0.3 m"


def test_too_low_stiffness_warns(tmp_path):
    scene = scene_variant(tmp_path, "dam_break", **{"[physics]": "[physics]\nsound_speed = 5.0"})
    with pytest.warns(UserWarning, match="density error .* exceeds"):
        run_scene(scene, output=tmp_path / "soft.h5", end_time=0.2, device="cpu", cache_directory=tmp_path / "c")


def test_fluid_overlapping_a_solid_and_the_domain_edge_is_removed_and_counted(tmp_path):
    """A block through the dragon and past the wall: what cannot start is counted, the rest runs."""
    scene = scene_variant(tmp_path, "dragon_box", **{'mesh = "meshes/dragon_50k.obj"':
                                                     f'mesh = "{(SCENES / "meshes/dragon_50k.obj").as_posix()}"',
                                                     "particle_spacing = 0.01": "particle_spacing = 0.04",
                                                     "min = [-0.16, 0.45, -0.16]": "min = [-0.6, 0.0, -0.16]",
                                                     "max = [0.16, 1.09, 0.16]": "max = [0.2, 0.3, 0.16]"})
    setup = prepare(scene, device="cpu", cache_directory=tmp_path / "c")
    removed = setup.removed
    assert removed["inside_solid"] > 0 and removed["outside_domain"] > 0, removed
    setup.solver.advance(10, setup.dt)
    diag = setup.solver.diagnostics()
    assert diag["inside_solid"] == 0 and diag["nonfinite"] == 0, diag
