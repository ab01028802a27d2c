"""Where the particles that rise over the highest start go, and on what energy (issue 15's "risen" count in a dam
break): from a run's trajectory file, each risen particle's peak (time, place, height), its specific mechanical
energy e = |v|²/2 + g y at its peak against its own start's g y0 (what the fluid's pressure gave it on the way),
and the flow's stagnation head (y + |v|²/2g, the height an ideal jet of that speed reaches) over the frames before.

Why: a surge hitting a wall or an obstacle runs up it; in the ideal dam-break solution the front moves at 2 √(gH),
whose head is 2H, so a thin runup over the column's height H is physics, fed by the pressure of the water behind
(the run's total energy still never grows). A particle risen far over every head, or away from any solid, is not.

    python benchmarks/runup.py RUN.h5 [--spacing S]
    python benchmarks/runup.py --scene scenes/dragons_dam_break.toml --set time.end=1.2 --set time.output_rate=100

Prints a table of the risen particles' peaks by place and writes benchmarks/results/runup-<scene>-<device>.json.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import tomllib
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

from simulator.output.analysis import read_frames  # noqa: E402

GRAVITY = 9.81


def runup(path: Path, up: int = 1) -> dict:
    run = read_frames(path)
    x, v, t, parameters, scene_text = run["x"], run["v"], run["t"], run["parameters"], run["scene_text"]
    spacing = parameters["spacing"]
    domain = tomllib.loads(scene_text).get("scene", {}).get("domain") if scene_text else None
    y = x[:, :, up]
    floor = float(y.min())
    top = float(y[0].max())
    depth = top - floor + spacing  # the column's height H (the lattice's top layer is half a spacing below its top)
    speed2 = (v ** 2).sum(axis=2)
    energy = 0.5 * speed2 + GRAVITY * (y - floor)  # [J/kg] from the lowest point reached
    head = y - floor + speed2 / (2 * GRAVITY)
    risen = np.nonzero((y > top + spacing).any(axis=0))[0]
    rows = []
    for i in risen:
        k = int(np.argmax(y[:, i]))
        # the peak's distance to the nearest side wall of the scene's box (its faces along the other two axes)
        side = [a for a in range(3) if a != up]
        wall = min(min(x[k, i, a] - domain["min"][a], domain["max"][a] - x[k, i, a]) for a in side) \
            if domain else None
        crossing = int(np.argmax(y[:, i] > top))  # the first frame over the highest start
        rows.append({"particle": int(i), "peak_time": float(t[k]), "peak": x[k, i].tolist(),
                     "peak_over_H": float((y[k, i] - floor) / depth),
                "peak_to_side_wall": None if wall is None else float(wall),
                     "energy_at_peak_over_start": float(energy[k, i] / max(energy[0, i], 1e-12)),
                     "max_energy_over_start": float(energy[:, i].max() / max(energy[0, i], 1e-12)),
                     "speed_at_crossing": float(np.sqrt(speed2[crossing, i])),
                     "flow_head_before_over_H": float(head[:max(crossing, 1)].max() / depth)})
    gained = energy.max(axis=0) / np.maximum(energy[0], 1e-12)
    return {"file": str(path), "particles": int(x.shape[1]), "spacing": spacing, "H": depth,
            "highest_start_over_H": float((top - floor) / depth), "risen": len(rows),
            "highest_peak_over_H": max((r["peak_over_H"] for r in rows), default=None),
            "flow_head_max_over_H": float(head.max() / depth),
            "particles_whose_energy_ever_exceeds_start": int((gained > 1.0 + 1e-6).sum()),
            "rows": rows}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", nargs="?", type=Path)
    parser.add_argument("--scene", type=Path)
    parser.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = args.run
        if args.scene:
            from cli.common import parse_settings
            from simulator.config import load_scene
            from simulator.pipeline.run import run_scene

            run = Path(tmp) / "run.h5"
            run_scene(load_scene(args.scene, parse_settings(args.settings)), output=run, device=args.device,
                      cache_directory=Path(tmp) / "cache")
        report = runup(run)
    report["scene"] = str(args.scene or args.run)
    rows = report["rows"]
    print(f"{report['particles']:,} particles, H = {report['H']:.3f} m; {report['risen']} risen over the highest start "
          f"+ a spacing; highest peak {report['highest_peak_over_H'] or 0:.2f} H; the flow's highest head "
          f"(y + v²/2g) {report['flow_head_max_over_H']:.2f} H")
    if rows:
        peaks = np.array([r["peak"] for r in rows])
        print("peaks: x from {:.2f} to {:.2f} m, z from {:.2f} to {:.2f} m, t from {:.2f} to {:.2f} s".format(
            peaks[:, 0].min(), peaks[:, 0].max(), peaks[:, 2].min(), peaks[:, 2].max(),
            min(r["peak_time"] for r in rows), max(r["peak_time"] for r in rows)))
        print("energy at the peak over the start's: median {:.2f}, max {:.2f}; the flow's head before each "
              "crossed the top: median {:.2f} H".format(
                  np.median([r["energy_at_peak_over_start"] for r in rows]),
                  max(r["energy_at_peak_over_start"] for r in rows),
                  np.median([r["flow_head_before_over_H"] for r in rows])))
        near = [r for r in rows if r["peak_to_side_wall"] is not None and r["peak_to_side_wall"] <= 5 * report["spacing"]]
        if rows[0]["peak_to_side_wall"] is not None:
            rest = [r for r in rows if r not in near]
            print(f"{len(near)} peak within 5 spacings of a side wall of the box (up to "
                  f"{max((r['peak_over_H'] for r in near), default=0):.2f} H), {len(rest)} further from them (up to "
                  f"{max((r['peak_over_H'] for r in rest), default=0):.2f} H)")
    name = Path(report["scene"]).stem
    out = args.out or ROOT / f"benchmarks/results/runup-{name}-{args.device}.json"
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
