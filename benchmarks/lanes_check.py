"""Do several threads a particle (simulator/sph/lanes.py) give the one-thread result? The README's main scene run
for a few steps with each lane count, the states compared with one lane's, and with a CPU run's when given (the
GPU machines have no CPU JIT: make it here with --save).

    python benchmarks/lanes_check.py --device cpu --save /tmp/cpu-state.npz          # the CPU reference (1 lane)
    python benchmarks/lanes_check.py --device cuda --lanes 1,2,4,8 --reference /tmp/cpu-state.npz

Prints and writes (--out) the largest difference in position, velocity and density against one lane and against
the CPU. Float32 sums in another order differ at rounding level, and a dam break's flow grows that a little a step;
a wrong sum (a lane's columns lost or counted twice) differs by the size of the quantity.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

from simulator.pipeline.run import prepare  # noqa: E402
from simulator.sph import lanes  # noqa: E402


def state_after(scene: str, device: str, steps: int, cache: Path, lane_count: int) -> dict:
    lanes.LANES = lane_count
    setup = prepare(scene, device=device, cache_directory=cache)
    setup.solver.advance(steps, setup.dt)
    x, v, rho = setup.solver.state()
    return {"x": x, "v": v, "rho": rho}


def largest_differences(a: dict, b: dict) -> dict:
    return {k: float(np.max(np.abs(a[k] - b[k]))) for k in ("x", "v", "rho")}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None)
    parser.add_argument("--scene", default=str(ROOT / "scenes/dragons_dam_break.toml"))
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--lanes", default="1")
    parser.add_argument("--save", type=Path, default=None, help="save the one-lane state here (a CPU reference)")
    parser.add_argument("--reference", type=Path, default=None, help="a state saved with --save, to compare with")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    reference = dict(np.load(args.reference)) if args.reference else None
    rows, states = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for count in (int(s) for s in args.lanes.split(",")):
            states[count] = state_after(args.scene, args.device, args.steps, Path(tmp), count)
            row = {"lanes": count, "steps": args.steps}
            if 1 in states and count != 1:
                row["against_one_lane"] = largest_differences(states[count], states[1])
            if reference is not None:
                row["against_reference"] = largest_differences(states[count], reference)
            rows.append(row)
            print(json.dumps(row), flush=True)
    if args.save:
        np.savez_compressed(args.save, **states[1])
        print(f"saved {args.save}")
    if args.out:
        args.out.write_text(json.dumps({"device": args.device, "scene": args.scene, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
