"""Run a scene for a few steps on one device and save the state, to compare devices that cannot meet in one
process (the GPU machines have no CPU JIT): python benchmarks/dump_state.py --device cuda --out cuda.npz"""

import argparse
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)


from simulator.pipeline.run import prepare  # noqa: E402

parser = argparse.ArgumentParser()
parser.add_argument("--device", default=None)
parser.add_argument("--scene", default=str(ROOT / "scenes/dragons_dam_break.toml"))
parser.add_argument("--steps", type=int, default=40)
parser.add_argument("--out", type=Path, required=True)
args = parser.parse_args()
arrays = {}
for neighbors in ("sorted", "linked"):
    setup = prepare(args.scene, device=args.device, neighbors=neighbors, cache_directory=args.out.parent / "cache")
    setup.solver.advance(args.steps, setup.dt)
    x, v, rho = setup.solver.state()
    arrays.update({f"{neighbors}_x": x, f"{neighbors}_v": v, f"{neighbors}_rho": rho})
np.savez_compressed(args.out, **arrays)
print("saved", args.out, {k: a.shape for k, a in arrays.items()})
