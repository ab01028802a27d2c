"""Charts of speed against accuracy from the benchmark JSON files, each with its Pareto front and the default marked.

    python benchmarks/plot_tradeoffs.py     # reads benchmarks/results/*.json, writes benchmarks/charts/*.png
    (remedies.png from results/remedies-<device>.json: tradeoffs.py --what remedies --out that file)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parent
RESULTS, CHARTS = ROOT / "results", ROOT / "charts"
sys.path.insert(0, str(ROOT.parent))
from simulator.config import SCHEMA  # noqa: E402  (the defaults the charts mark)
from simulator.sph.params import SOUND_SPEED_FACTOR  # noqa: E402


def pareto(points):
    """Indices of the points no other point beats on both axes (x: cost, lower better; y: error, lower better)."""
    front = []
    for i, (x, y) in enumerate(points):
        if not any((x2 <= x and y2 <= y) and (x2 < x or y2 < y) for j, (x2, y2) in enumerate(points) if j != i):
            front.append(i)
    return sorted(front, key=lambda i: points[i][0])


def dam_break_chart(report, sweep, key, label, default, out, note=""):
    """One dam_break sweep (report[sweep], rows keyed by `key`): max density error and the surge front's RMS error against
    Martin & Moyce (where the run recorded it), each against wall seconds per simulated second."""
    rows = [r for r in report[sweep] if not r["diverged"]]
    cost = [1.0 / r["simulated_per_wall_s"] for r in rows]  # wall seconds per simulated second
    panels = [("max_density_error", "max density error over the run [%]")]
    if all(r.get("max_density_error_compared") is not None for r in rows):  # sweeps since the compared window
        panels.append(("max_density_error_compared", "max density error, T ≤ 3 (before the far wall) [%]"))
    if all(r.get("front_rms") is not None for r in rows):
        panels.append(("front_rms", "surge front RMS error vs Martin & Moyce [%]"))
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4), squeeze=False)
    for ax, (metric, ylabel) in zip(axes[0], panels):
        error = [100 * r[metric] for r in rows]
        ax.plot(cost, error, "o", color="tab:blue")
        for r, x, y in zip(rows, cost, error):
            ax.annotate(f"{label} {r[key]:g}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
        front = pareto(list(zip(cost, error)))
        ax.plot([cost[i] for i in front], [error[i] for i in front], "-", color="tab:orange", label="Pareto front")
        marked = [i for i, r in enumerate(rows) if r[key] == default]
        if marked:
            ax.plot(cost[marked[0]], error[marked[0]], "*", ms=16, color="tab:red", label=f"default {label} {default:g}")
        ax.set_xscale("log")
        ax.set_ylim(bottom=0)  # from zero: differences of a tenth of a point are run-to-run noise, not a trend
        ax.set_xlabel(f"wall seconds per simulated second ({report['card']})")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
    diverged = [f"{r[key]:g}" for r in report[sweep] if r["diverged"]]
    title = f"dam_break, spacing {report.get('spacing', 0.01):g} m, {report.get('end', 0.5):g} s: {label.rstrip(' =')} against accuracy"
    fig.suptitle(title + (f" (diverged: {label} {', '.join(diverged)})" if diverged else "") + note, fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def neighbor_chart(report, out):
    fig, ax = plt.subplots(figsize=(6, 4))
    for method, style in (("sorted", "o-"), ("linked", "s--")):
        rows = [r for r in report["neighbors"] if r["neighbors"] == method]
        ax.plot([r["particles"] for r in rows], [r["ms_per_step"] for r in rows], style,
                label=method + (" (default)" if method == "sorted" else " (the paper's)"))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("particles (dragon_box, scaled)")
    ax.set_ylabel(f"ms per step, swept collision ({report['card']})")
    ax.set_title("neighbour search: time per step against particle count", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def remedies_chart(report, out):
    """Issue 15's remedies as points: the dam break's front error, density noise, energy gain and spray count, each
    against wall seconds per simulated second; the defaults starred."""
    rows = [r for r in report["remedies"] if not r["diverged"]]
    cost = [1.0 / r["simulated_per_wall_s"] for r in rows]
    panels = [("front_rms", 100, "surge front RMS error vs Martin & Moyce [%]"),
              ("density_noise", 100, "density noise, last frame [% of ρ0]"),
              ("energy_gain", 100, "largest energy gain [% of the start]"),
              ("risen", 1, "particles risen over a spacing above the start")]
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4), squeeze=False)
    for ax, (metric, scale, ylabel) in zip(axes[0], panels):
        values = [scale * r[metric] for r in rows]
        ax.plot(cost, values, "o", color="tab:blue")
        for r, x, y in zip(rows, cost, values):
            ax.annotate(r["remedies"], (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
        for x, y, r in zip(cost, values, rows):
            if r["remedies"] == "defaults":
                ax.plot(x, y, "*", ms=15, color="tab:red", label="the defaults")
        ax.set_ylim(bottom=0)
        ax.set_xlabel(f"wall seconds per simulated second ({report['card']})")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
    fig.suptitle(f"dam_break, spacing {report['spacing']:g} m, {report['end']:g} s: issue 15's remedies against "
                 "speed and accuracy", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def voxel_chart(gpu, cpu, out, default_resolution=128):
    """Chart 1: voxelize time (GPU) against accuracy (CPU run: libigl reference), both methods and trimesh, dragon
    and armadillo. Left: wrong voxels as a share of the true inside, with the Pareto front over the gap-free
    results (the paper's leak, so they cannot be on it); right: shell gaps against voxel size."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    styles = {"conservative": ("tab:blue", "ours (conservative)"), "paper": ("tab:green", "paper (depth maps)"),
              "trimesh voxelized(pitch).fill()": ("tab:gray", "trimesh")}
    for mesh, marker in (("dragon_50k", "o"), ("armadillo_86k", "s")):
        front_points = []
        for method, (color, label) in styles.items():
            timing = {r["resolution"]: r for r in gpu["rows"] if r["mesh"] == mesh and r["method"] == method}
            acc = {r["resolution"]: r["accuracy"] for r in cpu["rows"]
                   if r["mesh"] == mesh and r["method"] == method and "accuracy" in r}
            res = sorted(set(timing) & set(acc))
            cost = [timing[n]["voxelize_s"] * 1e3 for n in res]
            wrong = [100 * acc[n]["wrong_voxels"] / acc[n]["reference_inside"] for n in res]
            leaks = method == "paper"
            axes[0].plot(cost, wrong, marker + ("--" if leaks else "-"), color=color, mfc="none" if leaks else color,
                         label=f"{label}, {mesh}" + (" (leaks)" if leaks else ""))
            for n, x, y in zip(res, cost, wrong):
                axes[0].annotate(f"{n}", (x, y), textcoords="offset points", xytext=(3, 3), fontsize=7)
                if not leaks:
                    front_points.append((x, y, n == default_resolution and method == "conservative"))
            gaps = [acc[n].get("surface_samples_missed", 0) / 1e4 for n in res]  # % of 10⁶ samples
            if method != "trimesh voxelized(pitch).fill()":
                axes[1].plot([1.0 / n for n in res], gaps, marker + "-", color=color, label=f"{label}, {mesh}")
        front = pareto([(x, y) for x, y, _ in front_points])
        axes[0].plot([front_points[i][0] for i in front], [front_points[i][1] for i in front], "-", color="tab:orange",
                     lw=3, alpha=0.4, label="Pareto front (gap-free)" if mesh == "dragon_50k" else None)
        for x, y, default in front_points:
            if default:
                axes[0].plot(x, y, "*", ms=15, color="tab:red",
                             label=f"default {default_resolution} along the longest side" if mesh == "dragon_50k" else None)
    axes[0].set_xscale("log")
    axes[0].set_xlabel(f"voxelize time [ms] ({gpu['card']}); labels: voxels along the longest side")
    axes[0].set_ylabel("wrong voxels / true inside voxels [%]")
    axes[0].set_title("voxel size: time against wrong voxels (ours: the boundary shell, by design)", fontsize=9)
    axes[0].legend(fontsize=6)
    axes[1].axvline(1.0 / default_resolution, color="tab:red", ls=":", label=f"default: 1/{default_resolution} of the longest side")
    axes[1].set_xscale("log")
    axes[1].set_xlabel("voxel size / longest side of the mesh")
    axes[1].set_ylabel("shell gaps: surface samples outside the boundary [%]")
    axes[1].set_title("voxel size against shell gaps (CPU run, 10⁶ surface samples)", fontsize=9)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main():
    CHARTS.mkdir(exist_ok=True)
    made = []
    # the GPU's run where there is one, else the CPU's
    for tradeoffs in (RESULTS / "tradeoffs-cpu.json", RESULTS / "tradeoffs-cuda.json"):
        if not tradeoffs.exists():
            continue
        report = json.loads(tradeoffs.read_text())
        if "cfl" in report:
            dragons = report.get("dragons", [])
            failed = [f"{r['cfl']:g}" for r in dragons if r["diverged"]]
            note = f"\ndragons_dam_break ({report.get('dragons_card', report['card'])}): diverged at CFL {', '.join(failed)}" if failed else ""
            # the star marks today's default (SCHEMA), which may differ from the one the sweep ran with
            dam_break_chart(report, "cfl", "cfl", "CFL", SCHEMA["time"]["cfl"][1], CHARTS / "cfl.png", note)
            made.append(f"cfl.png ({tradeoffs.name})")
        if "sound" in report:
            dam_break_chart(report, "sound", "sound_factor", "c0/√(2gH) =", SOUND_SPEED_FACTOR,
                            CHARTS / "sound_speed.png")
            made.append(f"sound_speed.png ({tradeoffs.name})")
        if "neighbors" in report:
            neighbor_chart(report, CHARTS / "neighbors.png")
            made.append(f"neighbors.png ({tradeoffs.name})")
    # the GPU's last (of its cards, the newest file), where there is one
    for remedies in [RESULTS / "remedies-cpu.json", *sorted(RESULTS.glob("remedies-cuda*.json"),
                                                               key=lambda p: p.stat().st_mtime)]:
        if remedies.exists():
            remedies_chart(json.loads(remedies.read_text()), CHARTS / "remedies.png")
            made.append(f"remedies.png ({remedies.name})")
    simulate = RESULTS / "simulate-cuda.json"
    if "neighbors.png" not in " ".join(made) and simulate.exists():
        # two sizes from the simulate benchmark until tradeoffs.py has swept four
        report = json.loads(simulate.read_text())
        rows = [dict(r, ms_per_step=1e3 / r["steps_per_s"]) for r in report["rows"]
                if r["code"] == "voxsph" and r["collision"] == "swept"]
        neighbor_chart(dict(report, neighbors=rows), CHARTS / "neighbors.png")
        made.append("neighbors.png (simulate-cuda.json)")
    gpu, cpu = RESULTS / "voxelize-cuda.json", RESULTS / "voxelize-cpu.json"
    if gpu.exists() and cpu.exists():
        voxel_chart(json.loads(gpu.read_text()), json.loads(cpu.read_text()), CHARTS / "voxelize.png")
        made.append("voxelize.png")
    print("wrote", ", ".join(made) or "nothing (no results yet)")


if __name__ == "__main__":
    main()
