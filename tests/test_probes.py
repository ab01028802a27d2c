"""Probes, gauges and forces against hydrostatics and Archimedes, on the CPU: a tank at rest with a block held
under water; the samples' clock; evaluating probes afterwards on stored frames; user errors."""

import json

import h5py
import numpy as np
import pytest
import trimesh
import warp as wp
from click.testing import CliRunner
from conftest import SCENES

from cli.simulate import main
from simulator.sph import observe
from simulator.sph.params import lattice_mass
from simulator.pipeline.run import prepare, run_scene
from foundation.errors import SceneError
from simulator.config import Probe
from voxelizer.grid import GridSpec, VoxelGrid

SPACING = 0.02
SURFACE = 0.30  # the seeded column's height: the weight above a depth is ρ0 g (SURFACE − y) per area
G = 9.81
RHO0 = 1000.0
BLOCK = 0.12  # edge [m] of the scene's block: every face on a voxel plane, so its voxels are its volume
SETTLED = 0.5  # [s]: averages over t ≥ SETTLED, past the start's acoustic ringing (no hydrostatic start yet)

PROBES = """
[[probe]]
name = "column"
line = { start = [0.06, 0.06, 0.07], end = [0.06, 0.22, 0.07], count = 5 }
[[gauge]]
name = "level"
start = [0.06, 0.01, 0.07]
end = [0.06, 0.39, 0.07]
"""


@pytest.fixture(scope="module")
def tank(tmp_path_factory):
    """scenes/submerged_block.toml as shipped: 1 s at spacing 0.02 (4,284 particles)."""
    out = tmp_path_factory.mktemp("probes")
    summary = run_scene(SCENES / "submerged_block.toml", output=out / "tank.h5", device="cpu",
                        cache_directory=out / "cache")
    return out, summary


def series(path, name):
    with h5py.File(path, "r") as f:
        group = f[f"observables/{name}"]
        return group["value"][:], group["time"][:], group["step"][:]


def settled_mean(path, name):
    value, time, _ = series(path, name)
    return value[time >= SETTLED].mean(axis=0)


def test_probes_read_hydrostatic_pressure(tank):
    out, _ = tank
    with h5py.File(out / "tank.h5", "r") as f:
        y = f["observables/probes/column/position"][:, 1]
    expected = RHO0 * G * (SURFACE - y)
    measured = settled_mean(out / "tank.h5", "probes/column/pressure")
    error = measured / expected - 1
    assert np.abs(error).max() < 0.02, (f"pressure at depths {np.round(SURFACE - y, 3)} m: {np.round(measured)} Pa "
                                        f"against ρ0 g depth {np.round(expected)} Pa ({np.round(100 * error, 2)}%)")
    kernel_sum = settled_mean(out / "tank.h5", "probes/column/kernel_sum")
    assert np.all(np.abs(kernel_sum - 1) < 0.06), f"kernel sum inside the water {kernel_sum}, about 1 expected"


def test_gauge_reads_the_free_surface_within_half_a_spacing(tank):
    out, _ = tank
    surface, time, _ = series(out / "tank.h5", "gauges/level/surface")
    with h5py.File(out / "tank.h5", "r") as f:
        x = f["particles/fluid/position/value"][-1]
    near = np.hypot(x[:, 0] - 0.06, x[:, 2] - 0.07) < SPACING
    top = x[near, 1].max() + SPACING / 2  # the top layer's particles fill half a spacing above them
    assert abs(surface[-1, 1] - top) < SPACING / 2, (f"gauge surface {surface[-1, 1]:.4f} m, top particle near the "
                                                     f"gauge + s/2 = {top:.4f} m")
    assert abs(surface[time >= SETTLED, 1].mean() - SURFACE) < SPACING / 2, "the gauge against the column's height"
    level, _, _ = series(out / "tank.h5", "gauges/level/level")
    np.testing.assert_allclose(level, surface[:, 1] - 0.01, atol=1e-6, err_msg="level = distance from the start")


def test_submerged_block_feels_the_buoyancy_of_its_volume(tank):
    out, summary = tank
    # the block's voxels are its volume (faces on voxel planes): as many lattice sites were removed as it covers
    assert summary["removed_particles"]["inside_solid"] == round((BLOCK / SPACING) ** 3)
    buoyancy = RHO0 * G * BLOCK ** 3
    force = settled_mean(out / "tank.h5", "forces/block/force")
    assert abs(force[1] / buoyancy - 1) < 0.03, (f"upward force on the block {force[1]:.3f} N (mean over "
                                                 f"t ≥ {SETTLED} s), Archimedes {buoyancy:.3f} N")
    assert np.hypot(force[0], force[2]) < 0.01 * buoyancy, f"sideways force on the block {force}"


def test_walls_carry_the_waters_weight(tank):
    """At rest the walls hold the water up: the force on all of them together is its weight, ρ0 s³ g per
    particle (the water a particle stands for, observe_kernels.wall_forces_kernel)."""
    out, summary = tank
    weight = summary["particles"] * RHO0 * SPACING ** 3 * G
    total = settled_mean(out / "tank.h5", "forces/domain/force") + settled_mean(out / "tank.h5", "forces/block/force")
    assert abs(-total[1] / weight - 1) < 0.01, f"walls carry {-total[1]:.2f} N, the water weighs {weight:.2f} N"
    # with the particle mass instead the walls would carry m / (ρ0 s³) of it: the check can tell the two apart
    assert abs(lattice_mass(SPACING, 2 * SPACING, RHO0) / (RHO0 * SPACING ** 3) - 1) > 0.1


def test_samples_follow_their_rate_from_the_first_to_the_last_state(tank):
    out, summary = tank
    with h5py.File(out / "tank.h5", "r") as f:
        dt = f["parameters"].attrs["dt"]
        every = {name: f[f"observables/{name}"].attrs["every_steps"]
                 for name in ("probes/column", "probes/beside", "forces/block")}
    assert every["probes/column"] == observe.every_steps(None, dt) == 1
    assert every["probes/beside"] == round(1 / (100.0 * dt)) and every["forces/block"] == round(1 / (500.0 * dt))
    for name, quantity in (("probes/column", "pressure"), ("probes/beside", "pressure"), ("forces/block", "force")):
        _, time, step = series(out / "tank.h5", f"{name}/{quantity}")
        np.testing.assert_array_equal(step, np.arange(0, summary["steps"] + 1, every[name]))
        np.testing.assert_allclose(time, step * dt, rtol=1e-12)
    assert observe.every_steps(None, 1e-5) == 10, "the default rate is capped at MAX_DEFAULT_RATE"


def test_probes_evaluated_on_the_stored_frames_match_what_the_run_sampled(tank, tmp_path):
    out, _ = tank
    (tmp_path / "probes.toml").write_text(PROBES)
    result = CliRunner().invoke(main, ["probes", str(out / "tank.h5"), "--scene", str(tmp_path / "probes.toml"),
                                       "--device", "cpu", "--cache-dir", str(out / "cache"), "--csv",
                                       str(tmp_path / "after.csv"), "--json"])
    assert result.exit_code == 0, result.output
    rows = {r["series"]: r for r in json.loads(result.output)["series"]}
    value, _, step = series(out / "tank.h5", "probes/column/pressure")
    with h5py.File(out / "tank.h5", "r") as f:
        frame_steps = f["particles/fluid/position/step"][:]
    at_frames = value[np.searchsorted(step, frame_steps)]
    for p in range(5):
        row = rows[f"probes/column/pressure[{p}]"]
        assert row["samples"] == len(frame_steps)
        assert row["last"] == pytest.approx(at_frames[-1, p], rel=1e-4, abs=1e-3)
        assert row["max"] == pytest.approx(at_frames[:, p].max(), rel=1e-4, abs=1e-3)
    lines = (tmp_path / "after.csv").read_text().splitlines()
    assert lines[0] == "series,unit,point,component,time,step,value"
    # 4 quantities of 5 points (velocity: 3 components) and a gauge's level and surface point, per frame
    assert len(lines) - 1 == len(frame_steps) * (5 * (1 + 3 + 1 + 1) + 1 + 3)


def test_probes_command_prints_and_plots_a_run(tank, tmp_path):
    out, _ = tank
    result = CliRunner().invoke(main, ["probes", str(out / "tank.h5"), "--plot", str(tmp_path / "p.png")])
    assert result.exit_code == 0, result.output
    assert "forces/block/force.y" in result.output and "gauges/level/level" in result.output
    assert (tmp_path / "p.png").stat().st_size > 10_000


SMALL = """
[scene]
particle_spacing = 0.05
domain = { min = [0.0, 0.0, 0.0], max = [0.4, 0.4, 0.2] }
[[object]]
mesh = "block.stl"
translate = [0.2, 0.1, 0.1]
[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.2, 0.2]
[time]
end = 0.05
output_rate = 20.0
"""


@pytest.mark.parametrize("section, message", [
    ("[[probe]]\npoint = [0.2, 0.1, 0.1]", "probe 'probe1' [0.2, 0.1, 0.1] lies in a solid voxel"),
    ("[[probe]]\npoint = [0.2, 0.5, 0.1]", "lies outside the domain"),
    ("[[probe]]\npoint = [0.1, 0.1, 0.1]\npoints = [[0.1, 0.1, 0.1]]", "exactly one of 'point', 'points', 'line'"),
    ("[[probe]]\nname = 'a/b'\npoint = [0.1, 0.1, 0.1]", "name = 'a/b' is not a name"),
    ("[[probe]]\nname = 'a'\npoint = [0.1, 0.1, 0.1]\n[[probe]]\nname = 'a'\npoint = [0.3, 0.1, 0.1]",
     "two [[probe]]s are named 'a'"),
    ("[[probe]]\nline = { start = [0.1, 0.1, 0.1], end = [0.3, 0.1, 0.1], count = 1 }", "2 ≤ N"),
    ("[[gauge]]\nstart = [0.05, 0.02, 0.05]\nend = [0.05, 0.02, 0.05]", "start and end are the same point"),
    ("[[gauge]]\nstart = [0.05, 0.02, 0.05]", "needs 'end'"),
    ("[forces]\nrate = -1", "[forces] rate = -1 is not a positive number"),
    ("[forces]\nevery = 2", "unknown key 'every' in [forces]"),
])
def test_probe_mistakes_are_scene_errors_that_name_them(tmp_path, section, message):
    trimesh.creation.box(extents=[0.1] * 3).export(tmp_path / "block.stl")
    (tmp_path / "bad.toml").write_text(SMALL + section + "\n")
    result = CliRunner().invoke(main, ["scene", str(tmp_path / "bad.toml"), "--device", "cpu", "-o",
                                       str(tmp_path / "bad.h5"), "--cache-dir", str(tmp_path / "cache")])
    assert result.exit_code == 6, result.output
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "bad.h5").exists(), "nothing is written before the scene is known to be valid"


def test_linked_and_sorted_probes_agree(tmp_path):
    trimesh.creation.box(extents=[0.1] * 3).export(tmp_path / "block.stl")
    text = SMALL + ('[[probe]]\nline = { start = [0.03, 0.05, 0.03], end = [0.08, 0.15, 0.18], count = 4 }\n'
                    '[[gauge]]\nstart = [0.05, 0.01, 0.05]\nend = [0.05, 0.39, 0.05]\n[forces]\n')
    (tmp_path / "s.toml").write_text(text)
    values = {}
    for method in ("sorted", "linked"):
        run_scene(tmp_path / "s.toml", output=tmp_path / f"{method}.h5", device="cpu", neighbors=method,
                  cache_directory=tmp_path / "cache")
        values[method] = [series(tmp_path / f"{method}.h5", name)[0] for name in
                          ("probes/probe1/pressure", "gauges/gauge1/level", "forces/block/force")]
    for a, b in zip(values["sorted"], values["linked"]):
        np.testing.assert_allclose(a, b, rtol=1e-3, atol=1e-3)


SURGE = """
[scene]
particle_spacing = 0.02
domain = {{ min = [0.0, 0.0, 0.0], max = [0.8, 0.5, 0.2] }}
[[object]]
name = "block"
mesh = "{mesh}"
translate = [0.5, 0.06, 0.1]
[[fluid]]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.4, 0.2]
[forces]
[time]
end = 0.3
output_rate = 50.0
"""


def test_wall_impulse_is_the_momentum_the_walls_remove(tmp_path):
    """A dam break hits a block: the fluid's momentum changes by gravity's impulse plus the walls' (the forces
    summed over time, every step sampled), and the swept collision's stops, which are no force. Before the surge
    reaches the block the balance is exact; after it the stops may take a few percent of the block's impulse."""
    (tmp_path / "surge.toml").write_text(SURGE.format(mesh=(SCENES / "meshes/block_120mm.obj").as_posix()))
    summary = run_scene(tmp_path / "surge.toml", output=tmp_path / "surge.h5", device="cpu",
                        cache_directory=tmp_path / "cache")
    cell = RHO0 * SPACING ** 3
    with h5py.File(tmp_path / "surge.h5", "r") as f:
        momentum = cell * f["particles/fluid/velocity/value"][:].sum(axis=1)
        frame_time = f["particles/fluid/velocity/time"][:]
        dt = f["parameters"].attrs["dt"]
    block, time, step = series(tmp_path / "surge.h5", "forces/block/force")
    domain = series(tmp_path / "surge.h5", "forces/domain/force")[0]
    assert np.all(np.diff(step) == 1), "forces without a rate are sampled every step"

    def balance(k):
        """(change of momentum, impulse of gravity and walls on the fluid, of the block alone) to frame k."""
        taken = time < frame_time[k] - 0.5 * dt
        walls = -(block[taken] + domain[taken]).sum(axis=0) * dt
        gravity = np.array([0.0, -G, 0.0]) * summary["particles"] * cell * frame_time[k]
        return momentum[k] - momentum[0], walls + gravity, -block[taken].sum(axis=0) * dt

    before = 7  # t = 0.14 s: the surge front has not reached the block (x = 0.44 m) yet
    change, impulse, on_block = balance(before)
    assert np.abs(on_block).max() < 1e-3, f"the block felt {on_block} N s before the surge reached it"
    np.testing.assert_allclose(change, impulse, atol=2e-3 * np.abs(impulse).max(),
                               err_msg="before the impact: momentum change against gravity's and the walls' impulse")
    change, impulse, on_block = balance(len(frame_time) - 1)
    assert on_block[0] < -1.0, f"the block takes x momentum from the surge: {on_block[0]:.3f} N s"
    stops = change[0] - impulse[0]
    assert abs(stops) < 0.1 * abs(on_block[0]), (f"after the impact: x momentum change {change[0]:.3f} N s, walls' "
                                                 f"impulse {impulse[0]:.3f} N s (block {on_block[0]:.3f}): the "
                                                 f"collision's stops took {stops:.3f} N s")


@pytest.mark.skipif(not wp.is_cuda_available(), reason="no CUDA device here")
@pytest.mark.parametrize("neighbors", ["sorted", "linked"])
def test_cuda_graphs_sample_what_plain_launches_sample(tmp_path, neighbors):
    """The sampling kernels run inside the captured graph and decide on the device which step samples: replays
    must give the samples plain launches give, at the same steps, also after odd step counts."""
    runs = []
    for graph in (True, False, False):
        setup = prepare(SCENES / "submerged_block.toml", device="cuda:0", neighbors=neighbors,
                        cache_directory=tmp_path / "c")
        solver, taken = setup.solver, {}
        for steps in (3, 41, 51, 33):
            first = solver.steps_done
            solver.advance(steps, setup.dt, use_graph=graph)
            for key, (values, at) in solver.observers.collect(first, solver.steps_done).items():
                taken.setdefault(key, []).append((values, at))
        runs.append({key: (np.concatenate([v for v, _ in parts]), np.concatenate([s for _, s in parts]))
                     for key, parts in taken.items()})
    assert runs[0]["probes/column/pressure"][1].tolist() == list(range(128))
    assert runs[0]["forces/block/force"][1].tolist() == list(range(0, 128, 3))
    for key in ("probes/column/pressure", "gauges/level/level", "forces/block/force"):
        noise = np.abs(runs[1][key][0] - runs[2][key][0]).max()
        apart = np.abs(runs[0][key][0] - runs[1][key][0]).max()
        scale = np.abs(runs[1][key][0]).max()
        assert apart <= max(10 * noise, 1e-5 * scale), f"{key}: graph and plain part ways by {apart:.3g} (plain twice: {noise:.3g})"


def test_sample_buffers_too_large_for_the_device_are_refused_before_allocating():
    def Grid():  # an empty 1 m box of 10 cm voxels
        empty = np.zeros((10, 10, 10), bool)
        return VoxelGrid(GridSpec((10, 10, 10), (0.0, 0.0, 0.0), 0.1), empty, empty)

    points = tuple((0.55, 0.55, 0.55) for _ in range(100_000))
    with pytest.raises(SceneError, match=r"would take 6\.7 GiB on the device \(at most 2 GiB\)"):
        observe.plan((Probe("many", points, 1e6),), (), None, (), 0.05, Grid(), 1e-5, 3000, "x.toml")
    fine = observe.plan((Probe("many", points),), (), None, (), 0.05, Grid(), 1e-5, 3000, "x.toml")
    assert fine.probes[0][2] == 10, "without a rate: every 10th step at dt = 10 µs (10,000 samples a second)"
