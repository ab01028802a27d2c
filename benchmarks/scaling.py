"""Issue 17's cost from 65,536 to 100M particles on one GPU: dragon_box scaled (simulate_bench.py's scenes, spacing
and voxel size divided by the size's cube root), the time of a step with the CUDA graphs the runs use, the
particle-steps per second, and the memory the solver holds (`Solver.device_bytes`) per particle; then the log-log
chart of time per step against particles, with the slope fitted from 1M particles up (the issue's target: ≤ 1.1).

    python benchmarks/scaling.py --device cuda                        # sizes 1 … 1526 (65,536 … 100M particles)
    python benchmarks/scaling.py --device cuda --sizes 1,16,256
    python benchmarks/scaling.py --chart-only benchmarks/results/scaling-cuda-h100.json

Writes benchmarks/results/scaling-<device>.json after every size (a run cut short keeps the sizes before it) and
benchmarks/charts/scaling.png; prints a table.
"""

from __future__ import annotations

import argparse
import gc
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

from simulate_bench import scaled_scene  # noqa: E402
from simulator.pipeline.run import prepare  # noqa: E402

SIZES = "1,4,16,64,256,1024,1526"


def measure(scene: Path, device: str, cache: Path, seconds: float) -> dict:
    """One size: set-up time, then steps timed for about `seconds` after a warm-up that compiles and captures."""
    started = time.perf_counter()
    setup = prepare(scene, device=device, cache_directory=cache)
    solver, dt = setup.solver, setup.dt
    setup_s = time.perf_counter() - started
    solver.advance(10, dt)  # compile, capture the graph of a pair of steps
    wp.synchronize_device(device)
    start = time.perf_counter()
    solver.advance(10, dt)
    wp.synchronize_device(device)
    estimate = (time.perf_counter() - start) / 10
    steps = int(np.clip(seconds / max(estimate, 1e-6), 10, 2000)) // 2 * 2
    start = time.perf_counter()
    solver.advance(steps, dt)
    wp.synchronize_device(device)
    step_s = (time.perf_counter() - start) / steps
    diag = solver.diagnostics()
    held = solver.device_bytes()
    row = {"particles": solver.n, "wall_samples": solver.model.wall.count, "cells": int(np.prod(list(solver.model.cells.dims))),
           "setup_s": setup_s, "steps": steps, "ms_per_step": step_s * 1e3,
           "particle_steps_per_s": solver.n / step_s, "steps_per_s": 1.0 / step_s, "graph": solver.replays_graphs,
           "bytes_per_particle": held["total"] / solver.n,
           "bytes_per_particle_by_part": {k: v / solver.n for k, v in held.items()},
           "nonfinite": diag["nonfinite"], "inside_solid": diag["inside_solid"], "max_speed": diag["max_speed"]}
    del setup, solver
    gc.collect()
    return row


def slope_from(rows: list[dict], first: int = 1_000_000) -> float | None:
    """The log-log slope of time per step against particles over the sizes from `first` particles up."""
    big = [(r["particles"], r["ms_per_step"]) for r in rows if r["particles"] >= first]
    if len(big) < 2:
        return None
    n, t = np.log(np.array(big, float)).T
    return float(np.polyfit(n, t, 1)[0])


def chart(report: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = report["rows"]
    n = np.array([r["particles"] for r in rows], float)
    t = np.array([r["ms_per_step"] for r in rows], float)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.loglog(n, t, "o-", label=f"voxsph, {report['card']}")
    anchor = np.argmin(np.abs(n - 1e6))
    ax.loglog(n, t[anchor] * n / n[anchor], ":", color="grey", label="linear (slope 1) through 1M")
    slope = report.get("slope_from_1M")
    ax.set_xlabel("particles")
    ax.set_ylabel("time per step [ms]")
    ax.set_title("dragon_box scaled, h = 2 spacings" + (f": slope {slope:.2f} from 1M up" if slope else ""))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    print(f"wrote {path}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None)
    parser.add_argument("--sizes", default=SIZES, help="multiples of dragon_box's 65,536 particles")
    parser.add_argument("--seconds", type=float, default=1.5, help="timed stepping per size [s]")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--chart", type=Path, default=ROOT / "benchmarks/charts/scaling.png")
    parser.add_argument("--chart-only", type=Path, default=None, help="redraw the chart of a JSON written before")
    args = parser.parse_args()
    if args.chart_only:
        chart(json.loads(args.chart_only.read_text()), args.chart)
        return
    wp.init()
    device = wp.get_device(args.device).alias
    dev = wp.get_device(device)
    out = args.out or ROOT / f"benchmarks/results/scaling-{device.split(':')[0]}.json"
    report = {"device": device, "card": dev.name, "host": platform.node(), "warp": wp.__version__,
              "date": time.strftime("%Y-%m-%d"), "command": "python benchmarks/scaling.py --sizes " + args.sizes,
              "rows": []}
    print(f"{'particles':>12} {'set-up s':>9} {'ms/step':>9} {'particle-steps/s':>17} {'B/particle':>11}")
    with tempfile.TemporaryDirectory() as tmp:
        for size in (float(s) for s in args.sizes.split(",")):
            try:
                row = dict(measure(scaled_scene(Path(tmp), size), device, Path(tmp) / "cache", args.seconds),
                           size=size)
            except Exception as error:  # out of memory, or a limit: say so in the report, keep the sizes before
                report["failed"] = {"size": size, "error": f"{type(error).__name__}: {error}"}
                out.write_text(json.dumps(report, indent=2) + "\n")
                print(f"size {size:g} failed: {report['failed']['error']}")
                break
            report["rows"].append(row)
            report["slope_from_1M"] = slope_from(report["rows"])
            out.write_text(json.dumps(report, indent=2) + "\n")
            print(f"{row['particles']:>12,} {row['setup_s']:>9.1f} {row['ms_per_step']:>9.3f} "
                  f"{row['particle_steps_per_s']:>17.3g} {row['bytes_per_particle']:>11.1f}", flush=True)
    print(f"slope from 1M up: {report['slope_from_1M']}; wrote {out}")
    chart(report, args.chart)


if __name__ == "__main__":
    main()
