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


def net_crossed(x, plane_x, inside):
    """(frames,) the net volume [m³] crossed through x = plane_x by each frame (since frame 0), counting particles
    inside(x) on either side of a crossing."""
    ahead = x[..., 0] >= plane_x
    ok = np.isfinite(x[1:, :, 0]) & np.isfinite(x[:-1, :, 0])
    near = inside(x[1:]) | inside(x[:-1])
    net = (ok & near & ~ahead[:-1] & ahead[1:]).sum(1) - (ok & near & ahead[:-1] & ~ahead[1:]).sum(1)
    return np.concatenate([[0.0], np.cumsum(net) * SPACING**3])


def crossing_rate(x, t, plane_x, inside, since):
    """[m³/s] the slope of the volume crossed through x = plane_x from `since` on (a least-squares line through
    the frames: the layers cross in steps, one every spacing / speed)."""
    crossed, later = net_crossed(x, plane_x, inside), t >= since - 1e-9
    return float(np.polyfit(t[later], crossed[later], 1)[0])


def in_disc(x):
    return np.hypot(x[..., 1] - 0.05, x[..., 2] - 0.1) <= RADIUS


@pytest.fixture(scope="module")
def pools(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pools")
    return {kind: run(tmp, POOL.replace("{kind}", kind), kind) for kind in ("inlet", "nozzle")}


def test_an_inlet_under_water_lets_in_its_rate_where_a_nozzle_is_blocked(pools):
    """The water let in (the file's rows after the pool's 4,000) crosses x = 0.03 (half a spacing past the plane,
    between two of the pool's lattice layers) at the asked rate, the slope from 0.1 s on."""
    asked = 13 * SPACING**2 * SPEED  # the disc of radius 2 spacings holds 13 lattice points
    rates = {kind: crossing_rate(out["x"][:, 4000:], out["t"], 0.03, in_disc, since=0.1)
             for kind, (_, out) in pools.items()}
    assert abs(rates["inlet"] / asked - 1) <= 0.02, f"inlet: {rates['inlet']:.4g} m³/s through its plane, asked {asked:.4g}"
    assert rates["nozzle"] < 0.2 * asked, f"the nozzle under water let in {rates['nozzle']:.4g}: the test tests less"
    assert pools["nozzle"][0]["blocked"] > 0


def test_no_other_water_enters_an_open_inlet_zone(pools):
    """The pool's own particles (the file's first 4,000 rows: seeded before any emitted) are never inside the open
    zone (its back on the wall at x = 0.005, its plane at x = 0.025, the disc and half a spacing)."""
    _, out = pools["inlet"]
    x = out["x"][1:, :4000]  # frame 0 is the state before the zone opened and took its water
    inside = (x[..., 0] >= 0.0) & (x[..., 0] < 0.025) & in_disc(x)
    assert not inside.any(), f"{int(inside.sum())} pool particle-frames inside the open zone"


def test_the_zone_counts_the_water_it_holds_off(tmp_path):
    """The pool presses on the open zone's sides: the particle-steps held off it are counted each frame (what a
    diverging run's message then names as the likely cause)."""
    from simulator.pipeline.run import prepare

    (tmp_path / "pool.toml").write_text(POOL.replace("{kind}", "inlet"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = prepare(tmp_path / "pool.toml", device="cpu", cache_directory=tmp_path / "cache")
        held = []
        for _ in range(5):
            setup.flows.advance(setup.solver, setup.substeps, setup.dt)
            held.append(setup.flows.held)
    assert max(held) > 0, held


def test_an_inlet_lets_in_from_start_to_stop_what_a_nozzle_would(tmp_path):
    """Opened late and closed early (0.05 to 0.2 s of a 0.3 s run): it lets in the layers a nozzle lets in over
    [start, stop) (8 of 13 points), and they cross its plane as a nozzle's would appear on it: none before start,
    a layer every spacing / speed from 0.05 s, all by 0.19 s, and still all at stop (the zone's last moment)."""
    text = POOL.replace("{kind}", "inlet").replace('kind = "inlet"', 'kind = "inlet"\nstart = 0.05\nstop = 0.2')
    summary, out = run(tmp_path, text, "window")
    assert summary["emitted"] == 8 * 13, summary["emitted"]
    crossed = net_crossed(out["x"][:, 4000:], 0.025, in_disc) / SPACING**3
    t = out["t"]
    assert crossed[t < 0.05 - 1e-9].max() == 0 and np.all(crossed[(t > 0.19 - 1e-9) & (t < 0.2 + 1e-9)] == 104), crossed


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
    monkeypatch.setattr(Solver, "take_inlet_work", lambda self: (0.0, 0))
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
    """One support radius (rounded up to whole spacings) behind the plane, depth / speed early (start and stop):
    as many layers as the same nozzle's; open at the run's end, fed to the end (the buffer's 3 layers more)."""
    inlet = Emitter("in", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.02, None, SPEED, None, 0.1, 0.3, "inlet")
    nozzle = resolve(inlet, SPACING, end=1.0, support=0.025)
    assert nozzle.buffer.depth == pytest.approx(0.03) and np.allclose(nozzle.points[:, 0], -0.03)
    assert nozzle.start == pytest.approx(0.1 - 0.03 / SPEED) and nozzle.stop == pytest.approx(0.3 - 0.03 / SPEED)
    assert (nozzle.buffer.start, nozzle.buffer.stop) == (nozzle.start, 0.3)  # open until the last layer crosses
    plain = resolve(Emitter("in", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.02, None, SPEED, None, 0.1, 0.3), SPACING, 1.0)
    assert capacity([nozzle], 0, 1.0) == capacity([plain], 0, 1.0)
    open_ended = resolve(Emitter("in", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.02, None, SPEED, None, 0.1, None, "inlet"),
                         SPACING, end=0.3, support=0.025)
    assert capacity([open_ended], 0, 0.3) == capacity([plain], 0, 0.3) + 3 * len(plain.points)


@pytest.mark.parametrize("change, message", [
    (lambda t: t.replace('kind = "inlet"', 'kind = "pump"'), "kind = 'pump' is not one of"),
    (lambda t: t.replace("centre = [0.025,", "centre = [0.005,"), "behind its plane"),
    (lambda t: t.replace("max = [0.2, 0.1, 0.2]", "max = [0.2, 0.1, 0.2]\n[[object]]\nmesh = \"slab.obj\""),
     "free space all that way"),
])
def test_a_bad_inlet_is_one_clear_line(tmp_path, change, message):
    """An unknown kind; a zone with no room behind its plane; a solid inside the zone (a slab filling the voxels
    from x = 0.01 to 0.02, between its back at 0.005 and its plane at 0.025, both free)."""
    import trimesh
    trimesh.creation.box(bounds=[[0.011, 0.0, 0.0], [0.019, 0.2, 0.2]]).export(tmp_path / "slab.obj")
    (tmp_path / "bad.toml").write_text(change(POOL.replace("{kind}", "inlet")))
    result = CliRunner().invoke(main, ["scene", str(tmp_path / "bad.toml"), "-o", str(tmp_path / "b.h5"),
                                       "--device", "cpu", "--cache-dir", str(tmp_path / "cache")])
    assert result.exit_code != 0 and message in result.output and "Traceback" not in result.output, result.output
    assert not (tmp_path / "b.h5").exists()
