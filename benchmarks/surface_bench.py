"""Seconds a frame for `simulate surface` (splashsurf through pysplashsurf) on this machine's CPU, issue 18.

    python benchmarks/surface_bench.py RUN.h5            # e.g. the main job's runs/dragons_dam_break.h5

Frames: the run's last frame as it is, and the same frame tiled 4 × 4 × 4 (64 copies side by side, one domain
apart: about a million particles with the run's own surface per particle). Each at the defaults (cell half a
particle radius, 25 smoothing iterations), with a coarser cell (one radius), and without smoothing. Prints a
table and writes JSON (default benchmarks/results/surface-cpu.json).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simulator.output.runfile import open_run  # noqa: E402
from simulator.output.surface import reconstruct, surface_params  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--tiles", type=int, default=4, help="copies along each axis for the large frame")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/surface-cpu.json")
    args = parser.parse_args()
    run = open_run(args.run)
    frame = run.frame(run.frames - 1, ("position", "velocity"))
    positions, velocities = frame["position"].astype(np.float64), frame["velocity"]
    extent = positions.max(axis=0) - positions.min(axis=0) + 4 * run.attributes["parameters"]["h"]
    offsets = np.stack(np.meshgrid(*[np.arange(args.tiles)] * 3, indexing="ij"), -1).reshape(-1, 3) * extent
    tiled = (positions[None] + offsets[:, None]).reshape(-1, 3)
    base = surface_params(run)
    variants = {"defaults": base, "cell = 1 radius": surface_params(run, cell_size=base.particle_radius),
                "no smoothing": surface_params(run, smoothing=0)}
    rows = []
    for label, points, speeds in (("run's last frame", positions, velocities),
                                  (f"tiled {args.tiles}³", tiled, np.tile(velocities, (len(offsets), 1)))):
        for name, params in variants.items():
            started = time.perf_counter()
            vertices, triangles, _ = reconstruct(points, speeds, params, run.rest_density())
            seconds = time.perf_counter() - started
            rows.append({"frame": label, "particles": len(points), "variant": name, "cell_size": params.cell_size,
                         "smoothing": params.smoothing, "triangles": len(triangles), "seconds": round(seconds, 3)})
            print(f"{label:18s} {len(points):>10,} particles  {name:16s} {len(triangles):>10,} triangles "
                  f"{seconds:7.2f} s", flush=True)
    report = {"run": str(args.run), "date": time.strftime("%Y-%m-%d"), "machine": platform.processor() or
              platform.machine(), "cpus": os.cpu_count(), "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
