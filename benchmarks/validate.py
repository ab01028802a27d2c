"""Validation runs: dam break against Martin & Moyce (surge front, T ≤ 3), hydrostatic tank over 10 s.

    python benchmarks/validate.py --device cpu --spacings 0.02,0.01           # the 2-core CPU
    python benchmarks/validate.py --device cuda --spacings 0.01,0.005,0.0025  # finer, on a GPU
    python benchmarks/validate.py --device cuda --sound-factor 40              # a stiffer fluid: c0 = 40 √(2gH)
    python benchmarks/validate.py --device cuda --density summation            # the paper's summation density
    python benchmarks/validate.py --device cpu --density-diffusion 0 --initial-density uniform   # issue 15's before
    python benchmarks/validate.py --device cpu --settle 0                      # the tank unsettled (before settle.py)

Writes benchmarks/results/validate-<device>.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

from simulator.output import analysis  # noqa: E402
from simulator.sph.params import SOUND_SPEED_FACTOR  # noqa: E402
from simulator.pipeline.run import run_scene  # noqa: E402

CURVES = ROOT / "tests/data/validation"


def physics(sound_factor, density, column_height: float, diffusion=None, initial=None, alpha=None,
            wall_friction=None) -> dict:
    """The scene replacement for [physics]: c0 = sound_factor × √(2 g H) (None: the scene derives it,
    params.SOUND_SPEED_FACTOR), the density model, δ-SPH's δ, the initial density and Monaghan's α (None: the
    scene's default)."""
    sound_speed = None if sound_factor is None else sound_factor * math.sqrt(2 * 9.81 * column_height)
    keys = {"wall_friction": wall_friction, "artificial_viscosity": alpha, "initial_density": initial,
            "density_diffusion": diffusion, "sound_speed": sound_speed, "density": density}
    lines = [f"{key} = {json.dumps(value)}" for key, value in keys.items() if value is not None]
    return {"[physics]": "\n".join(["[physics]", *lines])} if lines else {}


def variant(directory: Path, name: str, **replace) -> Path:
    text = (ROOT / "scenes" / f"{name}.toml").read_text()
    for old, new in replace.items():
        text = text.replace(old, new)
    path = directory / f"{name}-{abs(hash(tuple(replace.items())))}.toml"
    path.write_text(text)
    return path


def dam_break(directory: Path, spacing: float, device: str, end: float = 0.35, **extra) -> dict:
    """dam_break at `spacing` for `end` s, frames at 100 Hz; `extra`: more text replacements of the scene file."""
    scene = variant(directory, "dam_break", **{"particle_spacing = 0.01": f"particle_spacing = {spacing}",
                                               "end = 0.5": f"end = {end}", "output_rate = 30.0": "output_rate = 100.0"},
                    **extra)
    out = directory / f"dam_{spacing}.h5"
    summary = run_scene(scene, output=out, device=device, cache_directory=directory / "cache")
    t, x, rho, params = analysis.read_run(out)
    # the front is compared for T ≤ 3; the run goes on past it into the surge's impact on the far wall (t ≈ 0.33 s),
    # where the density error is the water hammer's Δρ/ρ0 ~ v / c0 rather than the flow's Ma²: report both
    compared = analysis.martin_moyce_time(t, 0.2) <= 3.0
    compression = rho.max(axis=1) / params["rest_density"] - 1.0
    curves = sorted(CURVES.glob("martin_moyce*.csv"))
    fronts = analysis.surge_front(x)
    errors = {c.stem: analysis.martin_moyce_error(t, fronts, 0.2, c) for c in curves}
    # how much the front's definition matters: the edge with 1% of the fluid ahead of it instead of 0.1% (the
    # surge's thin tongue, one or two particle layers, carries the 0.1% ahead of the thicker nose behind it)
    fronts_99 = analysis.surge_front(x, quantile=99.0)
    rms_99 = max(analysis.martin_moyce_error(t, fronts_99, 0.2, c)["rms_relative_error"] for c in curves)
    return {"case": "dam_break", "spacing": spacing, "particles": summary["particles"], "wall_s": summary["wall_s"],
            "steps_per_s": summary["steps_per_s"], "dt": summary["dt"], "sound_speed": summary["sound_speed"],
            "density": params["density"], "max_density_error": summary["max_density_error"],
            "max_density_error_compared": float(max(compression[compared].max(), 0.0)), "front_error": errors,
            "front_rms": max(e["rms_relative_error"] for e in errors.values()), "front_rms_quantile_99": rms_99,
            "energy_gain": summary["energy_gain"], "max_expansion": summary["max_expansion"],
            "density_noise": analysis.density_noise(x[-1], rho[-1], params["h"], params["rest_density"]),
            "risen": analysis.risen(x, spacing)}


def tank(directory: Path, spacing: float, end: float, device: str, **extra) -> dict:
    scene = variant(directory, "tank_at_rest", **{"particle_spacing = 0.02": f"particle_spacing = {spacing}",
                                                  "end = 1.0": f"end = {end}", "output_rate = 20.0": "output_rate = 4.0"},
                    **extra)
    out = directory / f"tank_{spacing}.h5"
    summary = run_scene(scene, output=out, device=device, cache_directory=directory / "cache")
    t, x, rho, params = analysis.read_run(out)
    speeds = [float(np.linalg.norm(x[i] - x[i - 1], axis=1).max() / (t[i] - t[i - 1])) for i in range(1, len(t))]
    profiles = [analysis.hydrostatic_profile(x[i], rho[i], params, (0, 0, 0), (0.4, 0.4, 0.2)) for i in range(len(t))]
    return {"case": "tank_at_rest", "spacing": spacing, "particles": summary["particles"], "end": end,
            "density": params["density"],
            "sound_speed": summary["sound_speed"],
            "wall_s": summary["wall_s"], "max_density_error": summary["max_density_error"],
            "settled_s": summary.get("settled_s", 0.0), "surface": [p["surface"] for p in profiles], "times": t.tolist(),
            "centre_of_mass_y": x[:, :, 1].mean(axis=1).tolist(), "max_displacement_speed": speeds,
            "final_profile": profiles[-1]}


def dam_break_line(row: dict, spacing: float) -> str:
    errs = ", ".join(f"{k[-12:]} {v['rms_relative_error']:.1%}" for k, v in row["front_error"].items())
    return (f"dam_break s={spacing} n={row['particles']}: front RMS {errs}; max density error "
            f"{row['max_density_error']:.1%} (T ≤ 3: {row['max_density_error_compared']:.1%}); front at the 99% "
            f"quantile {row['front_rms_quantile_99']:.1%} ({row['wall_s']:.0f} s)")


def tank_line(row: dict, spacing: float, end: float) -> str:
    p = row["final_profile"]
    return (f"tank_at_rest s={spacing} {end:g} s: surface {row['surface'][0]:.4f} -> {row['surface'][-1]:.4f} m "
            f"(block top 0.3), pressure/hydrostatic worst interior {p['worst_interior']:.1%}, near wall "
            f"{p['worst_near_wall']:.1%}, last max speed {row['max_displacement_speed'][-1]:.4f} m/s")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None)
    parser.add_argument("--spacings", default="0.02,0.01", help="dam break particle spacings [m] (\"\": none)")
    parser.add_argument("--tank-spacing", type=float, default=0.02)
    parser.add_argument("--tank-end", type=float, default=10.0, help="simulated seconds of the tank (0: none)")
    parser.add_argument("--sound-factor", type=float, default=None,
                        help=f"c0 = F √(2 g H) in every run (default: the scenes' own, F = {SOUND_SPEED_FACTOR:g})")
    parser.add_argument("--density", choices=("summation", "continuity"), default=None,
                        help="the density model in every run (default: the scenes' own, continuity)")
    parser.add_argument("--density-diffusion", type=float, default=None,
                        help="δ-SPH's δ in every run (default: the scenes' own)")
    parser.add_argument("--artificial-viscosity", type=float, default=None,
                        help="Monaghan's α in every run (default: the scenes' own)")
    parser.add_argument("--wall-friction", type=float, default=None,
                        help="Monaghan's α against the walls in every run (default: the scenes' own, α's)")
    parser.add_argument("--initial-density", choices=("hydrostatic", "uniform"), default=None,
                        help="the start's density in every run (default: the scenes' own)")
    parser.add_argument("--settle", default=None,
                        help='[time] settle of both scenes: "auto" or seconds (default: the scenes\', "auto")')
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    wp.init()
    device = wp.get_device(args.device).alias
    rows = []
    warnings.simplefilter("ignore")
    report = {"device": device, "card": wp.get_device(device).name, "warp": wp.__version__,
              "date": time.strftime("%Y-%m-%d"), "sound_factor": args.sound_factor or SOUND_SPEED_FACTOR,
              "density": args.density or "the scenes' default",
              "density_diffusion": "the scenes' default" if args.density_diffusion is None else args.density_diffusion,
              "initial_density": args.initial_density or "the scenes' default",
              "artificial_viscosity": "the scenes' default" if args.artificial_viscosity is None else args.artificial_viscosity,
              "wall_friction": "the scenes' default" if args.wall_friction is None else args.wall_friction,
              "rows": rows}
    variant_name = (f"-c{args.sound_factor:g}" if args.sound_factor else "") + (f"-{args.density}" if args.density else "")
    variant_name += f"-delta{args.density_diffusion:g}" if args.density_diffusion is not None else ""
    variant_name += f"-{args.initial_density}" if args.initial_density else ""
    variant_name += f"-alpha{args.artificial_viscosity:g}" if args.artificial_viscosity is not None else ""
    variant_name += f"-wall{args.wall_friction:g}" if args.wall_friction is not None else ""
    variant_name += f"-settle{args.settle}" if args.settle is not None else ""
    report["settle"] = args.settle or "the scenes' default"
    out = args.out or ROOT / "benchmarks/results" / f"validate-{device.split(':')[0]}{variant_name}.json"

    def save():  # after every case: a run cut short keeps what it measured
        out.write_text(json.dumps(report, indent=1))

    def settings(column_height):  # the scene's [physics] for the options given, c0 from the column's height
        replace = physics(args.sound_factor, args.density, column_height, args.density_diffusion, args.initial_density,
                          args.artificial_viscosity, args.wall_friction)
        if args.settle is not None:
            value = args.settle if args.settle == "auto" else float(args.settle)
            replace["[time]"] = f"[time]\nsettle = {json.dumps(value)}"
        return replace

    def record(row):
        rows.append(row)
        save()
        return row

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for spacing in (float(s) for s in args.spacings.split(",") if s.strip()):
            print(dam_break_line(record(dam_break(tmp, spacing, device, **settings(0.4))), spacing), flush=True)
        if args.tank_end > 0:  # 0: dam break only
            row = record(tank(tmp, args.tank_spacing, args.tank_end, device, **settings(0.3)))
            print(tank_line(row, args.tank_spacing, args.tank_end), flush=True)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
