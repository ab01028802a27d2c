"""Probes, gauges and forces: what they cost per step, and how well they read a block held under still water.

    python benchmarks/probe_bench.py --device cuda                 # cost at ~1M particles + submerged_block
    python benchmarks/probe_bench.py --device cpu --what tank --spacings 0.02

cost: dragon_box scaled to ~1M particles (as simulate_bench.py), timed without observers and with 100 probes
every step, 10 gauges every step, forces on every object every step, and all of them; each variant timed twice
in alternating order after a warm-up (compile, graph capture), the device synchronised around the timed steps.
tank: scenes/submerged_block.toml at each spacing for 1 s; means over t ≥ 0.5 s: the probes against ρ0 g depth,
the gauge against the column's height, the block's upward force against ρ0 g V, the walls against the weight.

Writes benchmarks/results/probes-<device>.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import platform
import tempfile
import time
from pathlib import Path

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import h5py  # noqa: E402
import numpy as np  # noqa: E402
import warp as wp  # noqa: E402

from simulate_bench import scaled_scene  # noqa: E402
from simulator.sph import observe  # noqa: E402
from simulator.pipeline.run import prepare, run_scene  # noqa: E402
from simulator.config import Gauge, Probe, load_scene  # noqa: E402

TANK = ROOT / "scenes/submerged_block.toml"
SETTLED = 0.5  # [s]
VARIANTS = ("none", "probes", "gauges", "forces", "all")


def free_points(grid, lower, upper, count: int, rng) -> np.ndarray:
    """`count` voxel centres in the box [lower, upper] that are free (probes must not sit in a solid)."""
    solid = grid.solid()
    origin, d = np.asarray(grid.origin), grid.voxel_size
    lo = np.floor((np.asarray(lower) - origin) / d).astype(int)
    hi = np.floor((np.asarray(upper) - origin) / d).astype(int)
    idx = np.stack(np.meshgrid(*[np.arange(a, b) for a, b in zip(lo, hi)], indexing="ij"), -1).reshape(-1, 3)
    idx = idx[~solid[idx[:, 0], idx[:, 1], idx[:, 2]]]
    return origin + (idx[rng.choice(len(idx), count, replace=False)] + 0.5) * d


def variant_plan(variant: str, setup, rng):
    scene, grid = setup.scene, setup.grid
    block = scene.fluid[0]
    probes = gauges = ()
    forces = None
    if variant in ("probes", "all"):
        points = free_points(grid, block.lower, block.upper, 100, rng)
        probes = (Probe("bench", tuple(map(tuple, points))),)
    if variant in ("gauges", "all"):
        feet = free_points(grid, (block.lower[0], 0.0, block.lower[2]), (block.upper[0], 0.05, block.upper[2]), 10, rng)
        gauges = tuple(Gauge(f"g{k}", tuple(p), (p[0], 1.19, p[2])) for k, p in enumerate(feet))
    if variant in ("forces", "all"):
        forces = {"rate": None, "about": None}
    return observe.plan(probes, gauges, forces, tuple(o.name for o in scene.objects), scene.particle_spacing, grid,
                        setup.dt, setup.substeps, "bench")


def time_variants(scene_path: Path, steps: int, device: str, cache: Path, repeats: int) -> list:
    rng = np.random.default_rng(0)
    setups = {}
    for variant in VARIANTS:
        setup = prepare(scene_path, device=device, cache_directory=cache)
        if variant != "none":
            setup.solver.observers = observe.Observers(variant_plan(variant, setup, rng), setup.solver,
                                                       labels=setup.grid.labels, grid=setup.grid)
        setup.solver.advance(setup.substeps, setup.dt)  # compile, capture
        wp.synchronize_device(device)
        setups[variant] = setup
    times = {v: [] for v in VARIANTS}
    for r in range(repeats):
        for variant in (VARIANTS if r % 2 == 0 else VARIANTS[::-1]):
            setup = setups[variant]
            done = 0
            start = time.perf_counter()
            while done < steps:  # whole frames: the observers' buffers hold one frame
                setup.solver.advance(setup.substeps, setup.dt)
                if setup.solver.observers:
                    setup.solver.observers.collect(setup.solver.steps_done - setup.substeps, setup.solver.steps_done)
                done += setup.substeps
            wp.synchronize_device(device)
            times[variant].append((time.perf_counter() - start) / done)
    base = min(times["none"])
    rows = []
    for variant in VARIANTS:
        s = setups[variant].solver
        best = min(times[variant])
        rows.append({"variant": variant, "particles": s.n, "ms_per_step": best * 1e3,
                     "ms_per_step_all": [t * 1e3 for t in times[variant]], "overhead": best / base - 1,
                     "wall_samples": s.wall.count, "graph": s.replays_graphs, "substeps": setups[variant].substeps})
    return rows


def tank_case(spacing: float, device: str, out: Path) -> dict:
    scene = load_scene(TANK, overrides={"scene.particle_spacing": spacing})
    run = out / f"tank-{spacing:g}.h5"
    started = time.perf_counter()
    summary = run_scene(scene, output=run, device=device, cache_directory=out / "cache")
    wall = time.perf_counter() - started
    rho0, g = scene.physics["rest_density"], 9.81
    surface = scene.fluid[0].upper[1]
    with h5py.File(run, "r") as f:
        def mean(name):
            group = f[f"observables/{name}"]
            return group["value"][:][group["time"][:] >= SETTLED].mean(axis=0)

        y = f["observables/probes/column/position"][:, 1]
        pressure = mean("probes/column/pressure")
        level = mean("gauges/level/surface")[1]
        block = mean("forces/block/force")
        walls = mean("forces/domain/force") + block
    expected = rho0 * g * (surface - y)
    buoyancy = rho0 * g * 0.12 ** 3
    weight = summary["particles"] * rho0 * spacing ** 3 * g
    return {"spacing": spacing, "particles": summary["particles"], "wall_s": wall, "steps": summary["steps"],
            "depths": (surface - y).tolist(), "pressure": pressure.tolist(), "expected": expected.tolist(),
            "pressure_error": (pressure / expected - 1).tolist(), "surface": float(level),
            "surface_error_spacings": float((level - surface) / spacing), "buoyancy": float(block[1]),
            "buoyancy_expected": buoyancy, "buoyancy_error": float(block[1] / buoyancy - 1),
            "walls": float(-walls[1]), "weight": weight, "weight_error": float(-walls[1] / weight - 1)}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None)
    parser.add_argument("--what", default="cost,tank", help="cost, tank or both (comma-separated)")
    parser.add_argument("--size", type=float, default=16.0, help="multiple of dragon_box's 65,536 particles (cost)")
    parser.add_argument("--steps", type=int, default=300, help="timed steps per variant and repeat (cost)")
    parser.add_argument("--repeats", type=int, default=4)
    parser.add_argument("--spacings", default="0.02,0.01,0.005", help="tank spacings [m]")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    wp.init()
    device = wp.get_device(args.device).alias
    report = {"device": device, "card": wp.get_device(device).name, "host": platform.node(), "warp": wp.__version__,
              "date": time.strftime("%Y-%m-%d"), "command": "python benchmarks/probe_bench.py " + " ".join(
                  f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items() if v is not None and k != "out")}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if "cost" in args.what:
            report["cost"] = time_variants(scaled_scene(tmp, args.size), args.steps, device, tmp / "cache", args.repeats)
            print(f"cost per step on {report['card']} ({report['cost'][0]['particles']:,} particles):")
            for r in report["cost"]:
                print(f"  {r['variant']:<7} {r['ms_per_step']:8.3f} ms  {100 * r['overhead']:+6.2f}%", flush=True)
        if "tank" in args.what:
            report["tank"] = []
            for spacing in (float(s) for s in args.spacings.split(",") if s):
                row = tank_case(spacing, device, tmp)
                report["tank"].append(row)
                print(f"tank s = {spacing:g} ({row['particles']:,} particles, {row['wall_s']:.1f} s): pressure "
                      f"{', '.join(f'{100 * e:+.2f}' for e in row['pressure_error'])}% at depths "
                      f"{', '.join(f'{d:.2f}' for d in row['depths'])} m; surface "
                      f"{row['surface_error_spacings']:+.2f} s; buoyancy {100 * row['buoyancy_error']:+.2f}%; "
                      f"walls/weight {100 * row['weight_error']:+.2f}%", flush=True)
    out = args.out or ROOT / f"benchmarks/results/probes-{device.split(':')[0]}.json"
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
