"""What a step's walks do at different moments of a run, counted on the host, and what the CPU takes for them:
the fluid candidates a particle's walk tests (its clipped columns, walks.column_walk, emulated in numpy over the
solver's cell ranges) and those within h, the share of particles that walk the wall samples and their candidates,
then the CPU's time per kernel over a few steps (a timer around each launch; one thread a kernel, no warps), and
the acceleration pass again with every velocity zeroed (the artificial viscosity's branch then never runs).

    python benchmarks/walk_candidates.py --scene scenes/lobovsky_dam_break.toml --at 0,0.3

Why (issue 17): the GPU's step in a flow takes 2.3× its step at the start; this separates more work from costlier
work. Prints a line per moment and writes JSON.
"""

from __future__ import annotations

import argparse
import collections
import json
import time
from pathlib import Path

import numpy as np
from common import ROOT  # first: puts the repository on sys.path, quiets Warp
from scipy.spatial import cKDTree

from simulator.config import load_scene
from simulator.pipeline.run import prepare
from simulator.sph import solver as solver_module


def walk_candidates(x, grid, start, reach: int) -> np.ndarray:
    """Per point of x (N, 3): the points a walk of `reach` cells over `grid` (a CellGrid) tests, from its ranges."""
    origin, inv, dims = np.array(grid.origin, float), grid.inv_size, np.array(grid.dims)
    q = (x - origin) * inv
    ci = np.clip(np.floor(q).astype(np.int64), 0, dims - 1)
    total = np.zeros(len(x), np.int64)

    def gap(coordinate, cell, own):
        return np.where(cell > own, cell - coordinate, np.where(cell < own, coordinate - (cell + 1), 0.0))

    for dx in range(-reach, reach + 1):
        for dy in range(-reach, reach + 1):
            cx, cy = ci[:, 0] + dx, ci[:, 1] + dy
            inside = (cx >= 0) & (cx < dims[0]) & (cy >= 0) & (cy < dims[1])
            left = reach * reach * 1.0001 - gap(q[:, 0], cx, ci[:, 0]) ** 2 - gap(q[:, 1], cy, ci[:, 1]) ** 2
            half = np.sqrt(np.maximum(left, 0.0))
            low = np.maximum(np.maximum(np.floor(q[:, 2] - half).astype(np.int64), ci[:, 2] - reach), 0)
            high = np.minimum(np.minimum(np.floor(q[:, 2] + half).astype(np.int64), ci[:, 2] + reach), dims[2] - 1)
            walked = inside & (left > 0) & (low <= high)
            column = np.clip(cx, 0, dims[0] - 1) * dims[1] + np.clip(cy, 0, dims[1] - 1)
            first = column * dims[2] + np.clip(low, 0, dims[2] - 1)
            last = column * dims[2] + np.clip(high, 0, dims[2] - 1)
            total += np.where(walked, start[last + 1] - start[first], 0)
    return total


def kernel_times(solver, dt: float, steps: int, zero_velocities: bool = False) -> dict:
    """CPU ms a step per kernel the solver launches, over `steps` single steps."""
    launch = solver_module.wp.launch
    times = collections.defaultdict(float)

    def timed(kernel, *args, **kwargs):
        start = time.perf_counter()
        out = launch(kernel, *args, **kwargs)
        times[getattr(kernel, "key", str(kernel)).split("__")[0]] += time.perf_counter() - start
        return out

    solver_module.wp.launch = timed
    try:
        for _ in range(steps):
            if zero_velocities:
                solver.stop()
            solver.advance(1, dt)
    finally:
        solver_module.wp.launch = launch
    return {name: 1e3 * total / steps for name, total in sorted(times.items(), key=lambda item: -item[1])}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scene", type=Path, default=ROOT / "scenes/lobovsky_dam_break.toml")
    parser.add_argument("--at", default="0,0.3", help="simulated seconds, comma-separated, in order")
    parser.add_argument("--steps", type=int, default=5, help="steps timed at each moment")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/flow-step/walk-candidates-cpu.json")
    args = parser.parse_args()
    setup = prepare(load_scene(args.scene), device="cpu")
    solver, dt, model = setup.solver, setup.dt, setup.solver.model
    rows, done = [], 0
    for moment in (float(t) for t in args.at.split(",")):
        ahead = round(moment / dt) - done
        while ahead > 0:
            solver.advance(min(ahead, 200), dt)
            done, ahead = done + min(ahead, 200), ahead - 200
        x = solver.fluid.x.numpy()[:solver.n].astype(np.float64)
        fluid = walk_candidates(x, model.cells, solver.neighbors.cell_start.numpy(), 2)
        wall = model.wall
        wq = np.clip(np.floor((x - np.array(wall.grid.origin)) * wall.grid.inv_size).astype(np.int64), 0,
                     np.array(wall.grid.dims) - 1)
        near = wall.near.numpy()[(wq[:, 0] * wall.grid.dims[1] + wq[:, 1]) * wall.grid.dims[2] + wq[:, 2]] != 0
        walls = walk_candidates(x, wall.grid, wall.start.numpy(), 1) * near
        within = np.array([len(n) - 1 for n in cKDTree(x).query_ball_point(x, model.params.h)])
        row = {"t": done * dt, "particles": solver.n, "fluid_candidates": float(fluid.mean()),
               "within_h": float(within.mean()), "near_wall_share": float(near.mean()),
               "wall_candidates": float(walls.mean()),
               "cpu_ms": kernel_times(solver, dt, args.steps),
               "cpu_ms_velocities_zeroed": kernel_times(solver, dt, args.steps, zero_velocities=True)}
        done += 2 * args.steps
        rows.append(row)
        print(f"t = {row['t']:.3f} s: {row['fluid_candidates']:.1f} fluid candidates ({row['within_h']:.1f} within h), "
              f"{row['near_wall_share']:.0%} walk the walls ({row['wall_candidates']:.1f} candidates a particle); CPU "
              + ", ".join(f"{k} {v:.1f}" for k, v in list(row["cpu_ms"].items())[:3])
              + "; velocities zeroed: acceleration "
              + f"{row['cpu_ms_velocities_zeroed'].get('acceleration_kernel', 0):.1f} ms",
              flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    command = f"python benchmarks/walk_candidates.py --scene {args.scene} --at {args.at} --steps {args.steps}"
    args.out.write_text(json.dumps({"command": command, "rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
