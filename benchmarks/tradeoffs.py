"""Speed against accuracy (issue 4's charts 3 and 4), measured on one device, JSON for plot_tradeoffs.py.

    python benchmarks/tradeoffs.py --device cuda            # CFL factor sweep and neighbour-method sweep
    python benchmarks/plot_tradeoffs.py results/tradeoffs-cuda.json

- cfl: dam_break at spacing 0.01, CFL factor 0.1 … 1.0: max density error and largest speed over the run against
  steps/s and simulated seconds per wall second.
- neighbors: dragon_box at ¼, 1, 4 and 16 × 65,536 particles, sorted vs linked: time per step.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import warnings
from pathlib import Path

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

from simulate_bench import scaled_scene, time_ours  # noqa: E402
from simulator.run import run_scene  # noqa: E402

CFL_FACTORS = (0.1, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0)
SIZES = (0.25, 1.0, 4.0, 16.0)


def cfl_sweep(directory: Path, device: str, end: float) -> list:
    rows = []
    for cfl in CFL_FACTORS:
        text = (ROOT / "scenes/dam_break.toml").read_text().replace("output_rate = 30.0",
                                                                    f"output_rate = 30.0\ncfl = {cfl}")
        scene = directory / f"dam_cfl_{cfl}.toml"
        scene.write_text(text)
        try:
            s = run_scene(scene, output=directory / f"cfl_{cfl}.h5", end_time=end, device=device,
                          cache_directory=directory / "cache")
            rows.append({"cfl": cfl, "dt": s["dt"], "steps_per_s": s["steps_per_s"], "max_density_error":
                         s["max_density_error"], "wall_s": s["wall_s"], "simulated_per_wall_s": end / s["wall_s"],
                         "diverged": False})
        except Exception as exc:  # a diverged run is a result here
            rows.append({"cfl": cfl, "diverged": True, "error": str(exc)})
        print(rows[-1], flush=True)
    return rows


def neighbor_sweep(directory: Path, device: str, steps: int) -> list:
    rows = []
    for factor in SIZES:
        scene = scaled_scene(directory, factor)
        for neighbors in ("sorted", "linked"):
            row = dict(time_ours(scene, neighbors, "swept", steps, device, directory / "cache"), size=factor)
            row["ms_per_step"] = 1e3 / row["steps_per_s"]
            rows.append(row)
            print({k: row[k] for k in ("particles", "neighbors", "ms_per_step")}, flush=True)
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None)
    parser.add_argument("--what", default="cfl,neighbors")
    parser.add_argument("--end", type=float, default=0.5, help="simulated seconds of each CFL run")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    wp.init()
    device = wp.get_device(args.device).alias
    warnings.simplefilter("ignore")
    report = {"device": device, "card": wp.get_device(device).name, "warp": wp.__version__,
              "date": time.strftime("%Y-%m-%d"), "default_cfl": 0.4}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if "cfl" in args.what:
            report["cfl"] = cfl_sweep(tmp, device, args.end)
        if "neighbors" in args.what:
            report["neighbors"] = neighbor_sweep(tmp, device, args.steps)
    out = args.out or ROOT / "benchmarks/results" / f"tradeoffs-{device.split(':')[0]}.json"
    out.write_text(json.dumps(report, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
