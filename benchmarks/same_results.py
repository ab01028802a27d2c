"""Does a refactor change any number? Short runs of the shipped scenes in the configurations the kernels branch on
(sorted / linked neighbours, continuity / summation density, particle shifting, Müller's formulation, probes,
gauges and forces), every dataset of each run's last frame saved; then two saves compared dataset by dataset.
On the CPU the runs are deterministic, so a refactor that keeps the arithmetic gives no difference at all.

    python benchmarks/same_results.py --save /tmp/before.npz          # in the old tree (a git worktree)
    python benchmarks/same_results.py --save /tmp/after.npz           # in the new one
    python benchmarks/same_results.py --compare /tmp/before.npz /tmp/after.npz
    python benchmarks/same_results.py --time                          # CPU time a step, dam break, both methods

Prints the datasets that differ, with their largest difference. About a minute on the 2-core CPU.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import h5py  # noqa: E402

from simulator.pipeline.run import prepare, run_scene  # noqa: E402
from simulator.config import load_scene  # noqa: E402

#: (name, scene, overrides, neighbour method, simulated seconds)
CASES = [
    ("dam_sorted", "dam_break", {}, "sorted", 0.04),
    ("dam_linked", "dam_break", {}, "linked", 0.04),
    ("dam_summation_linked", "dam_break", {"physics.density": "summation"}, "linked", 0.03),
    ("dam_summation_sorted", "dam_break", {"physics.density": "summation"}, "sorted", 0.03),
    ("dam_shift", "dam_break", {"physics.shifting": 2.0}, "sorted", 0.03),
    ("dam_muller", "dam_break", {"physics.formulation": "muller"}, "sorted", 0.03),
    ("sub_sorted", "submerged_block", {}, "sorted", 0.02),
    ("sub_linked", "submerged_block", {}, "linked", 0.02),
]


def save(path: Path) -> None:
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, scene, overrides, method, end in CASES:
            run_scene(load_scene(ROOT / "scenes" / f"{scene}.toml", overrides=overrides), output=f"{tmp}/{name}.h5",
                      end_time=end, device="cpu", neighbors=method, cache_directory=f"{tmp}/cache")
            with h5py.File(f"{tmp}/{name}.h5") as f:
                def grab(key, obj):
                    if isinstance(obj, h5py.Dataset) and obj.shape and obj.dtype.kind in "fiu":
                        out[f"{name}:{key}"] = obj[-1]
                f.visititems(grab)
            print(f"{name}: done", flush=True)
    np.savez(path, **out)
    print(f"wrote {path} ({len(out)} datasets)")


def compare(a_path: Path, b_path: Path) -> int:
    a, b = np.load(a_path), np.load(b_path)
    differing = 0
    for key in sorted(set(a) | set(b)):
        if key not in a or key not in b:
            print(f"only in one: {key}")
            differing += 1
        elif a[key].shape != b[key].shape or not np.array_equal(a[key], b[key], equal_nan=True):
            largest = (np.max(np.abs(a[key].astype(float) - b[key].astype(float)))
                       if a[key].shape == b[key].shape else "shapes differ")
            print(f"differs: {key}  largest |difference| {largest}")
            differing += 1
    print(f"{len(set(a) | set(b))} datasets, {differing} differ")
    return differing


def time_steps(steps: int = 40) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for method in ("sorted", "linked"):
            setup = prepare(ROOT / "scenes/dam_break.toml", device="cpu", neighbors=method, cache_directory=tmp)
            setup.solver.advance(4, setup.dt)  # compiles
            start = time.perf_counter()
            setup.solver.advance(steps, setup.dt)
            print(f"{method}: {setup.solver.n:,} particles, {(time.perf_counter() - start) / steps * 1e3:.2f} ms a step")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--save", type=Path)
    parser.add_argument("--compare", type=Path, nargs=2)
    parser.add_argument("--time", action="store_true")
    args = parser.parse_args()
    if args.save:
        save(args.save)
    if args.compare:
        raise SystemExit(1 if compare(*args.compare) else 0)
    if args.time:
        time_steps()


if __name__ == "__main__":
    main()
