"""Particle shifting (issue 15's remedy list; sph_kernels.shift_direction, kick_drift): what it does, and that it
is off by default because the impacts it was to calm measured worse with it (benchmarks/README.md)."""

import numpy as np
import pytest

from simulator.pipeline.run import prepare
from foundation.errors import SceneError
from simulator.config import load_scene

SCENE = """[scene]
name = "shift"
particle_spacing = 0.02
domain = {{ min = [0.0, 0.0, 0.0], max = [1.0, 0.5, 0.5] }}
[[fluid]]
min = [0.2, 0.1, 0.1]
max = [0.4, 0.3, 0.3]
velocity = [1.0, 0.0, 0.0]
[physics]
gravity = [0.0, 0.0, 0.0]
shifting = {shifting}
[time]
end = 0.1
"""


def displaced_after(tmp_path, shifting: float, steps=40) -> float:
    """A block gliding at 1 m/s without gravity, one interior particle moved 0.3 spacings off its lattice site:
    its offset from the site (the block's mean motion removed) after `steps` steps [spacings]."""
    path = tmp_path / f"shift-{shifting}.toml"
    path.write_text(SCENE.format(shifting=shifting))
    setup = prepare(path, device="cpu", cache_directory=tmp_path / "cache")
    x, v, rho = setup.solver.state()
    centre = np.argmin(np.linalg.norm(x - x.mean(axis=0), axis=1))
    x = x.copy()
    x[centre, 1] += 0.3 * 0.02
    setup.solver.load_state(x, v, rho, 0)
    setup.solver.advance(steps, setup.dt)
    x_end, _, _ = setup.solver.state()
    drift = (x_end - x).mean(axis=0)
    site = x[centre] - np.array([0.0, 0.3 * 0.02, 0.0]) + drift
    return float(np.linalg.norm(x_end[centre] - site) / 0.02)


def test_shifting_moves_a_displaced_particle_back_towards_even_spacing(tmp_path):
    still = displaced_after(tmp_path, 0.0)
    shifted = displaced_after(tmp_path, 2.0)
    assert still == pytest.approx(0.3, abs=0.02), f"without shifting nothing moves it back: {still:.3f} spacings"
    assert shifted < 0.5 * still, f"with A = 2 the offset is {shifted:.3f} spacings (without: {still:.3f})"


def test_shifting_is_off_by_default_and_refuses_a_negative_coefficient(tmp_path):
    path = tmp_path / "default.toml"
    path.write_text(SCENE.format(shifting=0).replace("shifting = 0\n", ""))
    assert load_scene(path).physics["shifting"] == 0.0
    path.write_text(SCENE.format(shifting=-1))
    with pytest.raises(SceneError, match=r"shifting.*a number ≥ 0"):
        load_scene(path)
