"""Nsight Compute on one step's neighbour passes in the flow's state, not only the start's (issue 17): dragon_box
scaled as step_breakdown.py scales it, run `--after` simulated seconds with profiling off, then `--steps` plain
steps (no graph) between cuProfilerStart and cuProfilerStop, so that ncu sees only those:

    ncu --profile-from-start off --kernel-name regex:"acceleration|density_rate" --launch-count 2 \\
        --section SpeedOfLight --section WarpStateStats \\
        --metrics smsp__thread_inst_executed_per_inst_executed.ratio python benchmarks/flow_profile.py --after 0.6

What it was for: the step at 1M particles takes 2.3× as long after 0.6 s as at the start, while a particle tests
only 8.6% more candidates (benchmarks/README.md, "The flow's step"); the threads active a warp instruction tell
whether the warps' threads diverge in the flow where they walked alike in the still lattice.
"""

from __future__ import annotations

import ctypes
import tempfile
from pathlib import Path

from common import benchmark_arguments  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

from simulate_bench import scaled_scene  # noqa: E402
from simulator.pipeline.run import prepare  # noqa: E402


def main():
    parser = benchmark_arguments(__doc__, size=16)
    parser.add_argument("--after", type=float, default=0.0, help="simulated seconds before the profiled steps")
    parser.add_argument("--steps", type=int, default=1, help="plain steps profiled")
    args = parser.parse_args()
    wp.init()
    if not wp.get_device(args.device).is_cuda:
        raise SystemExit(f"flow_profile.py profiles CUDA kernels under Nsight Compute; device {args.device!r} is not "
                         "a CUDA device (--device cuda)")
    driver = ctypes.CDLL("libcuda.so.1")
    with tempfile.TemporaryDirectory() as tmp:
        setup = prepare(scaled_scene(Path(tmp), args.size), device=args.device,
                        cache_directory=Path(tmp) / "cache")
        solver, dt = setup.solver, setup.dt
        ahead = round(args.after / dt)
        for _ in range(ahead // 1000):
            solver.advance(1000, dt)
        solver.advance(ahead % 1000 + 20, dt)
        wp.synchronize_device(args.device)
        driver.cuProfilerStart()
        solver.advance(args.steps, dt, use_graph=False)
        wp.synchronize_device(args.device)
        driver.cuProfilerStop()
        print(f"profiled {args.steps} step(s) of {solver.n:,} particles after {ahead * dt:.3f} s")


if __name__ == "__main__":
    main()
