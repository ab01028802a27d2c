"""Lobovský et al. 2014 (H = 300 mm): wall pressure at sensors 1, 3 and 4 against the experiment (issue 14).

    python benchmarks/lobovsky.py --device cpu --spacings 0.02,0.01            # the 2-core CPU
    python benchmarks/lobovsky.py --device cuda --spacings 0.005,0.0025        # a GPU
    python benchmarks/lobovsky.py --run RUN.h5 --out R.json                    # score a run made elsewhere
    python benchmarks/lobovsky.py --plot benchmarks/results/lobovsky-cpu.json  # redraw the chart from a JSON

Runs scenes/lobovsky_dam_break.toml at each spacing, reads its probes S1, S3, S4 from the run file and compares
p/(ρgH) against t √(g/H) with the experiment's curves (tests/data/validation/lobovsky2014_*.csv), ρ, g, H the
experiment's (1000 kg/m³, 9.81 m/s², 0.3 m) whatever the run's physics:

- impact time: the first upward crossing of p/(ρgH) = IMPACT_LEVEL, linearly interpolated between samples (or
  digitised points), the same for both; error relative to the experiment's; target 5% (TARGETS).
- plateau: the time mean of p/(ρgH) over PLATEAU_WINDOW (the linear interpolant's mean, so the digitised points'
  uneven spacing does not weight it); error relative to the experiment's; target 20%.
- peaks, reported and not gated (they scatter ~20% between the experiment's repeats): the impact's, the largest
  value within PEAK_SPAN after the curve's own impact time, and the second impact's, the largest in SECOND_PEAK_WINDOW.

A sensor is read at its probe line's first point (1 mm off the wall, the scene says why) and, beside it, at
DualSPHysics' offset, 1.5 spacings (0.75 of the kernel support) off the wall, interpolated along the line.

Beside the probes, `wall_water` reads the frames: how much water stands at the far wall over the plateau window and
what still water of that height would press at each sensor, and how far its density is from ρ0.

Writes benchmarks/results/lobovsky-<device>.json (every number, the command, the device, the curves) and
benchmarks/charts/lobovsky.png, and prints a table.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import h5py
import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

SCENE = ROOT / "scenes" / "lobovsky_dam_break.toml"
CURVES = ROOT / "tests" / "data" / "validation"
#: sensor name (the probe's) -> the experiment's curve
SENSORS = {"S1": "lobovsky2014_H300_sensor1_z3mm_pysph.csv", "S3": "lobovsky2014_H300_sensor3_z30mm_pysph.csv",
           "S4": "lobovsky2014_H300_sensor4_z80mm_pysph.csv"}
#: the experiment's constants: the comparison is against its ρ g H and √(g/H), not the run's (a run at other
#: physics must show as wrong, not be rescaled into agreement)
RHO, G, H = 1000.0, 9.81, 0.3
WALL_X = 1.61  # the far wall [m]: the probes' distance from it
#: impact: the first rise of p/(ρgH) through this level. Above the pressure of the thin sheet that runs along the
#: floor to the wall (ρ g × 1-3 cm, 0.03-0.1) and the experiment's baseline (≤ 0.023 before impact); below every
#: sensor's first peak and plateau (0.46-0.7), so each curve crosses it once on its rise, at the same level for
#: experiment and simulation. Not a fraction of the peak: the measured peak scatters ~20% between repeats, a
#: simulated one is a single step's spike (7-21 ρgH at sensor 1 at spacings 0.02-0.01), and sensor 4's largest
#: value is the second impact's (T ≈ 6), not the first.
IMPACT_LEVEL = 0.2
#: plateau window in T = t √(g/H): after the first impact's decay ends (T ≈ 3.9 at sensor 1, 3.4 at 3, 3.2 at 4)
#: and before the second impact, the back-breaking wave, rises (T ≈ 5.7-5.8 at all three). `flatness` in the JSON:
#: within it the experiment's std is 4.1 / 5.2 / 8.4% of its mean at sensors 1 / 3 / 4 (sensor 4 steps down from
#: 0.57 to 0.48 at T ≈ 4.5; [4.0, 4.4] would hold it to 0.9% but is too short to average the simulation's noise;
#: starting at 3.5 takes in sensor 1's decay, 9.2%)
PLATEAU_WINDOW = (4.0, 5.5)
PEAK_SPAN = 1.0
SECOND_PEAK_WINDOW = (5.5, 7.0)
#: the chart and the `smoothed_peak` measures use a running mean over this span of T (8.7 ms): sampled every step,
#: the simulated pressure carries the weakly compressible fluid's acoustic noise and single-particle spikes
SMOOTHING_T = 0.05
TARGETS = {"impact_time": 0.05, "plateau": 0.20}
#: the curves end at T = 6.98: the default run covers them
END_T = 7.03


def end_time(T: float = END_T) -> float:
    """Simulated seconds for T = t √(g/H) [s]."""
    return T / math.sqrt(G / H)


def voxel_for(spacing: float) -> float:
    """The largest voxel ≤ min(spacing, 10 mm) that divides 10 mm, so it divides the domain (1.61 × 0.6 × 0.15 m) and
    the walls stay where the experiment has them (the grid rounds its voxel count up and centres itself)."""
    return 0.01 / math.ceil(0.01 / min(spacing, 0.01) - 1e-9)


def read_curve(path) -> tuple:
    """(T, P) of an experiment CSV: t √(g/H), p/(ρgH)."""
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return data[:, 0], data[:, 1]


def impact_time(T, P, level: float = IMPACT_LEVEL) -> float:
    """The first T where P rises through `level`, linearly interpolated; NaN if it never does."""
    T, P = np.asarray(T, float), np.asarray(P, float)
    above = P >= level
    first = int(np.argmax(above))
    if not above[first]:
        return float("nan")
    if first == 0:
        return float(T[0])
    t0, t1, p0, p1 = T[first - 1], T[first], P[first - 1], P[first]
    return float(t0 + (level - p0) / (p1 - p0) * (t1 - t0))


def window_mean(T, P, window) -> float:
    """Time mean of the linear interpolant of (T, P) over window = (T0, T1); NaN if the data do not cover it."""
    T, P = np.asarray(T, float), np.asarray(P, float)
    if T[0] > window[0] or T[-1] < window[1]:
        return float("nan")
    grid = np.linspace(window[0], window[1], 2001)
    return float(np.interp(grid, T, P).mean())


def window_flatness(T, P, window) -> float:
    """Std of the interpolant over the window, relative to its mean."""
    grid = np.linspace(window[0], window[1], 2001)
    values = np.interp(grid, T, P)
    return float(values.std() / values.mean())


def peak_in(T, P, lower: float, upper: float) -> dict:
    T, P = np.asarray(T, float), np.asarray(P, float)
    use = (T >= lower) & (T <= upper)
    if not use.any():
        return {"T": float("nan"), "P": float("nan")}
    k = int(np.argmax(np.where(use, P, -np.inf)))
    return {"T": float(T[k]), "P": float(P[k])}


def running_mean(T, P, span: float = SMOOTHING_T) -> np.ndarray:
    """P averaged over a centred window of `span` (samples evenly spaced in T, as a probe's are)."""
    T, P = np.asarray(T, float), np.asarray(P, float)
    n = max(1, round(span / np.median(np.diff(T)))) if len(T) > 1 else 1
    return np.convolve(P, np.ones(n) / n, mode="same")


def measures(T, P, smoothed=None) -> dict:
    """Impact time, plateau and the two peaks of one curve (simulated or measured); `smoothed`: the curve's
    running mean, whose peaks are reported too."""
    impact = impact_time(T, P)
    lower, upper = (impact, impact + PEAK_SPAN) if math.isfinite(impact) else (0.0, -1.0)
    out = {"impact_T": impact, "plateau": window_mean(T, P, PLATEAU_WINDOW), "peak": peak_in(T, P, lower, upper),
           "second_peak": peak_in(T, P, *SECOND_PEAK_WINDOW)}
    if smoothed is not None:
        out["smoothed_peak"] = peak_in(T, smoothed, lower, upper)
        out["smoothed_second_peak"] = peak_in(T, smoothed, *SECOND_PEAK_WINDOW)
    return out


def compare(simulated: dict, measured: dict) -> dict:
    """Relative errors of the gated measures, with the targets and whether they are met."""
    out = {}
    for key, target in (("impact_T", TARGETS["impact_time"]), ("plateau", TARGETS["plateau"])):
        error = (simulated[key] - measured[key]) / measured[key]
        out[f"{key}_error"] = {"error": float(error), "target": target, "met": bool(abs(error) <= target)}
    out["peak_ratio"] = simulated["peak"]["P"] / measured["peak"]["P"]
    out["second_peak_ratio"] = simulated["second_peak"]["P"] / measured["second_peak"]["P"]
    return out


def experiment() -> dict:
    """The three curves' measures, and how flat each is over the plateau window."""
    out = {}
    for name, csv in SENSORS.items():
        T, P = read_curve(CURVES / csv)
        out[name] = {"curve": csv, **measures(T, P), "flatness": window_flatness(T, P, PLATEAU_WINDOW)}
    return out


def read_probes(path, spacing: float) -> dict:
    """Per sensor: T, P at the line's first point ('wall') and at 1.5 spacings off the wall ('offset'), and the
    first point's distance from the wall and its kernel sum. P and T in the experiment's units."""
    out = {}
    with h5py.File(path, "r") as f:
        for name in SENSORS:
            group = f[f"observables/probes/{name}"]
            position = group["position"][:]
            distance = WALL_X - position[:, 0]
            t = group["pressure/time"][:]
            p = group["pressure/value"][:] / (RHO * G * H)
            order = np.argsort(distance)
            offset = 1.5 * spacing
            if len(order) > 1 and distance[order[0]] <= offset <= distance[order[-1]]:
                at_offset = np.array([np.interp(offset, distance[order], row[order]) for row in p])
            else:
                at_offset = np.full(len(t), np.nan)
            out[name] = {"T": t * math.sqrt(G / H), "wall": p[:, order[0]], "offset": at_offset,
                         "wall_distance": float(distance[order[0]]), "offset_distance": offset,
                         "kernel_sum": group["kernel_sum/value"][:, order[0]]}
    return out


def wall_water(path) -> dict:
    """The water at the far wall, from the run's frames (a model-internal reference, beside the probes): the surge
    front (the 99.9% quantile of x) per frame; how high the fluid climbs the wall at most (within 0.1 m of it; the
    lid is at 0.6 m); and over the plateau window's frames, for the water within 0.06 m of the wall, its height
    (99th percentile of y), the p/(ρgH) still water of that height would give at each sensor, and for its bulk
    (more than 2h below that height) the mean density deviation from ρ0, the share of particles below ρ0 (which
    carry no pressure: p is clamped at 0) and their mean pressure over the hydrostatic ρ0 g (height − y)."""
    heights = {"S1": 0.003, "S3": 0.03, "S4": 0.08}
    top, fronts, rows = 0.0, [], []
    with h5py.File(path, "r") as f:
        params = json.loads(f["parameters"].attrs["parameters"])
        rho0, k, h = params["rest_density"], params["stiffness"], params["h"]
        times = f["particles/fluid/position/time"][:] * math.sqrt(G / H)
        for i, T in enumerate(times):
            x = f["particles/fluid/position/value"][i]
            fronts.append(float(np.percentile(x[:, 0], 99.9)))  # analysis.surge_front's edge: 0.1% of the fluid ahead
            top = max(top, float(np.max(x[x[:, 0] > WALL_X - 0.1, 1], initial=0.0)))
            near = x[:, 0] > WALL_X - 0.06
            if not (PLATEAU_WINDOW[0] <= T <= PLATEAU_WINDOW[1] and near.sum() > 10):
                continue
            surface = float(np.percentile(x[near, 1], 99))
            bulk = near & (x[:, 1] < surface - 2 * h)
            rho = f["particles/fluid/density/value"][i][bulk].astype(np.float64)
            weight = (rho0 * G * (surface - x[bulk, 1])).mean() if bulk.any() else float("nan")
            rows.append((surface, (rho / rho0 - 1).mean() if bulk.any() else float("nan"),
                         (rho < rho0).mean() if bulk.any() else float("nan"),
                         np.maximum(k * (rho - rho0), 0.0).mean() / weight if bulk.any() else float("nan")))
    mean = np.mean(rows, axis=0) if rows else np.full(4, np.nan)
    return {"front": {"T": np.round(times, 4).tolist(), "x_m": np.round(fronts, 4).tolist()},
            "max_height_m": top, "lid_m": 0.6, "plateau_frames": len(rows), "plateau_surface_m": float(mean[0]),
            "plateau_hydrostatic": {name: float((mean[0] - y) / H) for name, y in heights.items()},
            "plateau_bulk_density_deviation": float(mean[1]), "plateau_bulk_below_rest_density": float(mean[2]),
            "plateau_bulk_pressure_over_hydrostatic": float(mean[3])}


def score(path, spacing: float) -> dict:
    """Every measure of one run file against the experiment."""
    reference = experiment()
    probes = read_probes(path, spacing)
    sensors = {}
    for name, probe in probes.items():
        T = probe["T"]
        row = {"wall_distance_m": probe["wall_distance"], "offset_distance_m": probe["offset_distance"]}
        for where in ("wall", "offset"):
            if np.all(np.isnan(probe[where])):
                continue
            simulated = measures(T, probe[where], running_mean(T, probe[where]))
            row[where] = {**simulated, **compare(simulated, reference[name])}
        plateau = (T >= PLATEAU_WINDOW[0]) & (T <= PLATEAU_WINDOW[1])
        row["kernel_sum_plateau"] = float(np.mean(probe["kernel_sum"][plateau])) if plateau.any() else float("nan")
        row["samples"] = len(T)
        # the chart's curve: the running mean, one sample per 0.01 of T (a fifth of its span, so nothing is lost)
        every = max(1, round(0.01 / np.median(np.diff(T)))) if len(T) > 1 else 1
        row["curve"] = {"T": np.round(T[::every], 4).tolist(),
                        "P_smoothed": np.round(running_mean(T, probe["wall"])[::every], 4).tolist()}
        sensors[name] = row
    return {"experiment": reference, "sensors": sensors, "wall_water": wall_water(path)}


def simulate(spacing: float, device: str, end: float, output_rate: float, directory: Path,
             density: str | None = None, overrides: dict | None = None) -> tuple:
    """Run the scene at `spacing` (voxel from voxel_for; density: the model, None for the scene's default;
    overrides: more scene keys, e.g. {"physics.gravity": [0, -4.905, 0]}). Returns (run file, run summary)."""
    from simulator.pipeline.run import run_scene
    from simulator.config import load_scene

    keys = {"scene.particle_spacing": spacing, "scene.voxel_size": voxel_for(spacing), "time.end": end,
            "time.output_rate": output_rate, **(overrides or {})}
    if density:
        keys["physics.density"] = density
    scene = load_scene(SCENE, overrides=keys)
    out = directory / f"lobovsky_{spacing:g}.h5"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summary = run_scene(scene, output=out, device=device, cache_directory=directory / "cache")
    return out, summary


def finite(value):
    """value with every non-finite float as None (JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(report: dict) -> str:
    """JSON, indented, with each list of numbers on one line (the curves)."""
    text = json.dumps(finite(report), indent=1)
    return re.sub(r"\[\s+([-0-9.eE,\s]+|[-0-9.eE,\snul]+)\s+\]", lambda m: "[" + " ".join(m.group(1).split()) + "]", text)


def git_commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""


def table(report: dict) -> str:
    lines = [("| spacing | particles | sensor | impact T sim / exp (error) | plateau sim / exp (error) | "
              "peak sim (smoothed) / exp | 2nd peak sim (smoothed) / exp | at 1.5 spacings: impact, plateau error |"),
             "|---|---|---|---|---|---|---|---|"]
    for row in report["rows"]:
        for name, sensor in row["sensors"].items():
            w, e = sensor["wall"], row["experiment"][name]
            o = sensor.get("offset")
            offset = f"{o['impact_T_error']['error']:+.1%}, {o['plateau_error']['error']:+.1%}" if o else "–"
            lines.append(
                f"| {row['spacing']:g} | {row['particles']:,} | {name} | {w['impact_T']:.3f} / {e['impact_T']:.3f} "
                f"({w['impact_T_error']['error']:+.1%}) | {w['plateau']:.3f} / {e['plateau']:.3f} "
                f"({w['plateau_error']['error']:+.1%}) | {w['peak']['P']:.2f} ({w['smoothed_peak']['P']:.2f}) / "
                f"{e['peak']['P']:.2f} | {w['second_peak']['P']:.2f} ({w['smoothed_second_peak']['P']:.2f}) / "
                f"{e['second_peak']['P']:.2f} | {offset} |")
    return "\n".join(lines)


def plot(report: dict, path: Path) -> None:
    """Experiment against every run, one panel per sensor (matplotlib's Agg canvas, no display)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(SENSORS), sharey=False)
    for ax, (name, csv) in zip(axes, SENSORS.items()):
        T, P = read_curve(CURVES / csv)
        ax.plot(T, P, color="black", lw=1.4, label="Lobovský et al. 2014")
        for row in report["rows"]:
            curve = row["sensors"][name]["curve"]
            ax.plot(curve["T"], curve["P_smoothed"], lw=0.9,
                    label=f"voxsph, spacing {row['spacing']:g} m ({row['particles']:,} particles)")
        ax.axhline(IMPACT_LEVEL, color="grey", lw=0.6, ls=":")
        ax.axvspan(*PLATEAU_WINDOW, color="grey", alpha=0.12, lw=0)
        ax.set_xlim(0, 7.2)
        ax.set_title(f"{name}: y = {1000 * {'S1': 0.003, 'S3': 0.03, 'S4': 0.08}[name]:.0f} mm on the far wall")
        ax.set_xlabel("t √(g/H)")
        ax.set_ylabel("p / (ρ g H)")
    axes[0].legend(fontsize=8, loc="upper left")
    where = report["card"] if report["device"].startswith("cuda") else report.get("machine", "CPU")
    density = report.get("density", "continuity").split()[0]
    fig.suptitle(f"Lobovský dam break, H = 0.3 m, {where}, {density} density: probes 1 mm off the wall, running "
                 f"mean over Δ(t √(g/H)) = {SMOOTHING_T:g}; shaded: plateau window, dotted: impact level "
                 f"{IMPACT_LEVEL:g}", fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None)
    parser.add_argument("--spacings", default="0.02", help="particle spacings [m], comma-separated")
    parser.add_argument("--end-time", type=float, default=end_time(),
                        help=f"simulated seconds (default {end_time():.3f}: t √(g/H) = {END_T}, past the curves' end)")
    parser.add_argument("--output-rate", type=float, default=20.0, help="particle frames per simulated second")
    parser.add_argument("--density", choices=("summation", "continuity"), default=None,
                        help="the density model (default: the scene's, continuity); the JSON's name gets it")
    parser.add_argument("--wall-friction", type=float, default=None,
                        help="Monaghan's α against the walls (default: the scene's, α's); the JSON's name gets it")
    parser.add_argument("--run", type=Path, default=None, help="score this run file instead of running (its spacing "
                        "is read from the file)")
    parser.add_argument("--plot", type=Path, default=None, help="only redraw the chart from this JSON")
    parser.add_argument("--keep", type=Path, default=None, help="keep the run files in this folder")
    parser.add_argument("-o", "--out", type=Path, default=None)
    parser.add_argument("--chart", type=Path, default=ROOT / "benchmarks/charts/lobovsky.png")
    args = parser.parse_args()
    if args.plot:
        plot(json.loads(args.plot.read_text()), args.chart)
        print(f"wrote {args.chart}")
        return
    import warp as wp

    wp.init()
    device = wp.get_device(args.device).alias
    rows = []
    report = {"command": " ".join(["python", *sys.argv]), "device": device, "card": wp.get_device(device).name,
              "machine": f"{platform.machine()} ({os.cpu_count()} cores)",
              "warp": wp.__version__, "commit": git_commit(), "date": time.strftime("%Y-%m-%d"),
              "density": args.density or "continuity (the scene's default)",
              "wall_friction": "the scene's (α's)" if args.wall_friction is None else args.wall_friction,
              "definitions": {"impact_level": IMPACT_LEVEL, "plateau_window_T": PLATEAU_WINDOW, "peak_span_T": PEAK_SPAN,
                              "second_peak_window_T": SECOND_PEAK_WINDOW, "smoothing_T": SMOOTHING_T,
                              "targets": TARGETS, "rho_g_H": [RHO, G, H]},
              "rows": rows}
    suffix = (f"-{args.density}" if args.density else "") + \
        (f"-wall{args.wall_friction:g}" if args.wall_friction is not None else "")
    out = args.out or ROOT / "benchmarks/results" / f"lobovsky-{device.split(':')[0]}{suffix}.json"

    def save():  # after every run: a sweep cut short keeps what it measured
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(dumps(report))

    with tempfile.TemporaryDirectory() as tmp:
        directory = args.keep or Path(tmp)
        directory.mkdir(parents=True, exist_ok=True)
        jobs = [None] if args.run else [float(s) for s in args.spacings.split(",") if s.strip()]
        for spacing in jobs:
            if args.run:
                path = args.run
                with h5py.File(path, "r") as f:
                    params = json.loads(f["parameters"].attrs["parameters"])
                    particles = int(f["particles/fluid/position/value"].shape[1])
                spacing = params["spacing"]
                summary = {"particles": particles, "wall_s": None, "dt": params["dt"], "steps": None,
                           "sound_speed": params["sound_speed"], "max_density_error": None}
            else:
                path, summary = simulate(spacing, device, args.end_time, args.output_rate, directory, args.density,
                                         {"physics.wall_friction": args.wall_friction}
                                         if args.wall_friction is not None else None)
            scored = score(path, spacing)
            row = {"spacing": spacing, "voxel_size": voxel_for(spacing), "particles": summary["particles"],
                   "water_fraction": summary["particles"] * spacing**3 / (0.6 * 0.3 * 0.15),
                   "removed_particles": summary.get("removed_particles"), "wall_s": summary["wall_s"],
                   "steps": summary["steps"], "dt": summary["dt"], "sound_speed": summary["sound_speed"],
                   "max_density_error": summary["max_density_error"], "end_time": args.end_time, **scored}
            rows.append(row)
            save()
            for name, sensor in row["sensors"].items():
                w = sensor["wall"]
                print(f"s={spacing:g} n={row['particles']} {name}: impact T {w['impact_T']:.3f} "
                      f"(exp {row['experiment'][name]['impact_T']:.3f}, {w['impact_T_error']['error']:+.1%}), plateau "
                      f"{w['plateau']:.3f} (exp {row['experiment'][name]['plateau']:.3f}, "
                      f"{w['plateau_error']['error']:+.1%}), peak {w['peak']['P']:.2f} "
                      f"(exp {row['experiment'][name]['peak']['P']:.2f})", flush=True)
    print(table(report))
    plot(report, args.chart)
    print(f"wrote {out} and {args.chart}")


if __name__ == "__main__":
    main()
