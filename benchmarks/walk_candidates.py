"""What a step's walks do at different moments of a run, and what the CPU takes for them: the fluid candidates a
particle's walk tests and those within h (the walks of walks.py folding a pair that only counts), the share of
particles that walk the wall samples (their cell flagged near) and their candidates,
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

from common import ROOT  # first: puts the repository on sys.path, quiets Warp

import warp as wp
from simulator.config import load_scene
from simulator.pipeline.run import prepare
from simulator.sph import solver as solver_module
from simulator.sph.cells import CellGrid, near_samples
from simulator.sph.sph_kernels import Constants
from simulator.sph.walks import WALL_REACH, Points, generated_kernel, points_of, stencil_walk


@wp.func
def count_pair(counts: wp.vec2, xi: wp.vec3, j: int, points: Points, c: Constants) -> wp.vec2:
    """A candidate the walk tests, and whether it lies within h (as the pairs test it)."""
    within = float(0.0)
    if wp.length(xi - points.x[j]) < c.h:
        within = 1.0
    return counts + wp.vec2(1.0, within)


fluid_walk = stencil_walk(count_pair, "sorted")
wall_walk = stencil_walk(count_pair, "sorted", WALL_REACH)


@generated_kernel
def count_candidates(x: wp.array(dtype=wp.vec3), start: wp.array(dtype=wp.int32), g: CellGrid,
                     wall_x: wp.array(dtype=wp.vec3), wall_start: wp.array(dtype=wp.int32), wall_grid: CellGrid,
                     wall_near: wp.array(dtype=wp.uint8), c: Constants, fluid: wp.array(dtype=wp.vec2),
                     wall: wp.array(dtype=wp.vec3)):
    """Per particle: (candidates, within h) of its fluid walk, and (1, candidates, within h) of its walk over the
    wall samples where it walks them (the acceleration pass's test): the walks of walks.py, a pair that counts."""
    i = wp.tid()
    xi = x[i]
    fluid[i] = fluid_walk(wp.vec2(0.0), xi, points_of(x), start, start, g, c) - wp.vec2(1.0, 1.0)  # not itself
    if near_samples(xi, wall_grid, wall_near):
        counts = wall_walk(wp.vec2(0.0), xi, points_of(wall_x), wall_start, wall_start, wall_grid, c)
        wall[i] = wp.vec3(1.0, counts[0], counts[1])


def walk_candidates(solver) -> tuple:
    """(fluid (N, 2), wall (N, 3)): count_candidates' per particle of the state the solver's lists were built for
    (the dense cell tables: neighbors.TWO_LEVEL off)."""
    m, n = solver.model, solver.n
    fluid = wp.zeros(n, dtype=wp.vec2, device=solver.device)
    wall = wp.zeros(n, dtype=wp.vec3, device=solver.device)
    wp.launch(count_candidates, dim=n, device=solver.device,
              inputs=[solver.listed.x, solver.neighbors.cell_start, m.cells, m.wall.x, m.wall.first, m.wall.grid,
                      m.wall.near, m.constants], outputs=[fluid, wall])
    return fluid.numpy(), wall.numpy()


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
    solver, dt = setup.solver, setup.dt
    solver.advance(2, dt)  # the kernels loaded before anything is timed
    rows, done = [], 2
    for moment in (float(t) for t in args.at.split(",")):
        ahead = round(moment / dt) - done
        while ahead > 0:
            solver.advance(min(ahead, 200), dt)
            done, ahead = done + min(ahead, 200), ahead - 200
        fluid, wall = walk_candidates(solver)
        row = {"t": done * dt, "particles": solver.n, "fluid_candidates": float(fluid[:, 0].mean()),
               "within_h": float(fluid[:, 1].mean()), "near_wall_share": float(wall[:, 0].mean()),
               "wall_candidates": float(wall[:, 1].mean()), "wall_within_h": float(wall[:, 2].mean()),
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
