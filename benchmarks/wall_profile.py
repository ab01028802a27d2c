"""The water against the far wall of a Lobovský run over the plateau window, by height: its pressure p/(ρgH) (from
the particles' densities, p = k (ρ − ρ0) clamped at 0, as the solver has it), its velocity along and off the wall,
and how many particles each band averages (issue 15: the S3 plateau, 30 mm up, reads 28-30% low at every spacing
while S1, 3 mm, and S4, 80 mm, come within 20%).

    python benchmarks/wall_profile.py RUN.h5 [--band 0.01] [--reach 2]

RUN.h5: a run of scenes/lobovsky_dam_break.toml (`python benchmarks/lobovsky.py --keep DIR`). Particles within
`reach` spacings of the far wall (x = 1.61 m) and in the middle half of the width, over the frames in
lobovsky.PLATEAU_WINDOW (T = t √(g/H)), averaged in bands of `band` metres of height. Prints a table, writes JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

from lobovsky import H as EXPERIMENT_H, PLATEAU_WINDOW  # noqa: E402

from simulator.output.analysis import read_frames  # noqa: E402

WALL_X, WIDTH, GRAVITY = 1.61, 0.15, 9.81


def profile(path: Path, band: float, reach: float) -> dict:
    run = read_frames(path)
    x, v, rho, t, parameters = run["x"], run["v"], run["rho"], run["t"], run["parameters"]
    spacing, k, rho0 = parameters["spacing"], parameters["stiffness"], parameters["rest_density"]
    T = t * np.sqrt(GRAVITY / EXPERIMENT_H)
    frames = np.nonzero((T >= PLATEAU_WINDOW[0]) & (T <= PLATEAU_WINDOW[1]))[0]
    edges = np.arange(0.0, 0.2 + band / 2, band)
    sums = np.zeros((len(edges) - 1, 4))
    counts = np.zeros(len(edges) - 1)
    for frame in frames:
        near = (x[frame, :, 0] > WALL_X - reach * spacing) & (np.abs(x[frame, :, 2] - WIDTH / 2) < WIDTH / 4)
        y = x[frame, near, 1]
        p = np.maximum(k * (rho[frame, near] - rho0), 0.0) / (rho0 * GRAVITY * EXPERIMENT_H)
        which = np.digitize(y, edges) - 1
        inside = (which >= 0) & (which < len(counts))
        for column, values in enumerate((p, v[frame, near, 0], v[frame, near, 1], rho[frame, near] / rho0 - 1)):
            np.add.at(sums[:, column], which[inside], values[inside])
        np.add.at(counts, which[inside], 1)
    mean = sums / np.maximum(counts, 1)[:, None]
    rows = [{"y_m": float((edges[b] + edges[b + 1]) / 2), "p_over_rho_g_H": float(mean[b, 0]),
             "v_toward_wall_m_s": float(mean[b, 1]), "v_up_m_s": float(mean[b, 2]),
             "density_deviation": float(mean[b, 3]), "samples": int(counts[b])} for b in range(len(counts))]
    return {"file": str(path), "spacing": spacing, "frames": len(frames), "band_m": band, "reach_spacings": reach,
            "rows": rows}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--band", type=float, default=0.01)
    parser.add_argument("--reach", type=float, default=2.0, help="spacings off the wall")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    report = profile(args.run, args.band, args.reach)
    print(f"spacing {report['spacing']}, {report['frames']} frames in T {PLATEAU_WINDOW}; within "
          f"{args.reach} spacings of the far wall, the middle half of the width")
    print(f"{'height mm':>9} {'p/(ρgH)':>8} {'v toward wall':>13} {'v up':>7} {'ρ/ρ0 − 1':>9} {'samples':>7}")
    for r in report["rows"]:
        if r["samples"]:
            print(f"{r['y_m'] * 1e3:>9.0f} {r['p_over_rho_g_H']:>8.3f} {r['v_toward_wall_m_s']:>13.3f} "
                  f"{r['v_up_m_s']:>7.3f} {r['density_deviation']:>9.4f} {r['samples']:>7}")
    out = args.out or ROOT / f"benchmarks/results/wall-profile-{report['spacing']}.json"
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
