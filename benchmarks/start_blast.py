"""Scenes users write themselves (benchmarks/scenes/, kept out of the tuning loop), scored as issue 15 asks: the
fastest particle against the free-fall speed, particles rising over a spacing above the highest start, the energy
budget's largest gain, the elastic energy the start stores, the max speed after 0.1 s against 0.05 √(gH), and for
still water the interior pressure against ρ0 g depth over the last 0.1 s (analysis.interior_hydrostatic).
Scenes with emitters (the *_tap scenes) start on their nozzles: the nozzle's top and speed count as a start; the
particles risen over their start's energy height (height + v²/2g) are counted too, since a jet's splash may climb
above its nozzle on its own energy.

    python benchmarks/start_blast.py --device cpu                        # every scene in benchmarks/scenes
    python benchmarks/start_blast.py --device cpu --seeding block        # the seeding before the grid's lattice
    python benchmarks/start_blast.py --device cpu --set physics.density_diffusion=0   # a remedy off in every scene

--seeding block reproduces the earlier seeding (each block's own lattice from its lower corner) by replacing
simulator.pipeline.particles.grid_lattice for the run: the before/after of that remedy. Writes
benchmarks/results/start-blast-<device>[-block][-<key>=<value>...].json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

from simulator.output import analysis  # noqa: E402
from simulator.pipeline import particles  # noqa: E402
from simulator.pipeline.run import run_scene  # noqa: E402
from foundation.errors import SimulationError  # noqa: E402
from simulator.config import load_scene  # noqa: E402

SCENES = ROOT / "benchmarks/scenes"


def score(path: Path, summary: dict) -> dict:
    return {"particles": summary["particles"], **analysis.spray_scores(path), "wall_s": summary["wall_s"],
            "settled_s": summary.get("settled_s", 0.0), "settle_wall_s": summary.get("settle_wall_s", 0.0)}


def block_lattice(lower, upper, spacing, grid):
    return particles.lattice(lower, upper, spacing)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None)
    parser.add_argument("--scenes", default="", help="comma-separated scene files (default: benchmarks/scenes/*)")
    parser.add_argument("--seeding", choices=("grid", "block"), default="grid")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a scene override in every scene (as a sweep's), e.g. physics.density_diffusion=0")
    parser.add_argument("--collision", choices=("swept", "point", "none"), default="swept",
                        help="the collision against the voxels (run_scene's): none shows what its projection adds")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    wp.init()
    device = wp.get_device(args.device).alias
    if args.seeding == "block":
        particles.grid_lattice = block_lattice
    scenes = [Path(s) for s in args.scenes.split(",") if s] or sorted(SCENES.glob("*.toml"))
    overrides = {k: json.loads(v) for k, v in (item.split("=", 1) for item in args.set)}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for scene in scenes:
            try:
                summary = run_scene(load_scene(scene, overrides), output=Path(tmp) / f"{scene.stem}.h5",
                                    device=device, cache_directory=Path(tmp) / "cache", collision=args.collision)
            except SimulationError as error:  # a diverged scene is a result: the row says so, the rest still run
                rows.append({"scene": scene.stem, "seeding": args.seeding, "overrides": overrides,
                             "diverged": str(error)})
                print(f"{scene.stem:<16} {args.seeding:<5} DIVERGED: {error}", flush=True)
                continue
            row = dict(score(Path(tmp) / f"{scene.stem}.h5", summary), scene=scene.stem, seeding=args.seeding,
                       overrides=overrides, collision=args.collision)
            rows.append(row)
            late, bound = row["max_speed_after_0.1s"], row["still_bound_0.05_sqrt_gH"]
            print(f"{scene.stem:<16} {args.seeding:<5} n={row['particles']:>6,}  max {row['max_speed']:.2f} m/s = "
                  f"{row['speed_over_free_fall']:.2f} × free fall, risen {row['risen']} ({row['risen_over_head']} over the "
                  f"start's height + v²/2g), energy gain "
                  f"{100 * row['energy_gain']:+.2f}%, start's elastic {100 * row['elastic_at_start_over_potential']:.2f}%"
                  f" of its potential, after 0.1 s {late:.3f} m/s" + (f" (0.05 √(gH) = {bound:.3f})" if bound else "")
                  + (f", interior pressure / ρ0 g depth worst {100 * row['still_pressure_worst_interior']:.2f}% "
                     f"(last 0.1 s; last frame {100 * row['still_pressure_worst_interior_last_frame']:.2f}%)"
                     if row["still_pressure_worst_interior"] is not None else ""), flush=True)
    dev = wp.get_device(device)
    report = {"device": device, "card": dev.name, "warp": wp.__version__, "date": time.strftime("%Y-%m-%d"),
              "seeding": args.seeding, "overrides": overrides, "rows": rows}
    suffix = ("" if args.seeding == "grid" else "-block") + ("" if args.collision == "swept" else f"-{args.collision}") + "".join(f"-{k.split('.')[-1]}={v}" for k, v in overrides.items())
    out = args.out or ROOT / f"benchmarks/results/start-blast-{device.split(':')[0]}{suffix}.json"
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
