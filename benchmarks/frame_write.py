"""What writing a frame costs the run: TrajectoryWriter.append for N particles, HDF5's own filters (one thread,
a frame one chunk, as before simulator/output/chunks.py) against chunks deflated on every core.

    python benchmarks/frame_write.py --sizes 0.25,2                 # millions of particles
    python benchmarks/frame_write.py --sizes 1.728,13.824 --out benchmarks/results/frame-write/<host>.json

The frame is a dam break's: positions on a lattice with a little noise, velocities of a flow, densities near ρ0
(random bytes would compress less, a still lattice more). Times are the best of --repeats appends each. Prints a
table and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
from common import ROOT  # first: puts the repository on sys.path

from simulator.output import chunks
from simulator.output.writer import OBSERVABLES, TrajectoryWriter


def dam_break_frame(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    side = round((n / 2) ** (1 / 3))
    i = np.arange(n)
    lattice = np.stack([i % (2 * side), (i // (2 * side)) % side, i // (2 * side * side)], axis=1)
    x = ((lattice + 0.5 + rng.normal(scale=0.05, size=(n, 3))) * 0.0025).astype(np.float32)
    v = (rng.normal(scale=0.3, size=(n, 3)) + [1.5, -0.2, 0.0]).astype(np.float32)
    rho = (1000.0 + np.abs(rng.normal(scale=2.0, size=n))).astype(np.float32)
    return x, v, rho, ((rho - 1000.0) * 2352.0).astype(np.float32), rng.permutation(n).astype(np.int32)


def time_appends(path: Path, n: int, repeats: int, own_filters: bool) -> float:
    saved = chunks.PARTICLES_PER_CHUNK, chunks._direct
    if own_filters:  # the writer before chunks.py: a frame one chunk, HDF5 deflating it
        chunks.PARTICLES_PER_CHUNK, chunks._direct = 1 << 62, (lambda dataset: False)
    try:
        x, v, rho, p, order = dam_break_frame(n)
        writer = TrajectoryWriter(path, n, {"tool_version": "bench"})
        diag = {name: 0.0 for name in OBSERVABLES}
        best = float("inf")
        for k in range(repeats):
            start = time.perf_counter()
            writer.append(0.1 * k, k, x, v, rho, p, diag, solver_order=order)
            best = min(best, time.perf_counter() - start)
        return best
    finally:
        chunks.PARTICLES_PER_CHUNK, chunks._direct = saved


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sizes", default="0.25,2", help="millions of particles, comma-separated")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for size in (float(s) for s in args.sizes.split(",")):
            n = round(size * 1e6)
            row = {"particles": n}
            for label, own in (("hdf5_filters_s", True), ("pool_s", False)):
                path = Path(tmp) / f"{label}.h5"
                row[label] = time_appends(path, n, args.repeats, own)
                row[label.replace("_s", "_mb")] = path.stat().st_size / 2**20 / args.repeats
                path.unlink()
            rows.append(row)
            print(f"{n:>12,} particles: HDF5's filters {row['hdf5_filters_s']:.2f} s a frame "
                  f"({row['hdf5_filters_mb']:.0f} MB), on {os.cpu_count()} cores {row['pool_s']:.2f} s "
                  f"({row['pool_mb']:.0f} MB): {row['hdf5_filters_s'] / row['pool_s']:.1f}x", flush=True)
    report = {"command": "python benchmarks/frame_write.py " + " ".join(f"--{k} {v}" for k, v in vars(args).items()
                                                                         if v is not None and k != "out"),
              "host": platform.node(), "cores": os.cpu_count(), "machine": platform.machine(),
              "date": time.strftime("%Y-%m-%d"), "rows": rows}
    name = f"frame-write-{platform.machine()}-{os.cpu_count()}cores.json"
    out = args.out or ROOT / "benchmarks/results/frame-write" / name
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
