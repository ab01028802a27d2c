"""Issue 17's speed-ups against the accuracy they were bought at: each code state's step at 1M particles
(step_breakdown.py, H100) beside its validation run on the same card (validate.py --spacings 0.01,0.005
--tank-spacing 0.01 --tank-end 1): the dam break's front error at 0.005, its density error over T ≤ 3, the tank's
worst interior pressure error. A speed-up that moved the accuracy would show as a point off the others' line.

    python benchmarks/plot_speed_accuracy.py      # writes charts/speed-accuracy-issue17.png and its JSON

Each point's step time is from its own device call; the same-call before/after pairs are in benchmarks/README.md.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
CHARTS = Path(__file__).resolve().parent / "charts"
#: (label, step breakdown, validation): the code states of issue 17 in order, on an H100
STATES = [
    ("b63bd02 (IEEE math)", "step-breakdown-cuda-h100-exact.json", "validate-cuda-h100-exact.json"),
    ("approximate pair math", "step-breakdown-cuda-h100-approx.json", "validate-cuda-h100-approx.json"),
    ("direct loads", "step-breakdown-cuda-h100-fetch.json", "validate-cuda-h100-fetch.json"),
    ("r once, lanes", "step-breakdown-cuda-h100-lanes1.json", "validate-cuda-h100-lanes.json"),
    ("collision exit (defaults)", "step-breakdown-cuda-h100-collide.json", "validate-cuda-h100-collide.json"),
]


def point(label: str, breakdown: str, validation: str) -> dict:
    rows = json.loads((RESULTS / breakdown).read_text())["rows"]
    step = next(r for r in rows if r["particles"] > 500_000)
    cases = json.loads((RESULTS / validation).read_text())["rows"]
    dam = next(r for r in cases if r["case"] == "dam_break" and abs(r["spacing"] - 0.005) < 1e-9)
    tank = next(r for r in cases if r["case"] == "tank_at_rest")
    return {"label": label, "ms_per_step_1M": step["graph_ms_per_step"], "pairs_per_s": step["pairs_per_s"],
            "front_rms_0.005": dam["front_rms"], "density_error_T3_0.005": dam["max_density_error_compared"],
            "tank_worst_interior": tank["final_profile"]["worst_interior"]}


def main():
    points = [point(*s) for s in STATES]
    panels = [("front_rms_0.005", "dam break front RMS, 0.005 [%]"),
              ("density_error_T3_0.005", "density error, T ≤ 3 [%]"),
              ("tank_worst_interior", "tank at rest, worst interior p error [%]")]
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, (key, title) in zip(axes, panels):
        xs = [p["ms_per_step_1M"] for p in points]
        ys = [100 * p[key] for p in points]
        ax.plot(xs, ys, "o-", color="tab:blue")
        for k, (p, x, y) in enumerate(zip(points, xs, ys)):  # labels above and below in turn: the points crowd
            ax.annotate(p["label"], (x, y), textcoords="offset points", xytext=(2, 8 if k % 2 else -12), fontsize=7)
        ax.set_xlabel("ms a step, 1,030,400 particles (H100)")
        ax.set_title(title, fontsize=9)
        ax.set_ylim(0, max(ys) * 1.6)
        ax.grid(alpha=0.3)
    fig.suptitle("Issue 17: each speed-up's accuracy (NVIDIA H100)", fontsize=10)
    fig.tight_layout()
    CHARTS.mkdir(exist_ok=True)
    out = CHARTS / "speed-accuracy-issue17.png"
    fig.savefig(out, dpi=120)
    (RESULTS / "speed-accuracy-issue17.json").write_text(json.dumps(points, indent=2) + "\n")
    for p in points:
        print(f"{p['label']:<28} {p['ms_per_step_1M']:.3f} ms  front {100 * p['front_rms_0.005']:.1f}%  "
              f"density {100 * p['density_error_T3_0.005']:.2f}%  tank {100 * p['tank_worst_interior']:.1f}%")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
