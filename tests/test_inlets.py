"""Issue 19's inlets (`kind = "inlet"`, DualSPHysics' buffer zones), on CPU: an inlet under water lets in exactly
its rate and leaves the pool calm where a nozzle is blocked; the energy budget counts the inlet's work; a channel
fed by an inlet and drained by a sink settles to a steady flow; clear refusals."""

import warnings

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from cli.simulate import main
from simulator.config.flows import Emitter
from simulator.pipeline.run import run_scene
from simulator.sph.emitters import capacity, resolve
from simulator.sph.solver import Solver

SPACING = 0.01
SPEED = 0.5
# a pool 0.1 m deep fed sideways through a disc in its wall (the buffer zone against the wall, its plane 2.5 cm in)
POOL = f"""
[scene]
name = "pool"
particle_spacing = {SPACING}
domain = {{ min = [0.0, 0.0, 0.0], max = [0.2, 0.2, 0.2] }}
[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.1, 0.2]
[[emitter]]
centre = [0.025, 0.05, 0.1]
normal = [1.0, 0.0, 0.0]
radius = 0.02
speed = {SPEED}
kind = "{{kind}}"
[time]
end = 0.3
output_rate = 100.0
"""
RADIUS = 0.02 + SPACING / 2  # the disc's lattice points and half a spacing


def run(tmp_path, text, name):
    (tmp_path / f"{name}.toml").write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = run_scene(tmp_path / f"{name}.toml", output=tmp_path / f"{name}.h5", device="cpu",
                            cache_directory=tmp_path / "cache")
    with h5py.File(tmp_path / f"{name}.h5", "r") as f:
        out = {"x": f["particles/fluid/position/value"][:], "v": f["particles/fluid/velocity/value"][:],
               "t": f["particles/fluid/position/time"][:],
               **{k: f[f"observables/{k}/value"][:] for k in ("particles", "removed", "energy_change")}}
    return summary, out


def crossing_rate(x, t, plane_x, inside, since):
    """[m³/s] net volume crossing x = plane_x between frames, of particles inside(x) on either side, from `since`."""
    ahead = x[..., 0] >= plane_x
    ok = np.isfinite(x[1:, :, 0]) & np.isfinite(x[:-1, :, 0])
    near = inside(x[1:]) | inside(x[:-1])
    net = (ok & near & ~ahead[:-1] & ahead[1:]).sum(1) - (ok & near & ahead[:-1] & ~ahead[1:]).sum(1)
    first = int(np.searchsorted(t, since))
    return net[first:].sum() * SPACING**3 / (t[-1] - t[first])


def in_disc(x):
    return np.hypot(x[..., 1] - 0.05, x[..., 2] - 0.1) <= RADIUS


@pytest.fixture(scope="module")
def pools(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pools")
    return {kind: run(tmp, POOL.replace("{kind}", kind), kind) for kind in ("inlet", "nozzle")}


def test_an_inlet_under_water_lets_in_its_rate_where_a_nozzle_is_blocked(pools):
    asked = 13 * SPACING**2 * SPEED  # the disc of radius 2 spacings holds 13 lattice points
    rates = {kind: crossing_rate(out["x"], out["t"], 0.025, in_disc, since=0.1) for kind, (_, out) in pools.items()}
    assert abs(rates["inlet"] / asked - 1) <= 0.02, f"inlet: {rates['inlet']:.4g} m³/s through its plane, asked {asked:.4g}"
    assert rates["nozzle"] < 0.2 * asked, f"the nozzle under water let in {rates['nozzle']:.4g}: the test tests less"
    assert pools["inlet"][0]["blocked"] == 0 and pools["nozzle"][0]["blocked"] > 0


def test_an_inlet_under_water_leaves_the_pool_calm_and_makes_no_energy(pools):
    """Away from its jet (more than 6 cm off its axis) the pool moves slower than 0.3 × the inflow, and the energy
    budget (the inlet's work counted as energy brought in) never gains more than 1%."""
    summary, out = pools["inlet"]
    speed = np.linalg.norm(out["v"], axis=2)
    far = np.hypot(out["x"][..., 1] - 0.05, out["x"][..., 2] - 0.1) > 0.06
    calm = float(np.nanmax(np.where(far, speed, np.nan)))
    assert calm < 0.3 * SPEED, f"the pool away from the jet reached {calm:.3f} m/s (inflow {SPEED} m/s)"
    assert np.nanmax(out["energy_change"]) <= 0.01, f"energy gained {np.nanmax(out['energy_change']):+.2%}"


def test_the_budget_counts_the_inlets_work(tmp_path, monkeypatch):
    """Without the inlet's work against the pool's pressure counted as energy brought in, the same run's budget
    gains (the counting is what keeps it honest)."""
    monkeypatch.setattr(Solver, "take_inlet_work", lambda self: 0.0)
    _, out = run(tmp_path, POOL.replace("{kind}", "inlet").replace("end = 0.3", "end = 0.2"), "uncounted")
    assert np.nanmax(out["energy_change"]) > 0.01, f"gain uncounted {np.nanmax(out['energy_change']):+.2%}: tests nothing"


CHANNEL = f"""
[scene]
name = "channel"
particle_spacing = {SPACING}
domain = {{ min = [0.0, 0.0, 0.0], max = [0.3, 0.15, 0.06] }}
[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.3, 0.045, 0.06]
[[emitter]]
name = "inflow"
kind = "inlet"
centre = [0.025, 0.03, 0.03]
normal = [1.0, 0.0, 0.0]
size = [0.06, 0.06]
speed = 0.3
[[sink]]
face = "x+"
[time]
end = 2.0
output_rate = 50.0
"""


def test_a_channel_fed_by_an_inlet_and_drained_by_a_sink_flows_steadily(tmp_path):
    """A channel 0.3 m long started near its flowing depth, an inlet over its whole section (0.3 m/s), a sink in
    its far end: over the last second the particle count holds (its mean over each half within 2%; a layer of 36
    enters every 33 ms, the sink drains once a frame, so the count itself steps by tens) and the sink takes the
    inlet's rate within 5%."""
    _, out = run(tmp_path, CHANNEL, "channel")
    asked = 0.3 * 0.06 * 0.06
    last = out["t"] >= out["t"][-1] - 1.0 - 1e-9
    count = out["particles"][last]
    halves = count[:len(count) // 2].mean(), count[len(count) // 2:].mean()
    assert abs(halves[1] - halves[0]) <= 0.02 * count.mean(), f"mean count {halves[0]:.0f} then {halves[1]:.0f}"
    removed = out["removed"][last]
    outflow = (removed[-1] - removed[0]) * SPACING**3 / (out["t"][last][-1] - out["t"][last][0])
    assert abs(outflow / asked - 1) <= 0.05, f"the sink took {outflow:.4g} m³/s, the inlet lets in {asked:.4g}"


def test_an_inlets_layers_enter_a_buffer_depth_behind_its_plane():
    """One support radius (rounded up to whole spacings) behind the plane, as many intervals early; the buffer's
    layers count in the capacity."""
    inlet = Emitter("in", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.02, None, SPEED, None, 0.1, 0.3, "inlet")
    nozzle = resolve(inlet, SPACING, end=1.0, support=0.025)
    assert nozzle.buffer.depth == pytest.approx(0.03) and np.allclose(nozzle.points[:, 0], -0.03)
    assert nozzle.start == pytest.approx(0.1 - 0.03 / SPEED)
    plain = resolve(Emitter("in", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.02, None, SPEED, None, 0.1, 0.3), SPACING, 1.0)
    assert capacity([nozzle], 0, 1.0) == capacity([plain], 0, 1.0) + 3 * len(plain.points)


@pytest.mark.parametrize("change, message", [
    (lambda t: t.replace('kind = "inlet"', 'kind = "pump"'), "kind"),
    (lambda t: t.replace("centre = [0.025,", "centre = [0.005,"), "behind its plane"),
])
def test_a_bad_inlet_is_one_clear_line(tmp_path, change, message):
    (tmp_path / "bad.toml").write_text(change(POOL.replace("{kind}", "inlet")))
    result = CliRunner().invoke(main, ["scene", str(tmp_path / "bad.toml"), "-o", str(tmp_path / "b.h5"),
                                       "--device", "cpu", "--cache-dir", str(tmp_path / "cache")])
    assert result.exit_code != 0 and message in result.output and "Traceback" not in result.output, result.output
    assert not (tmp_path / "b.h5").exists()
