"""How far a resumed run is from an uninterrupted one, on one device (issue 16's CUDA bound; on the CPU both are
bit-identical, tests/test_resume.py): the dam break run whole twice, and cut at a frame then resumed; the largest
position difference at the last frame between the two whole runs (the device's own run-to-run spread) and between
whole and resumed, in metres and in particle spacings.

    python benchmarks/resume_check.py --device cuda
    python benchmarks/resume_check.py --device cpu --end 0.1

Writes benchmarks/results/resume-<device>.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import h5py
import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

from simulator.pipeline.run import run_scene  # noqa: E402
from simulator.config import load_scene  # noqa: E402


def last_positions(path: Path) -> np.ndarray:
    with h5py.File(path, "r") as f:
        return f["particles/fluid/position/value"][-1].astype(np.float64)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None)
    parser.add_argument("--scene", type=Path, default=ROOT / "scenes/dam_break.toml")
    parser.add_argument("--end", type=float, default=0.5, help="simulated seconds")
    parser.add_argument("--cut", type=float, default=0.2, help="the first part's end time [s]")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        options = dict(device=args.device, cache_directory=tmp / "cache")
        first = run_scene(args.scene, output=tmp / "a.h5", end_time=args.end, **options)
        run_scene(args.scene, output=tmp / "b.h5", end_time=args.end, **options)
        run_scene(args.scene, output=tmp / "r.h5", end_time=args.cut, **options)
        resumed = run_scene(args.scene, output=tmp / "r.h5", end_time=args.end, resume=True, **options)
        a, b, r = (last_positions(tmp / f"{name}.h5") for name in "abr")
    spacing = load_scene(args.scene).particle_spacing
    rows = [{"compared": "whole vs whole", "max_m": float(np.abs(a - b).max())},
            {"compared": "whole vs resumed", "max_m": float(np.abs(a - r).max())}]
    for row in rows:
        row["max_spacings"] = row["max_m"] / spacing
    result = {"device": first["device"], "card": wp.get_device(args.device).name, "scene": str(args.scene.name),
              "particles": first["particles"], "end_s": args.end, "cut_s": args.cut, "steps": first["steps"],
              "resumed_from_frame": resumed["resumed_from"], "rows": rows}
    print(f"{result['card']}, {args.scene.name}, {first['particles']:,} particles, {first['steps']} steps, "
          f"cut at {args.cut} s (frame {resumed['resumed_from']})")
    print(f"{'compared':<18} {'max |Δx| [m]':>14} {'[spacings]':>11}")
    for row in rows:
        print(f"{row['compared']:<18} {row['max_m']:>14.3g} {row['max_spacings']:>11.3g}")
    out = args.out or ROOT / f"benchmarks/results/resume-{first['device'].split(':')[0]}.json"
    out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
