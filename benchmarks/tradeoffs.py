"""Speed against accuracy (issue 4's charts 3 and 4, and the sound speed), on one device, JSON for plot_tradeoffs.py.

    python benchmarks/tradeoffs.py --device cuda --spacing 0.005   # all three sweeps on a GPU
    python benchmarks/tradeoffs.py --device cpu --what cfl          # the 2-core CPU: spacing 0.01
    python benchmarks/plot_tradeoffs.py                             # charts from results/tradeoffs-*.json

- cfl: dam_break, CFL factor 0.1 … 1.0: max density error and the surge front's RMS error against Martin & Moyce,
  against simulated seconds per wall second.
- sound: the same with the sound speed at 5, 10 (the derived default), 20 and 40 × √(2 g H).
- neighbors: dragon_box at ¼, 1, 4 and 16 × 65,536 particles, sorted vs linked: time per step.
- remedies: dam_break with issue 15's remedies off, each alone, the defaults, and the defaults with shifting: front
  error, density noise (the last frame), energy gain and the spray count (particles risen over a spacing above the
  highest start), against speed.
- dragons: dragons_dam_break (16,000 particles against two dragons) at the same CFL factors: whether it runs, its
  density error, particles in solids, steps/s: a step that the plain dam break takes may still fail at the dragons.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import tempfile
import time
import warnings
from pathlib import Path

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

import validate  # noqa: E402
from foundation.errors import SimulationError  # noqa: E402
from simulator.config import SCHEMA  # noqa: E402
from simulator.sph.params import SOUND_SPEED_FACTOR  # noqa: E402
from simulate_bench import scaled_scene, time_ours  # noqa: E402

CFL_FACTORS = (0.1, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0)
SOUND_FACTORS = (5.0, 10.0, 20.0, 40.0)
SIZES = (0.25, 1.0, 4.0, 16.0)


def dam_break_sweep(directory: Path, device: str, end: float, spacing: float, key: str, values, extra) -> list:
    """dam_break at `spacing` once per value, `extra(value)` giving the scene's text replacements: the max density
    error and the surge front's RMS error against Martin & Moyce (the worse of the two curves) against speed."""
    rows = []
    with contextlib.suppress(SimulationError):  # compile and load the kernels first: the first value's speed
        validate.dam_break(directory, spacing, device, min(end, 0.01), **extra(values[0]))  # counted it (GPU)
    for value in values:
        try:
            row = validate.dam_break(directory, spacing, device, end, **extra(value))
            row.update({key: value, "simulated_per_wall_s": end / row["wall_s"], "diverged": False})
            row.pop("front_error")
        except SimulationError as exc:  # a diverged run is a result here
            row = {key: value, "diverged": True, "error": str(exc)}
        rows.append(row)
        shown = (key, "dt", "steps_per_s", "max_density_error", "max_density_error_compared", "front_rms",
                 "density_noise", "energy_gain", "risen", "diverged")
        print({k: v for k, v in row.items() if k in shown}, flush=True)
    return rows


def cfl_sweep(directory, device, end, spacing, factors=CFL_FACTORS):
    return dam_break_sweep(directory, device, end, spacing, "cfl", factors,
                           lambda cfl: {"output_rate = 100.0": f"output_rate = 100.0\ncfl = {cfl}"})


def sound_sweep(directory, device, end, spacing):
    """Sound speed c0 = f √(2 g H), each set in the scene (the derived default is one of them,
    params.SOUND_SPEED_FACTOR): weakly compressible SPH trades density error, about (v/c0)², against a time step
    ∝ 1/c0."""
    expected = math.sqrt(2 * 9.81 * 0.4)
    return dam_break_sweep(directory, device, end, spacing, "sound_factor", SOUND_FACTORS,
                           lambda f: {"[physics]": f"[physics]\nsound_speed = {f * expected!r}"})


#: issue 15's remedies as [physics] lines: every one off, each alone, the defaults, the defaults and shifting
REMEDIES = {"none": 'density_diffusion = 0.0\ninitial_density = "uniform"',
            "diffusion": 'initial_density = "uniform"',
            "hydrostatic": "density_diffusion = 0.0",
            "defaults": "",
            "defaults+shifting": "shifting = 2.0"}


def remedies_sweep(directory, device, end, spacing):
    return dam_break_sweep(directory, device, end, spacing, "remedies", tuple(REMEDIES),
                           lambda name: {"[physics]": f"[physics]\n{REMEDIES[name]}"})


def dragons_sweep(directory: Path, device: str, end: float, factors=CFL_FACTORS) -> list:
    from simulator.pipeline.run import run_scene

    text = (ROOT / "scenes/dragons_dam_break.toml").read_text().replace('mesh = "meshes/', f'mesh = "{ROOT}/scenes/meshes/')
    rows = []
    for cfl in factors:
        scene = directory / f"dragons_{cfl:g}.toml"
        assert "end = 5.0" in text, "dragons_dam_break.toml changed: update the replacement"
        scene.write_text(text.replace("end = 5.0", f"end = {end}\ncfl = {cfl}"))
        try:
            s = run_scene(scene, output=directory / f"dragons_{cfl:g}.h5", device=device, cache_directory=directory / "cache")
            row = {key: s[key] for key in ("particles", "dt", "steps_per_s", "wall_s", "max_density_error", "inside_solid")
                   if key in s}
            row.update(cfl=cfl, simulated_per_wall_s=end / s["wall_s"], diverged=False)
        except SimulationError as exc:
            row = {"cfl": cfl, "diverged": True, "error": str(exc)}
        rows.append(row)
        print(row, flush=True)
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
    parser.add_argument("--what", default="cfl,sound,neighbors")
    parser.add_argument("--end", type=float, default=0.35, help="simulated seconds of each dam_break run")
    parser.add_argument("--spacing", type=float, default=0.01, help="dam_break particle spacing [m]")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--cfl-factors", default=",".join(map(str, CFL_FACTORS)), help="cfl and dragons sweeps")
    parser.add_argument("--dragons-end", type=float, default=2.0, help="simulated seconds of each dragons run")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    wp.init()
    device = wp.get_device(args.device).alias
    warnings.simplefilter("ignore")
    report = {"device": device, "card": wp.get_device(device).name, "warp": wp.__version__,
              "date": time.strftime("%Y-%m-%d"), "default_cfl": SCHEMA["time"]["cfl"][1],
              "default_sound_factor": SOUND_SPEED_FACTOR, "spacing": args.spacing, "end": args.end}
    out = args.out or ROOT / "benchmarks/results" / f"tradeoffs-{device.split(':')[0]}.json"
    factors = tuple(float(f) for f in args.cfl_factors.split(","))
    sweeps = {"cfl": lambda tmp: cfl_sweep(tmp, device, args.end, args.spacing, factors),
              "dragons": lambda tmp: dragons_sweep(tmp, device, args.dragons_end, factors),
              "sound": lambda tmp: sound_sweep(tmp, device, args.end, args.spacing),
              "remedies": lambda tmp: remedies_sweep(tmp, device, args.end, args.spacing),
              "neighbors": lambda tmp: neighbor_sweep(tmp, device, args.steps)}
    with tempfile.TemporaryDirectory() as tmp:
        for name in (n for n in args.what.split(",") if n in sweeps):
            report[name] = sweeps[name](Path(tmp))
            out.write_text(json.dumps(report, indent=1))  # after every sweep: a run cut short keeps the rest
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
