"""Issue 17's first measurement: one step broken down by kernel, at 65,536 and ~1M particles (dragon_box scaled,
as simulate_bench.py), with the pair rate the published codes quote.

Each kernel's device time per step comes from Warp's activity timing (wp.timing_begin with TIMING_KERNEL and
TIMING_KERNEL_BUILTIN: the scan and memsets too) over plain launches; the whole step is timed separately with the
CUDA graphs the runs use, so launch overhead shows as the gap between the two. Neighbour pairs: the mean number of
fluid neighbours within h, counted on the host from the state, times the particles, over the graph step time (one
count per pair and step, as DualSPHysics and TNL::SPH figures count them).

    python benchmarks/step_breakdown.py --device cuda
    python benchmarks/step_breakdown.py --device cuda --sizes 1,16,64
    python benchmarks/step_breakdown.py --device cuda --smoothing-ratio 4      # support 4 spacings, as DualSPHysics
    python benchmarks/step_breakdown.py --device cuda --fast-math --max-registers 64   # compiler options' worth
    python benchmarks/step_breakdown.py --device cuda --after 0.6                  # the flow's step, not the start's
    python benchmarks/step_breakdown.py --device cuda --scene scenes/lobovsky_dam_break.toml \
        --set scene.particle_spacing=0.0025 --set scene.voxel_size=0.0025      # any scene, as `simulate --set`

Writes benchmarks/results/step-breakdown-<device>.json and prints a table per size.
"""

from __future__ import annotations

import collections
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from common import ROOT, benchmark_arguments  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

from simulate_bench import scaled_scene  # noqa: E402
try:
    from simulator.pipeline.run import prepare  # noqa: E402
except ImportError:  # a tree from before issue 20's layout (the GPU scripts' "before", .gpu/old)
    from simulator.run import prepare  # noqa: E402


def mean_neighbours(x: np.ndarray, h: float, sample: int = 20000) -> float:
    """Mean count of other particles within h, over a sample of particles (a k-d tree on the host)."""
    tree = cKDTree(x)
    rng = np.random.default_rng(0)
    picked = x[rng.choice(len(x), size=min(sample, len(x)), replace=False)]
    return float(np.mean([len(n) - 1 for n in tree.query_ball_point(picked, h)]))


def with_smoothing_ratio(text: str, ratio: float) -> str:
    """The scene's TOML with [physics] smoothing_ratio set."""
    if "[physics]" in text:
        return text.replace("[physics]", f"[physics]\nsmoothing_ratio = {ratio}", 1)
    return text + f"\n[physics]\nsmoothing_ratio = {ratio}\n"


def breakdown(scene, device: str, steps: int, cache: Path, after: float = 0.0) -> dict:
    """scene: a path or a loaded Scene (--scene with --set); after: simulated seconds run before the timing (the
    flow's state then, not the start's: dragon_box's column is in free fall, touching no wall, for its first 0.3 s)."""
    setup = prepare(scene, device=device, cache_directory=cache)
    solver, dt = setup.solver, setup.dt
    ahead = round(after / dt)
    for _ in range(ahead // 1000):  # in frames' worth, as a run advances (the gradient measured between)
        solver.advance(1000, dt)
    solver.advance(ahead % 1000 + 20, dt)  # compile, capture the graph
    max_speed = solver.diagnostics()["max_speed"]  # the state timed: still, free fall, or a flow
    wp.synchronize_device(device)
    start = time.perf_counter()
    solver.advance(steps, dt)
    wp.synchronize_device(device)
    graph_ms = (time.perf_counter() - start) / steps * 1e3
    start = time.perf_counter()
    solver.advance(steps, dt, use_graph=False)
    wp.synchronize_device(device)
    plain_ms = (time.perf_counter() - start) / steps * 1e3
    wp.timing_begin(cuda_filter=wp.TIMING_KERNEL | wp.TIMING_KERNEL_BUILTIN | wp.TIMING_MEMSET)
    solver.advance(steps, dt, use_graph=False)
    results = wp.timing_end()
    per_kernel = collections.defaultdict(lambda: [0.0, 0])
    for r in results:
        per_kernel[r.name][0] += r.elapsed
        per_kernel[r.name][1] += 1
    kernels = sorted(({"kernel": name, "ms_per_step": total / steps, "launches_per_step": count / steps}
                      for name, (total, count) in per_kernel.items()), key=lambda k: -k["ms_per_step"])
    x, _, _ = solver.state()
    neighbours = mean_neighbours(x, setup.params.h)
    device_ms = sum(k["ms_per_step"] for k in kernels)
    model = getattr(solver, "model", solver)  # gpu_walks.sh runs this script in ab08b2c's tree too: no Model there
    return {"particles": solver.n, "wall_samples": model.wall.count, "h_over_spacing": setup.params.h / setup.params.spacing,
            "after_s": ahead * dt, "max_speed_then": max_speed,
            "mean_neighbours": neighbours, "graph_ms_per_step": graph_ms, "plain_ms_per_step": plain_ms,
            "kernel_ms_per_step": device_ms, "launches_per_step": sum(k["launches_per_step"] for k in kernels),
            "pairs_per_s": solver.n * neighbours / (graph_ms * 1e-3),
            "particle_steps_per_s": solver.n / (graph_ms * 1e-3),
            "bytes_per_particle": solver.device_bytes()["total"] / solver.n if hasattr(solver, "device_bytes") else None,
            "kernels": kernels}


def main():
    parser = benchmark_arguments(__doc__, sizes="1,16")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--smoothing-ratio", type=float, default=None, help="h over the spacing (default: the scene's, 2)")
    parser.add_argument("--fast-math", action="store_true", help="compile the neighbour kernels with fast math")
    parser.add_argument("--max-registers", type=int, default=None, help="cap the neighbour kernels' registers")
    parser.add_argument("--after", type=float, default=0.0,
                        help="simulated seconds to run before timing (default 0: the start's state)")
    parser.add_argument("--scene", type=Path, default=None,
                        help="break down this scene instead of dragon_box scaled (--sizes ignored)")
    parser.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                        help="with --scene: a scene override, as simulate's --set (repeatable)")
    parser.add_argument("--lanes", type=int, default=None,
                        help="threads a particle in the neighbour passes (simulator/sph/lanes.py; default: its choice)")
    args = parser.parse_args()
    if args.lanes is not None:  # trees before lanes.py have no such setting
        from simulator.sph import lanes

        lanes.LANES = args.lanes
    settings = {}
    if args.fast_math:
        settings["module_options"] = {"fast_math": True}
    if args.max_registers:
        settings["cuda_max_registers"] = args.max_registers
    if settings:  # for every kernel made after this (they are made at the first set-up); older trees have no walks
        from simulator.sph import walks

        walks.KERNEL_SETTINGS.update(settings)
    wp.init()
    device = wp.get_device(args.device).alias
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for size in [None] if args.scene else (float(s) for s in args.sizes.split(",")):
            if args.scene:
                from cli.common import parse_settings
                from simulator.config import load_scene

                overrides = parse_settings(args.settings)
                if args.smoothing_ratio is not None:
                    overrides["physics.smoothing_ratio"] = args.smoothing_ratio
                scene = load_scene(args.scene, overrides=overrides)
            else:
                scene = scaled_scene(Path(tmp), size)
                if args.smoothing_ratio is not None:
                    scene.write_text(with_smoothing_ratio(scene.read_text(), args.smoothing_ratio))
            row = dict(breakdown(scene, device, args.steps, Path(tmp) / "cache", args.after), size=size,
                       scene=str(args.scene) if args.scene else "dragon_box", settings=args.settings)
            rows.append(row)
            print(f"{row['particles']:,} particles after {row['after_s']:.2f} s, {row['mean_neighbours']:.1f} "
                  "neighbours: graph step "
                  f"{row['graph_ms_per_step']:.3f} ms, plain {row['plain_ms_per_step']:.3f} ms, kernels "
                  f"{row['kernel_ms_per_step']:.3f} ms in {row['launches_per_step']:.0f} launches; "
                  f"{row['pairs_per_s']:.3g} pairs/s, {row['particle_steps_per_s']:.3g} particle-steps/s"
                  + (f", {row['bytes_per_particle']:.1f} B a particle" if row["bytes_per_particle"] else ""))
            for k in row["kernels"][:12]:
                print(f"  {k['kernel'][:48]:<48} {k['ms_per_step']:8.4f} ms {100 * k['ms_per_step'] / row['kernel_ms_per_step']:5.1f}%"
                      f"  ×{k['launches_per_step']:.1f}")
    dev = wp.get_device(device)
    report = {"device": device, "card": dev.name, "host": platform.node(), "warp": wp.__version__,
              "date": time.strftime("%Y-%m-%d"), "command": "python benchmarks/step_breakdown.py " + " ".join(
                  f"--{k.replace('_', '-')}" + ("" if v is True else f" {v}") for k, v in vars(args).items()
                  if v not in (None, False, []) and k not in ("out", "settings")) + "".join(
                  f" --set {item}" for item in args.settings),
              "kernel_settings": settings, "lanes": args.lanes,
              "rows": rows}
    out = args.out or ROOT / f"benchmarks/results/step-breakdown-{device.split(':')[0]}.json"
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
