"""Density diffusion (δ-SPH, issue 15's first remedy; continuity_kernels.py): what it must fix, what it must not
break, and the scene keys that set it."""

import math

import h5py
import numpy as np
import pytest
from conftest import SCENES
from simulator.output.analysis import density_noise
from simulator.sph.params import DIFFUSION_FACTOR, derive
from simulator.pipeline.run import run_scene
from foundation.errors import SceneError
from simulator.config import load_scene


def dam_break(tmp_path, delta: float, end=0.47):
    scene = tmp_path / f"dam-{delta}.toml"
    text = (SCENES / "dam_break.toml").read_text().replace("particle_spacing = 0.01", "particle_spacing = 0.02")
    scene.write_text(text.replace("[physics]", f"[physics]\ndensity_diffusion = {delta}"))
    out = tmp_path / f"dam-{delta}.h5"
    summary = run_scene(scene, output=out, end_time=end, device="cpu", cache_directory=tmp_path / "cache")
    with h5py.File(out, "r") as f:
        x = f["particles/fluid/position/value"][-1]
        rho = f["particles/fluid/density/value"][-1]
    return summary, x, rho


def test_diffusion_removes_the_integrated_densitys_noise_after_a_dam_break(tmp_path):
    """Without it the continuity density carries the surge's impact noise and drifts where particles leave the bulk
    (measured at 0.47 s: 1.45% RMS, ρ down to 0.57 ρ0); δ = 0.1 measured 0.07%."""
    rows = {}
    for delta in (0.0, 0.1):
        summary, x, rho = dam_break(tmp_path, delta)
        h = 2 * 0.02
        rows[delta] = (density_noise(x, rho, h, 1000.0), float(rho.min()), summary["energy_gain"])
        # the summary keeps compression and expansion apart; max_density_error is the compression (its old name)
        assert summary["max_density_error"] == summary["max_compression"] > 0
        assert summary["max_expansion"] >= 1 - rho.min() / 1000.0 - 1e-6, "the last frame's expansion is in the max"
    (noisy, low, _), (smooth, floor, gain) = rows[0.0], rows[0.1]
    assert noisy > 0.005, f"without diffusion the noise is {100 * noisy:.2f}% (the failure this remedy is for)"
    assert smooth < 0.2 * noisy, f"δ = 0.1: density noise {100 * smooth:.3f}% against {100 * noisy:.3f}% without"
    assert floor > low, f"δ = 0.1: lowest density {floor:.0f} against {low:.0f} kg/m³ without"
    assert gain < 0.01, f"δ = 0.1: the energy budget gained {100 * gain:.2f}% (a dam break may only lose)"


def test_diffusion_is_refused_with_the_summation_density_and_when_negative(tmp_path):
    text = (SCENES / "tank_at_rest.toml").read_text()
    scene = tmp_path / "summation.toml"
    scene.write_text(text.replace("[physics]", '[physics]\ndensity = "summation"\ndensity_diffusion = 0.1'))
    with pytest.raises(SceneError, match=r'density_diffusion = 0.1 needs density = "continuity"'):
        load_scene(scene)
    scene.write_text(text.replace("[physics]", "[physics]\ndensity_diffusion = -0.1"))
    with pytest.raises(SceneError, match=r"density_diffusion.*a number ≥ 0"):
        load_scene(scene)
    scene.write_text(text.replace("[physics]", '[physics]\ndensity = "summation"'))
    assert load_scene(scene).physics["density_diffusion"] == 0.0, "summation's default: no diffusion"


def test_a_large_delta_shortens_the_step_to_the_diffusion_limit(tmp_path):
    """Explicit diffusion is stable only for D dt / (h/2)² below ~0.25 (the cup pour went unstable at 0.32):
    a δ the CFL step would break takes the diffusion limit instead."""
    text = (SCENES / "dam_break.toml").read_text()
    scene = tmp_path / "large.toml"
    dts = {}
    for delta in (0.1, 0.5):
        scene.write_text(text.replace("[physics]", f"[physics]\ndensity_diffusion = {delta}"))
        params = derive(load_scene(scene), np.zeros(3))
        dts[delta] = params.dt_limit
        stability = delta * 0.5 * params.h * params.sound_speed * params.dt_limit / (0.5 * params.h) ** 2
        assert stability <= DIFFUSION_FACTOR + 1e-9, f"δ = {delta}: D dt / (h/2)² = {stability:.3f}"
    assert dts[0.5] < dts[0.1], f"dt {dts[0.5]:.3g} s at δ = 0.5 against {dts[0.1]:.3g} s at 0.1"
    assert dts[0.5] == pytest.approx(DIFFUSION_FACTOR * 0.5 * params.h / (0.5 * params.sound_speed), rel=1e-9)
    assert math.isfinite(dts[0.1])
