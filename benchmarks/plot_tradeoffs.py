"""Charts of speed against accuracy from the benchmark JSON files, each with its Pareto front and the default marked.

    python benchmarks/plot_tradeoffs.py     # reads benchmarks/results/*.json, writes benchmarks/charts/*.png
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parent
RESULTS, CHARTS = ROOT / "results", ROOT / "charts"


def pareto(points):
    """Indices of the points no other point beats on both axes (x: cost, lower better; y: error, lower better)."""
    front = []
    for i, (x, y) in enumerate(points):
        if not any((x2 <= x and y2 <= y) and (x2 < x or y2 < y) for j, (x2, y2) in enumerate(points) if j != i):
            front.append(i)
    return sorted(front, key=lambda i: points[i][0])


def dam_break_chart(report, sweep, key, label, default, out):
    """One dam_break sweep (report[sweep], rows keyed by `key`): max density error and the surge front's RMS error against
    Martin & Moyce (where the run recorded it), each against wall seconds per simulated second."""
    rows = [r for r in report[sweep] if not r["diverged"]]
    cost = [1.0 / r["simulated_per_wall_s"] for r in rows]  # wall seconds per simulated second
    panels = [("max_density_error", "max density error over the run [%]")]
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
        ax.set_xlabel(f"wall seconds per simulated second ({report['card']})")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
    diverged = [f"{r[key]:g}" for r in report[sweep] if r["diverged"]]
    title = f"dam_break, spacing {report.get('spacing', 0.01):g} m, {report.get('end', 0.5):g} s: {label.rstrip(' =')} against accuracy"
    fig.suptitle(title + (f" (diverged: {label} {', '.join(diverged)})" if diverged else ""), fontsize=9)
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


def voxel_chart(gpu, cpu, out, default_resolution=128):
    """Voxel size against time (GPU) and against accuracy (CPU run), both methods, dragon and armadillo."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for mesh, marker in (("dragon_50k", "o"), ("armadillo_86k", "s")):
        for method, color in (("conservative", "tab:blue"), ("paper", "tab:green")):
            timing = {r["resolution"]: r for r in gpu["rows"] if r["mesh"] == mesh and r["method"] == method}
            acc = {r["resolution"]: r["accuracy"] for r in cpu["rows"]
                   if r["mesh"] == mesh and r["method"] == method and "accuracy" in r}
            res = sorted(timing)
            axes[0].plot([1.0 / n for n in res], [timing[n]["voxelize_s"] * 1e3 for n in res], marker + "-",
                         color=color, label=f"{method}, {mesh}")
            ares = sorted(acc)
            gaps = [acc[n]["surface_samples_missed"] / 1e4 for n in ares]  # % of 10⁶ samples
            axes[1].plot([1.0 / n for n in ares], gaps, marker + "-", color=color, label=f"{method}, {mesh}")
    for ax in axes:
        ax.axvline(1.0 / default_resolution, color="tab:red", ls=":", label=f"default: 1/{default_resolution} of the longest side")
        ax.set_xscale("log")
        ax.set_xlabel("voxel size / longest side of the mesh")
    axes[0].set_yscale("log")
    axes[0].set_ylabel(f"voxelize time [ms] ({gpu['card']})")
    axes[1].set_ylabel("shell gaps: surface samples outside the boundary [%]")
    axes[0].set_title("voxel size against time", fontsize=9)
    axes[1].set_title("voxel size against accuracy (CPU run, 10⁶ surface samples)", fontsize=9)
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
            dam_break_chart(report, "cfl", "cfl", "CFL", report["default_cfl"], CHARTS / "cfl.png")
            made.append(f"cfl.png ({tradeoffs.name})")
        if "sound" in report:
            dam_break_chart(report, "sound", "sound_factor", "c0/√(2gH) =", report["default_sound_factor"],
                            CHARTS / "sound_speed.png")
            made.append(f"sound_speed.png ({tradeoffs.name})")
        if "neighbors" in report:
            neighbor_chart(report, CHARTS / "neighbors.png")
            made.append(f"neighbors.png ({tradeoffs.name})")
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
