"""The energy budget (issue 15): kinetic + potential + the equation of state's elastic energy, per frame. The
consistent scheme conserves it without viscosity and only loses it with; the paper's formulation gains it."""

import math

import h5py
import numpy as np
import pytest
import warp as wp
from conftest import ROOT_DIR, SCENES
from test_sph import constants

from simulator.sph import energy_kernels as ek
from simulator.sph.params import lattice_mass
from simulator.pipeline.run import run_scene


@wp.kernel
def elastic(rho: wp.array(dtype=float), c: ek.Constants, out: wp.array(dtype=wp.float64)):
    i = wp.tid()
    out[i] = ek.elastic_energy_per_mass(rho[i], c)


def test_elastic_energy_is_the_integral_of_p_over_rho_squared():
    c = constants()
    c.stiffness = 2.5e3
    rho = np.array([900.0, 1000.0, 1003.0, 1020.0, 1100.0], np.float32)
    out = wp.zeros(len(rho), dtype=wp.float64, device="cpu")
    wp.launch(elastic, dim=len(rho), inputs=[wp.array(rho, device="cpu"), c], outputs=[out], device="cpu")
    for r, e in zip(rho, out.numpy()):
        grid = np.linspace(1000.0, max(float(r), 1000.0), 20001)
        p = c.stiffness * (grid - 1000.0)
        integral = float(np.sum(0.5 * (p[1:] / grid[1:] ** 2 + p[:-1] / grid[:-1] ** 2) * np.diff(grid)))
        assert e == pytest.approx(integral, rel=1e-4, abs=1e-9), f"e({r}) = {e}, ∫ p/ρ² dρ = {integral}"


def budget_of(tmp_path, name, physics, end=0.5):
    scene = tmp_path / f"{name}.toml"
    text = (SCENES / "tank_at_rest.toml").read_text().replace("viscosity = 1.0e-3", "viscosity = 0.0")
    scene.write_text(text.replace("[physics]", f"[physics]\n{physics}"))
    summary = run_scene(scene, output=tmp_path / f"{name}.h5", end_time=end, device="cpu",
                        cache_directory=tmp_path / "cache")
    with h5py.File(tmp_path / f"{name}.h5", "r") as f:
        change = f["observables/energy_change/value"][:]
        parts = {k: f[f"observables/energy_{k}/value"][:] for k in ("kinetic", "potential", "elastic", "total")}
    return summary, change, parts


def test_inviscid_consistent_scheme_conserves_the_budget_and_the_papers_gains(tmp_path):
    summary, change, parts = budget_of(tmp_path, "consistent", "artificial_viscosity = 0.0")
    np.testing.assert_allclose(parts["total"], parts["kinetic"] + parts["potential"] + parts["elastic"], rtol=1e-12)
    assert parts["elastic"][-1] > 0.1 * parts["kinetic"][-1], "the settling column stores energy in compression"
    assert np.abs(change).max() < 0.005, f"inviscid tank: energy change {np.round(100 * change, 3)}% per frame"
    assert summary["energy_gain"] == pytest.approx(max(change.max(), 0.0))
    with pytest.warns(UserWarning, match=r"above its start, while friction only takes energy out: the paper's"):
        _, paper, _ = budget_of(tmp_path, "muller", 'artificial_viscosity = 0.0\nformulation = "muller"')
    assert paper[-1] > 0.5, f"the paper's pairing gains {100 * paper[-1]:.0f}% in 0.5 s (it heats a tank at rest)"


def test_a_dam_break_only_loses_energy(tmp_path):
    scene = tmp_path / "dam.toml"
    scene.write_text((SCENES / "dam_break.toml").read_text().replace("particle_spacing = 0.01",
                                                                       "particle_spacing = 0.02"))
    summary = run_scene(scene, output=tmp_path / "dam.h5", end_time=0.4, device="cpu", cache_directory=tmp_path / "c")
    with h5py.File(tmp_path / "dam.h5", "r") as f:
        change = f["observables/energy_change/value"][:]
        potential = f["observables/energy_potential/value"][:]
    assert change.max() < 0.002, f"energy change per frame {np.round(100 * change, 2)}%"
    assert summary["energy_change"] < -0.05, "friction, viscosity and the collision's stops take energy out"
    # the column's potential energy above the floor: n m g H / 2 (its centre of mass at 0.2 m)
    mass = lattice_mass(0.02, 0.04, 1000.0)
    assert potential[0] == pytest.approx(summary["particles"] * mass * 9.81 * 0.2, rel=1e-4)


def test_still_water_in_a_mesh_tank_starts_and_stays_still(tmp_path):
    """The armadillo as a tank, its fluid block written without regard to the grid (benchmarks/scenes): seeded on
    the grid's lattice, no wall sample starts over ρ0 (those above the water's surface start under it) and the water
    stays still (issue 15's target: below
    0.05 √(gH) after 0.1 s). Off the grid's lattice the samples started up to 16% over-dense, 4.4 m/s in 10 ms."""
    from simulator.pipeline.run import prepare

    scene = ROOT_DIR / "benchmarks/scenes/armadillo_tank.toml"
    setup = prepare(scene, device="cpu", cache_directory=tmp_path / "cache")
    rho_b = setup.solver.model.wall.rho.numpy()
    assert rho_b.max() < 1000.0 * (1 + 1e-3), f"wall samples start up to {rho_b.max():.1f} kg/m³ (no pressure: ≤ ρ0)"
    summary = run_scene(scene, output=tmp_path / "arm.h5", end_time=0.2, device="cpu",
                        cache_directory=tmp_path / "cache")
    with h5py.File(tmp_path / "arm.h5", "r") as f:
        x0 = f["particles/fluid/position/value"][0]
        speed = f["observables/max_speed/value"][:]
        time = f["observables/max_speed/time"][:]
        elastic0 = f["observables/energy_elastic/value"][0]
        potential0 = f["observables/energy_potential/value"][0]
    column = x0[:, 1].max() - x0[:, 1].min() + 0.01
    bound = 0.05 * math.sqrt(9.81 * column)
    assert speed[time >= 0.1].max() < bound, (f"max speed after 0.1 s {speed[time >= 0.1].max():.3f} m/s, "
                                              f"0.05 √(gH) = {bound:.3f} m/s")
    # the hydrostatic start stores the still column's own compression, g H / (2 c0²) of its potential energy
    # (0.02% here); off the grid's lattice the wall samples stored 2.95 J, 58% of it
    assert elastic0 < 1e-3 * potential0, (f"the start stores {elastic0:.3g} J in compression, "
                                          f"{elastic0 / potential0:.2%} of its potential energy (off the lattice: 58%)")
    assert summary["energy_gain"] < 0.01


def test_warnings_name_what_no_physics_explains():
    from simulator.sph.params import derive
    from simulator.pipeline.health import artefacts, compressed_start, free_fall_speed
    from simulator.config import load_scene

    params = derive(load_scene(SCENES / "dam_break.toml"), np.zeros(3))
    assert free_fall_speed(params) == pytest.approx(math.sqrt(2 * 9.81 * 0.4))
    calm = {"max_speed": 1.4 * free_fall_speed(params), "energy_change": 0.009}
    assert artefacts(3, calm, params, set()) == []
    warned = set()
    spray = {"max_speed": 1.6 * free_fall_speed(params), "energy_change": 0.02}
    messages = artefacts(3, spray, params, warned)
    assert "1.60 × the free-fall speed" in messages[0] and "2.0% above its start" in messages[1]
    assert "water hammer" in messages[0] and "density diffusion" not in messages[0], "the cause the budget found"
    assert artefacts(4, spray, params, warned) == [], "each warning once a run"
    assert "the start is compressed" in compressed_start({"energy_elastic": 2.95, "energy_potential": 5.07})
    assert compressed_start({"energy_elastic": 1e-9, "energy_potential": 5.07}) == ""
