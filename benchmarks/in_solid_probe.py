"""Issue 4's open case: which step leaves a particle in a solid voxel (dragon_box, voxel = ratio × spacing).

    python benchmarks/in_solid_probe.py frames --ratio 0.5 --out frames.json   # the run loop (CUDA graphs)
    python benchmarks/in_solid_probe.py steps --ratio 0.5 --out steps.json     # plain launches, checked every step

`frames`: as run_scene steps it; after each frame, the particles in a solid voxel and the collision's rescues
(`collide` moves a particle that starts a step in a solid voxel out and counts it). `steps`: a check after every
step; the first three steps that end with a particle in a solid voxel are written with the particle's position
and velocity before and after the step and the solid voxels around it. On an H100 (before the rescue), `frames`
at ratio 0.5 found one particle from frame 23 on; `steps` found none (benchmarks/README.md, chart 2).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: F401,E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

from simulator.sph import collision_kernels as ck  # noqa: E402
from simulator.pipeline.run import prepare  # noqa: E402
from voxel_size_sweep import scene_variant  # noqa: E402


@wp.kernel
def find_inside(x: wp.array(dtype=wp.vec3), f: ck.VoxelField, count: wp.array(dtype=wp.int32),
                which: wp.array(dtype=wp.int32)):
    i = wp.tid()
    if ck.solid_at(x[i], f):
        k = wp.atomic_add(count, 0, 1)
        if k < which.shape[0]:
            which[k] = i


def inside(solver) -> list:
    """Slots of the current state whose position is in a solid voxel (at most 16)."""
    count = wp.zeros(1, dtype=wp.int32, device=solver.device)
    which = wp.zeros(16, dtype=wp.int32, device=solver.device)
    wp.launch(find_inside, dim=solver.n, device=solver.device, inputs=[solver.fluid.x, solver.model.field],
              outputs=[count, which])
    return which.numpy()[:min(int(count.numpy()[0]), 16)].tolist()


def voxel_coordinates(x, grid) -> list:
    return ((np.asarray(x, np.float64) - np.asarray(grid.origin)) * (1.0 / grid.voxel_size)).tolist()


def by_frames(setup, frames, report):
    solver = setup.solver
    for frame in range(1, frames + 1):
        solver.advance(setup.substeps, setup.dt)
        slots = inside(solver)
        rescued = solver.diagnostics()["rescued"]
        if slots or rescued:
            x = solver.fluid.x.numpy()[slots]
            report["events"].append({"frame": frame, "slots": slots, "x": x.tolist(), "rescued": rescued,
                                     "voxel": voxel_coordinates(x, setup.grid)})


def by_steps(setup, frames, report):
    solver, solid = setup.solver, setup.grid.solid()
    for frame in range(1, frames + 1):
        if solver.steps_done:
            solver._measure_gradient()  # once a frame, as advance() does
        for step in range(setup.substeps):
            before = [a.numpy().copy() for a in (solver.fluid.x, solver.fluid.v, solver.fluid.ids)]
            solver._step(setup.dt)
            slots = inside(solver)
            if not slots:
                continue
            ids = solver.fluid.ids.numpy()[slots]
            previous = [int(np.nonzero(before[2] == i)[0][0]) for i in ids]
            x, x0 = solver.fluid.x.numpy()[slots], before[0][previous]
            cells = np.floor(voxel_coordinates(x, setup.grid)).astype(int)
            report["events"].append({
                "frame": frame, "step": step, "ids": ids.tolist(), "x": x.tolist(), "x_before": x0.tolist(),
                "v": solver.fluid.v.numpy()[slots].tolist(), "v_before": before[1][previous].tolist(),
                "voxel": voxel_coordinates(x, setup.grid), "voxel_before": voxel_coordinates(x0, setup.grid),
                "solid_around": [solid[c[0] - 1:c[0] + 2, c[1] - 1:c[1] + 2, c[2] - 1:c[2] + 2].tolist() for c in cells]})
            if len(report["events"]) >= 3:
                return
        solver.steps_done += setup.substeps


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mode", choices=("frames", "steps"))
    parser.add_argument("--ratio", type=float, default=0.5, help="voxel size over the particle spacing")
    parser.add_argument("--end", type=float, default=1.0, help="simulated seconds")
    parser.add_argument("--device", default=None)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    wp.init()
    device = wp.get_device(args.device)
    with tempfile.TemporaryDirectory() as tmp:
        setup = prepare(scene_variant(Path(tmp), "dragon_box", args.ratio, args.end), device=device.alias,
                        cache_directory=Path(tmp) / "cache")
        report = {"mode": args.mode, "ratio": args.ratio, "card": device.name, "warp": wp.__version__,
                  "particles": setup.solver.n, "dt": setup.dt, "substeps": setup.substeps, "events": []}
        started = time.perf_counter()
        frames = int(round(args.end / setup.params.frame_dt))
        (by_frames if args.mode == "frames" else by_steps)(setup, frames, report)
        report["wall_s"] = time.perf_counter() - started
    args.out.write_text(json.dumps(report, indent=1))
    print(f"{args.mode}: {len(report['events'])} events in {report['wall_s']:.1f} s; wrote {args.out}")


if __name__ == "__main__":
    main()
