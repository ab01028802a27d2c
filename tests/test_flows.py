"""Issue 19's emitters and sinks in a run, on CPU (a few hundred particles, seconds): the mass balance every
frame, the volume rate and the jet asked for, nothing emitted into a solid, a sink that holds the count steady,
an energy budget that counts what crosses the boundary, and clear refusals."""

import warnings

import h5py
import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

from cli.simulate import main
from simulator.pipeline.inflow import Flows
from simulator.pipeline.run import prepare, run_scene
from simulator.config import load_scene

SPACING = 0.01
TAP = f"""
[scene]
name = "tap"
particle_spacing = {SPACING}
domain = {{ min = [0.0, 0.0, 0.0], max = [0.2, 0.3, 0.2] }}
[[emitter]]
name = "tap"
centre = [0.1, 0.25, 0.1]
normal = [0.0, -1.0, 0.0]
radius = 0.02
{{flow}}
stop = 0.3
[[sink]]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.02, 0.2]
[time]
end = 0.4
output_rate = 100.0
"""


def run(tmp_path, text, name="tap", **keys):
    (tmp_path / f"{name}.toml").write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = run_scene(tmp_path / f"{name}.toml", output=tmp_path / f"{name}.h5", device="cpu",
                            cache_directory=tmp_path / "cache", **keys)
    with h5py.File(tmp_path / f"{name}.h5", "r") as f:
        series = {k: f[f"observables/{k}/value"][:] for k in ("particles", "emitted", "removed", "energy_change",
                                                               "inside_solid")}
        series["time"] = f["observables/particles/time"][:]
        series["position"] = f["particles/fluid/position/value"][:]
        series["velocity"] = f["particles/fluid/velocity/value"][:]
    return summary, series


@pytest.fixture(scope="module")
def tap(tmp_path_factory):
    return run(tmp_path_factory.mktemp("tap"), TAP.replace("{flow}", "rate = 1.0e-3"))


def test_emitted_minus_removed_is_live_every_frame(tap):
    summary, s = tap
    live = np.all(np.isfinite(s["position"]), axis=2).sum(axis=1)
    assert np.array_equal(s["particles"], live), "the live count is the stored particles"
    assert np.array_equal(s["emitted"] - s["removed"], s["particles"]), (s["emitted"], s["removed"], s["particles"])
    assert s["removed"][-1] > 0 and summary["emitted"] == s["emitted"][-1] == summary["capacity"]


def test_the_volume_rate_is_the_one_asked(tap):
    """The slope of the emitted volume (a particle stands for s³) over the frames while the nozzle is open: the
    layers enter one by one, so the slope, not a ratio at one time, is the rate."""
    _, s = tap
    open_ = (s["time"] > 0.0) & (s["time"] < 0.3)
    slope = np.polyfit(s["time"][open_], s["emitted"][open_] * SPACING**3, 1)[0]
    assert abs(slope / 1.0e-3 - 1) < 0.02, f"{slope:.4g} m³/s emitted against 1e-3 asked"


def test_the_jet_leaves_the_nozzle_at_the_asked_speed_and_width(tmp_path):
    _, s = run(tmp_path, TAP.replace("{flow}", "speed = 1.5"))
    x, v = s["position"][2], s["velocity"][2]  # frame 2, 0.1 s: the jet's head is well below the nozzle
    near = np.all(np.isfinite(x), axis=1) & (x[:, 1] > 0.25 - 2 * SPACING) & (x[:, 1] <= 0.25 + 1e-6)
    assert near.sum() >= 13, near.sum()
    speed = -v[near, 1]
    assert np.all(np.abs(speed / 1.5 - 1) < 0.05), f"leaving at {speed.min():.3f}-{speed.max():.3f} m/s, asked 1.5"
    radial = np.linalg.norm(x[near][:, [0, 2]] - [0.1, 0.1], axis=1)
    assert radial.max() <= 0.02 + 1e-6, f"the jet is {radial.max():.4f} m wide at the nozzle, its radius is 0.02"


def test_a_sink_keeps_the_count_steady_and_the_budget_counts_what_crosses(tmp_path):
    text = TAP.replace("{flow}", "speed = 1.0").replace("stop = 0.3", "").replace("end = 0.4", "end = 0.8")
    summary, s = run(tmp_path, text)
    late = s["time"] >= 0.4  # the column reaches the sink within 0.15 s; from then as many leave as enter
    assert np.ptp(s["particles"][late]) <= 2 * 13, s["particles"]  # within two layers of 13 points
    assert summary["energy_gain"] <= 0.01, f"energy gained {summary['energy_gain']:.2%} of what came in"


def test_no_particle_is_emitted_into_a_solid(tmp_path):
    trimesh.creation.box((0.04, 0.04, 0.04)).export(tmp_path / "box.obj")
    text = TAP.replace("{flow}", "speed = 1.0") + """
[[object]]
mesh = "box.obj"
translate = [0.08, 0.25, 0.1]
"""
    summary, s = run(tmp_path, text, name="covered")
    first = s["position"][1][np.all(np.isfinite(s["position"][1]), axis=1)]
    assert summary["emitted"] > 0 and np.all(first[:, 0] > 0.1 - 1e-6 - SPACING), "a point under the box emitted"
    assert s["inside_solid"].max() == 0


def test_a_nozzle_wholly_in_a_solid_is_refused_clearly(tmp_path):
    trimesh.creation.box((0.1, 0.1, 0.1)).export(tmp_path / "box.obj")
    (tmp_path / "buried.toml").write_text(TAP.replace("{flow}", "speed = 1.0") +
                                          '[[object]]\nmesh = "box.obj"\ntranslate = [0.1, 0.25, 0.1]\n')
    result = CliRunner().invoke(main, ["scene", str(tmp_path / "buried.toml"), "-o", str(tmp_path / "b.h5"),
                                       "--device", "cpu", "--cache-dir", str(tmp_path / "cache")])
    assert result.exit_code != 0 and "every point of its nozzle lies outside the domain or in a solid" in result.output
    assert "Traceback" not in result.output


@pytest.mark.parametrize("scene", ["tap", "pool", "inlet", "inlet-at-cut"])
def test_a_resumed_run_with_emitters_and_sinks_is_the_uninterrupted_one(tmp_path, scene):
    """Run to 0.25 s, resume to 0.45 s: every stored frame and every observable equal the run made in one go, bit
    for bit on the CPU. The tap has a layer in flight across the cut and particles drained before it; the pool's
    nozzle is under water, so the layers after the cut are blocked by the lists the resumed run rebuilds; the
    inlet's buffer holds its own particles across the cut (the resumed run finds them in its open zone); the late
    inlet's zone opens at the cut itself (its first layer due in the cut's last step), so the resumed run must
    open it, taking the pool's water there, as the uninterrupted run does, not find it open."""
    pool = POOL.replace("output_rate = 20.0", "output_rate = 100.0") + \
        '[[sink]]\nmin = [0.18, 0.0, 0.0]\nmax = [0.2, 0.2, 0.2]\n'
    inlet = pool.replace("centre = [0.1,", "centre = [0.025,").replace("speed = 0.5", 'speed = 0.5\nkind = "inlet"')
    text = {"tap": TAP.replace("{flow}", "speed = 1.3"), "pool": pool, "inlet": inlet,
            # the zone opens depth / speed = 0.04 s before start: a hair before the cut at 0.25 s
            "inlet-at-cut": inlet.replace('kind = "inlet"', 'kind = "inlet"\nstart = 0.289999')}[scene]
    (tmp_path / "tap.toml").write_text(text.replace("end = 0.4\n", "end = 0.45\n").replace("end = 0.1\n", "end = 0.45\n"))
    common = ["--device", "cpu", "--cache-dir", str(tmp_path / "cache"), "--quiet"]
    whole = ["scene", str(tmp_path / "tap.toml"), "-o", str(tmp_path / "whole.h5"), *common]
    cut = ["scene", str(tmp_path / "tap.toml"), "-o", str(tmp_path / "cut.h5"), *common]
    assert CliRunner().invoke(main, whole).exit_code == 0
    assert CliRunner().invoke(main, cut + ["--end-time", "0.25"]).exit_code == 0
    result = CliRunner().invoke(main, cut + ["--resume"])
    assert result.exit_code == 0, result.output
    with h5py.File(tmp_path / "whole.h5", "r") as a, h5py.File(tmp_path / "cut.h5", "r") as b:
        what = "blocked" if scene == "pool" else "removed"
        if scene == "inlet-at-cut":
            emitted = b["observables/emitted/value"]
            assert emitted[25] == 0 < emitted[26], f"the zone did not open just after the cut: {emitted[24:28]}"
        else:
            assert b[f"observables/{what}/value"][25] > 0, f"nothing {what} before the cut: the test tests less"
        for name in ("particles/fluid/position", "particles/fluid/velocity", "particles/fluid/density",
                     "observables/particles", "observables/emitted", "observables/removed", "observables/blocked",
                     "observables/energy_change", "observables/energy_in", "observables/energy_out"):
            assert np.array_equal(a[f"{name}/value"][:], b[f"{name}/value"][:], equal_nan=True), name


def test_the_shipped_glass_tap_pours_into_the_glass(tmp_path):
    """scenes/glass_tap.toml, coarse (0.01) for 0.3 s: the jet lands in the bowl, none of it in the glass's solid."""
    from conftest import ROOT_DIR

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = load_scene(ROOT_DIR / "scenes/glass_tap.toml", {"scene.particle_spacing": 0.01})
        summary = run_scene(scene, output=tmp_path / "g.h5", end_time=0.3, device="cpu",
                            cache_directory=tmp_path / "cache")
    with h5py.File(tmp_path / "g.h5", "r") as f:
        x = f["particles/fluid/position/value"][-1]
    x = x[np.all(np.isfinite(x), axis=1)]
    assert summary["emitted"] == len(x) > 500 and summary["inside_solid"] == 0
    in_bowl = (np.hypot(x[:, 0], x[:, 2]) < 0.1) & (x[:, 1] > 0.15) & (x[:, 1] < 0.36)
    assert in_bowl.mean() > 0.95, f"{1 - in_bowl.mean():.1%} of the water is outside the bowl after 0.3 s"


def test_the_shipped_dragon_pour_pours_the_papers_65536_particles():
    from conftest import ROOT_DIR
    from simulator.sph.emitters import capacity, resolve

    scene = load_scene(ROOT_DIR / "scenes/dragon_pour.toml")
    nozzles = [resolve(e, scene.particle_spacing, scene.time["end"]) for e in scene.emitters]
    assert [len(n.points) for n in nozzles] == [32 * 32] and nozzles[0].layers_due(scene.time["end"]) == 64
    assert capacity(nozzles, 0, scene.time["end"]) == 65_536


POOL = f"""
[scene]
name = "pool"
particle_spacing = {SPACING}
domain = {{ min = [0.0, 0.0, 0.0], max = [0.2, 0.2, 0.2] }}
[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.1, 0.2]
[[emitter]]
centre = [0.1, 0.05, 0.1]
normal = [1.0, 0.0, 0.0]
radius = 0.02
speed = 0.5
[time]
end = 0.1
output_rate = 20.0
"""


@pytest.mark.parametrize("gap", [Flows.MIN_GAP, 0.0])
def test_a_nozzle_under_water_emits_into_no_particle(tmp_path, monkeypatch, gap):
    """A nozzle inside a still pool, pointing sideways: at every layer, each particle that enters is at least
    0.75 spacings from every live particle (the points nearer are blocked); with the check off (gap 0) some
    enter nearer, so the check is what holds it."""
    monkeypatch.setattr(Flows, "MIN_GAP", gap)
    (tmp_path / "pool.toml").write_text(POOL)
    setup = prepare(tmp_path / "pool.toml", device="cpu", cache_directory=tmp_path / "cache")
    solver, flows = setup.solver, setup.flows
    nearest = []
    emit = solver.emit

    def recording_emit(x, v, inlet=-1):
        live = solver.fluid.x.numpy()[:solver.n]
        if len(x):
            nearest.append(np.linalg.norm(x[:, None] - live[None], axis=-1).min())
        return emit(x, v, inlet)

    monkeypatch.setattr(solver, "emit", recording_emit)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(2):
            flows.advance(solver, setup.substeps, setup.dt)
    assert flows.layers[0] >= 5 and nearest and flows.emitted > 0
    if gap:
        assert flows.blocked > 0 and min(nearest) >= 0.75 * SPACING - 1e-6, (min(nearest), flows.blocked)
    else:
        assert min(nearest) < 0.75 * SPACING, f"without the check the nearest was {min(nearest):.4f} m: tests nothing"


def test_probes_evaluated_on_the_frames_of_a_run_with_emitters_see_the_jet_arrive(tmp_path):
    """`simulate probes --scene` on a run whose frames hold a varying number of particles: a probe on the jet's
    axis reads nothing (NaN) before the jet reaches it and water's density once it flows past."""
    from simulator.output.probes import evaluate_on_frames

    summary, s = run(tmp_path, TAP.replace("{flow}", "speed = 1.0"))
    (tmp_path / "probe.toml").write_text('[[probe]]\nname = "axis"\npoint = [0.1, 0.15, 0.1]\n')
    series = evaluate_on_frames(tmp_path / "tap.h5", tmp_path / "probe.toml", device="cpu",
                                cache_directory=tmp_path / "cache")
    density = series["probes/axis/density"]["value"][:, 0]
    time = series["probes/axis/density"]["time"]
    arrival = 0.1 / 1.0  # 0.1 m below the nozzle at ≥ 1 m/s: not before 0.1 s
    assert np.all(np.isnan(density[time < 0.5 * arrival])), density  # NaN: no particle within reach
    during = (time > 0.15) & (time < 0.3)
    assert np.all(density[during] > 300), density  # inside the jet (its edge particles see part of a support)


def test_probes_sampled_during_an_emitting_run_keep_every_step(tmp_path):
    """A frame's steps run in chunks between layers; the in-run probe still samples every step once, in order,
    and reads the same as the probe evaluated on the stored frames at the frames' steps."""
    from simulator.output.probes import evaluate_on_frames

    # at 3 m/s a layer enters every 3.3 ms: three chunks a frame of 10 ms
    text = TAP.replace("{flow}", "speed = 3.0") + '[[probe]]\nname = "axis"\npoint = [0.1, 0.15, 0.1]\n'
    summary, _ = run(tmp_path, text)
    with h5py.File(tmp_path / "tap.h5", "r") as f:
        steps = f["observables/probes/axis/density/step"][:]
        sampled = f["observables/probes/axis/density/value"][:, 0]
        frame_steps = f["particles/fluid/position/step"][:]
    assert np.array_equal(steps, np.arange(summary["steps"] + 1)), (steps[:5], len(steps), summary["steps"])
    (tmp_path / "probe.toml").write_text('[[probe]]\nname = "axis"\npoint = [0.1, 0.15, 0.1]\n')
    on_frames = evaluate_on_frames(tmp_path / "tap.h5", tmp_path / "probe.toml", device="cpu",
                                   cache_directory=tmp_path / "cache")["probes/axis/density"]["value"][:, 0]
    assert np.allclose(sampled[frame_steps], on_frames, rtol=1e-4, equal_nan=True), (sampled[frame_steps], on_frames)


@pytest.mark.parametrize("change, message", [
    (lambda t: t.replace("radius = 0.02", "radius = 200.0"), "more than 10,000,000 a layer; check its radius"),
    (lambda t: t.split("[[sink]]")[0].replace("stop = 0.3", "start = 0.5") + "[time]\nend = 0.1\n",
     "no particle would ever be in the scene"),
])
def test_an_emitter_that_cannot_be_is_one_clear_line(tmp_path, change, message):
    (tmp_path / "bad.toml").write_text(change(TAP.replace("{flow}", "speed = 1.0")))
    result = CliRunner().invoke(main, ["scene", str(tmp_path / "bad.toml"), "-o", str(tmp_path / "b.h5"),
                                       "--device", "cpu", "--cache-dir", str(tmp_path / "cache")])
    assert result.exit_code != 0 and message in result.output and "Traceback" not in result.output, result.output
    assert not (tmp_path / "b.h5").exists()


def test_an_emitter_only_scene_without_a_domain_gets_a_grid_around_its_nozzle(tmp_path):
    text = ("[scene]\nparticle_spacing = 0.01\n[[emitter]]\ncentre = [0.0, 0.3, 0.0]\nnormal = [0, -1, 0]\n"
            "radius = 0.02\nspeed = 1.0\n[time]\nend = 0.05\n")
    summary, s = run(tmp_path, text, name="bare")
    assert summary["emitted"] > 0 and s["particles"][-1] == summary["emitted"]


@pytest.mark.parametrize("neighbors, density", [("sorted", "continuity"), ("linked", "summation")])
def test_a_sinks_drain_on_the_device_keeps_the_others_in_order_and_counts_what_it_took(tmp_path, neighbors, density):
    """Solver.drain against the host's reckoning on the pool: the particles outside the box stay, in their order,
    in the first slots; the count and the kinetic + potential + elastic energy of those inside come out as the
    host computes them (Flows.energy, Flows.elastic; the device forms each term in float32, as the budget does)."""
    (tmp_path / "pool.toml").write_text(POOL + f'[physics]\ndensity = "{density}"\n')
    setup = prepare(tmp_path / "pool.toml", device="cpu", cache_directory=tmp_path / "cache", neighbors=neighbors)
    solver, flows = setup.solver, setup.flows
    solver.advance(5, setup.dt)
    assert solver.drain([np.full(3, 5.0)], [np.full(3, 6.0)]) == (0, 0.0)  # a box the water is not in
    n = solver.n
    x, v = solver.fluid.x.numpy()[:n].copy(), solver.fluid.v.numpy()[:n].copy()
    rho, ids = solver.fluid.rho.numpy()[:n].copy(), solver.fluid.ids.numpy()[:n].copy()
    lower, upper = np.array([0.0, 0.0, 0.0]), np.array([0.2, 0.05, 0.07])
    inside = np.all((x >= lower) & (x <= upper), axis=1)
    expected = flows.energy(x[inside], v[inside]) + flows.elastic(rho[inside], solver.gradient.value())
    gone, energy = solver.drain([lower], [upper])
    assert gone == int(inside.sum()) > 0 and solver.n == n - gone
    assert np.array_equal(solver.fluid.ids.numpy()[:solver.n], ids[~inside])
    assert np.array_equal(solver.fluid.x.numpy()[:solver.n], x[~inside])
    assert energy == pytest.approx(expected, rel=1e-6), (energy, expected)
