"""The hydrostatic start (issue 15's remedy for still water that rings at the start; particles.hydrostatic_densities):
resting water starts at its depth's density, water in the air or moving at ρ0, and a tank starts still."""

import h5py
import numpy as np
import pytest
from conftest import SCENES

from simulator.pipeline.run import prepare, run_scene
from foundation.errors import SceneError
from simulator.config import load_scene


def scene_with(tmp_path, name: str, base: str, physics: str = "", replace=()) -> object:
    text = (SCENES / f"{base}.toml").read_text()
    for old, new in replace:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace("[physics]", f"[physics]\n{physics}"))
    return path


def start_densities(tmp_path, path):
    setup = prepare(path, device="cpu", cache_directory=tmp_path / "cache")
    x, _, rho = setup.solver.state()
    return setup, x, rho


def test_resting_water_starts_at_its_depths_density(tmp_path):
    setup, x, rho = start_densities(tmp_path, scene_with(tmp_path, "tank", "tank_at_rest"))
    p = setup.params
    expected = p.rest_density * (1 + 9.81 * (0.3 - x[:, 1]) / p.stiffness)  # the block's top at 0.3 m
    np.testing.assert_allclose(rho, expected, rtol=2e-6, err_msg="ρ0 (1 + g depth / k) under a 0.3 m column")
    assert rho.max() > p.rest_density * 1.0005, "the bottom layer is denser than ρ0"


def test_water_in_the_air_or_moving_starts_at_rest_density(tmp_path):
    raised = scene_with(tmp_path, "raised", "dam_break", replace=[("min = [0.0, 0.0, 0.0]\nmax = [0.2, 0.4, 0.1]",
                                                                 "min = [0.0, 0.1, 0.0]\nmax = [0.2, 0.4, 0.1]")])
    _, _, rho = start_densities(tmp_path, raised)
    assert np.all(rho == 1000.0), f"a block released in the air is in free fall: ρ {rho.min()}..{rho.max()}"
    moving = scene_with(tmp_path, "moving", "dam_break",
                        replace=[("max = [0.2, 0.4, 0.1]", "max = [0.2, 0.4, 0.1]\nvelocity = [0.5, 0.0, 0.0]")])
    _, _, rho = start_densities(tmp_path, moving)
    assert np.all(rho == 1000.0), "a block thrown is not still water"


def test_uniform_start_and_the_summation_density(tmp_path):
    _, _, rho = start_densities(tmp_path, scene_with(tmp_path, "uniform", "tank_at_rest", 'initial_density = "uniform"'))
    assert np.all(rho == 1000.0)
    with pytest.raises(SceneError, match=r'initial_density = "hydrostatic" needs density = "continuity"'):
        load_scene(scene_with(tmp_path, "bad", "tank_at_rest", 'density = "summation"\ninitial_density = "hydrostatic"'))
    assert load_scene(scene_with(tmp_path, "sum", "tank_at_rest", 'density = "summation"')).physics["initial_density"] == "uniform"


def speeds(tmp_path, name, physics, end=0.3):
    """The tank at rest's particle speeds, unsettled (settle = 0: the start itself, not settle.py's remedy)."""
    path = scene_with(tmp_path, name, "tank_at_rest", physics, replace=[("[time]", "[time]\nsettle = 0")])
    run_scene(path, output=tmp_path / f"{name}.h5", end_time=end, device="cpu", cache_directory=tmp_path / "cache")
    with h5py.File(tmp_path / f"{name}.h5", "r") as f:
        v = f["particles/fluid/velocity/value"][:]
        t = f["particles/fluid/velocity/time"][:]
    return t, np.linalg.norm(v, axis=2)


def test_a_tank_started_hydrostatic_does_not_ring_and_one_started_uniform_does(tmp_path):
    """Issue 15's still-water target: max speed below 0.05 √(gH) after 0.1 s (0.086 m/s for H = 0.3 m). Measured at
    0.02: the uniform start rings (mean speed 0.019 m/s at 0.1 s), the hydrostatic one 0.0055 m/s; after that both
    grow slowly as the cubic lattice rearranges near the walls (max 0.057 / 0.075 m/s at 0.3 s; by 0.85 s 0.106 m/s,
    over the bound: what settling removes, tests/test_settle.py). Both run unsettled, to see the start alone."""
    bound = 0.05 * np.sqrt(9.81 * 0.3)
    t, still = speeds(tmp_path, "hydrostatic", "")
    _, ringing = speeds(tmp_path, "uniform", 'initial_density = "uniform"')
    start = t <= 0.1 + 1e-9
    assert still[t >= 0.1].max() < bound, f"hydrostatic start: {still[t >= 0.1].max():.4f} m/s after 0.1 s (bound {bound:.3f})"
    calm, rung = still[start].mean(axis=1).max(), ringing[start].mean(axis=1).max()
    assert calm < 0.5 * rung, f"mean speed in the first 0.1 s: hydrostatic {calm:.4f} m/s, uniform {rung:.4f} m/s"
