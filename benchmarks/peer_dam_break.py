"""Peer comparison of the dam-break surge front: SPlisHSPlasH (DFSPH, WCSPH) and voxsph on the same setup.

    /tmp/sphv/bin/pip install pysplishsplash==2.19.0 && /tmp/sphv/bin/pip install -e .   # both in one environment
    LD_PRELOAD=/lib/x86_64-linux-gnu/libGLdispatch.so.0 /tmp/sphv/bin/python benchmarks/peer_dam_break.py
    LD_PRELOAD=... /tmp/sphv/bin/python benchmarks/peer_dam_break.py --spacings 0.02 --runs dfsph,voxsph

The setup is scenes/dam_break.toml: tank 0.8 × 0.5 × 0.1 m, column x ≤ 0.2, y ≤ 0.4 at rest, particles on the
lattice (i + ½) s, frames at 60 Hz to t = 0.45 s. SPlisHSPlasH: particleRadius r = s/2 (support 4r = 2s, our h), a box
boundary the size of the tank plus 2r each side (volume maps, Bender 2019, their default; scene() says why the gap),
water's kinematic viscosity ν = 1e-6 m²/s (standard viscosity; no wall friction). DFSPH at their defaults; WCSPH
with our equation of state p = ρ0 c0² (ρ/ρ0 − 1), c0 = 20 √(2gH), at a quarter of our time step (WCSPH_CFL).
`dfsph-nu`: DFSPH with ν = α c0 s / 10, the shear viscosity of our artificial term (α = 0.05, length s = h/2).
voxsph: benchmarks/validate.py's dam_break at 60 Hz. The front is the 99.9% quantile of x (and the 99%), against
Martin & Moyce for T ≤ 3 (simulator.output.analysis). The pysplishsplash import needs the LD_PRELOAD (libGLdispatch).

Writes benchmarks/results/peer-dam-break-cpu.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import validate  # noqa: E402  (benchmarks/validate.py: puts the repository on sys.path, quiets Warp)
from common import ROOT  # noqa: E402

import pysplishsplash as sph  # noqa: E402
import foundation  # noqa: E402
import warp as wp  # noqa: E402

from simulator.output import analysis  # noqa: E402
from simulator.sph.params import SOUND_SPEED_FACTOR  # noqa: E402

TANK, COLUMN, A, END, RATE, G = (0.8, 0.5, 0.1), (0.2, 0.4, 0.1), 0.2, 0.45, 60.0, 9.81
C0 = SOUND_SPEED_FACTOR * math.sqrt(2 * G * COLUMN[1])
CURVES = sorted(validate.CURVES.glob("martin_moyce*.csv"))
WALL_GAP = 2.0  # particle radii between the geometric wall of SPlisHSPlasH's box and our tank wall (scene())
#: WCSPH's step: 0.4 particle diameters per c0 (0.2 h); at our 0.8 h (and at 0.4 h) it throws particles out of the box
WCSPH_CFL = 0.2
UNIT_BOX = Path(sys.prefix) / "bin/data/models/UnitBox.obj"  # pysplishsplash's wheel installs its data there


def sph_version() -> str:
    from importlib.metadata import version
    return f"pysplishsplash {version('pysplishsplash')}"


def scene(spacing: float, method: int, viscosity: float) -> dict:
    """A SPlisHSPlasH scene of our dam break. FluidBlocks put round(L/2r) − 1 particles per axis from start + 2r:
    start −s/2 and end L + s/2 give our lattice (i + ½) s, i < L/s. The volume map's boundary reaches a ramp of one
    support radius h = 4r into the fluid: a lattice touching the geometric wall starts compressed and DFSPH throws it
    off at metres per second, so the box is WALL_GAP = 2r larger each side. Measured at dt = 1e-4 s: at 1.5-1.8r the
    map's interpolation still kicks particles at 9-19 m/s; at 2r only a corner particle moves (1.5 m/s at s = 0.01),
    the wall layer starts 14% under ρ0 and the fluid settles into the gap (≤ 0.5r). The map has cells of h over the
    box and its margin of 8h each side."""
    r, h = spacing / 2, 2 * spacing
    box = [t + 2 * WALL_GAP * r for t in TANK]
    config = {"particleRadius": r, "simulationMethod": method, "gravitation": [0, -G, 0],
              "boundaryHandlingMethod": 2, "cflMethod": 1, "cflFactor": 0.5, "cflMaxTimeStepSize": 0.005,
              "enablePartioExport": False, "enableVTKExport": False,
              "DFSPH": {"minIterations": 2, "maxIterations": 100, "maxError": 0.01, "maxIterationsV": 100,
                        "maxErrorV": 0.1, "enableDivergenceSolver": True}}  # their defaults (errors in %)
    if method == 0:  # WCSPH: our equation of state; its CFL looks at the flow speed only, so a fixed acoustic step
        config.update(cflMethod=0, timeStepSize=acoustic_dt(spacing, WCSPH_CFL),
                      WCSPH={"stiffness": 1000.0 * C0**2, "exponent": 1})
    return {"Configuration": config,
            "Materials": [{"id": "Fluid", "density0": 1000, "viscosityMethod": 1,
                           "Standard viscosity": {"viscosity": viscosity}}],
            "RigidBodies": [{"geometryFile": str(UNIT_BOX), "translation": [t / 2 for t in TANK], "scale": box,
                             "isDynamic": False, "isWall": True, "mapInvert": True, "mapThickness": 0.0,
                             "mapResolution": [math.ceil((b + 16 * h) / h) for b in box]}],
            "FluidBlocks": [{"denseMode": 0, "start": [-spacing / 2] * 3, "end": [c + spacing / 2 for c in COLUMN]}]}


def acoustic_dt(spacing: float, cfl: float) -> float:
    """cfl h / (c0 + √(2gH)), h = 2s, as 60 Hz frames split it (our step: params.time_step_limit, CFL 0.8)."""
    limit = cfl * 2 * spacing / (C0 + math.sqrt(2 * G * COLUMN[1]))
    return (1 / RATE) / math.ceil((1 / RATE) / limit - 1e-9)


def run_splishsplash(directory: Path, name: str, spacing: float, method: int, viscosity: float):
    path = directory / f"{name}_{spacing}.json"
    path.write_text(json.dumps(scene(spacing, method, viscosity), indent=1))
    base = sph.Exec.SimulatorBase()
    base.init(["peer", "--no-gui", "--stopAt", str(END), "--output-dir", str(directory / f"out_{name}_{spacing}"),
               str(path)], name)
    base.initSimulation()
    model, clock = sph.Simulation.getCurrent().getFluidModel(0), sph.TimeManager.getCurrent()
    times, frames, steps, stepping = [], [], [0], [0.0]

    def record():
        times.append(clock.getTime())
        frames.append(np.array([model.getPosition(i) for i in range(model.numActiveParticles())]).reshape(-1, 3))

    def step():
        steps[0] += 1
        if steps[0] == 1:  # the volume map is built in the first step: time the steps after it
            stepping[0] = time.perf_counter()
        if clock.getTime() >= len(times) / RATE - 1e-9:  # first step at or past each frame time: its own time
            record()

    record()
    base.setTimeStepCB(step)
    started = time.perf_counter()
    base.runSimulation()
    done = time.perf_counter()
    base.cleanup()
    x, wall = np.stack(frames), (done - stepping[0]) * steps[0] / (steps[0] - 1)  # all steps, at the later ones' rate
    return np.asarray(times), x, {"particles": x.shape[1], "wall_s": wall, "steps": steps[0],
                                  "ms_per_step": 1e3 * wall / steps[0],
                                  "first_step_with_volume_map_s": stepping[0] - started,
                                  "scene": scene(spacing, method, viscosity)}


def run_voxsph(directory: Path, spacing: float):
    row = validate.dam_break(directory, spacing, "cpu", end=END, **{"output_rate = 100.0": f"output_rate = {RATE}"})
    t, x, _, _ = analysis.read_run(directory / f"dam_{spacing}.h5")
    return t, x, {"particles": row["particles"], "wall_s": row["wall_s"],
                  "steps": round(row["wall_s"] * row["steps_per_s"]), "ms_per_step": 1e3 / row["steps_per_s"],
                  "dt": row["dt"], "sound_speed": row["sound_speed"], "density": row["density"],
                  "max_density_error": row["max_density_error"]}


def fronts(t, x) -> dict:
    """Front errors against both curves, the 99.9% and 99% quantiles of x, with Z at the reference T's."""
    out = {}
    for q in (99.9, 99.0):
        errors = {c.stem: analysis.martin_moyce_error(t, analysis.surge_front(x, quantile=q), A, c) for c in CURVES}
        out[f"q{q:g}"] = {"rms_worse": max(e["rms_relative_error"] for e in errors.values()), "curves": errors}
    out["back_edge_last"] = float(np.percentile(x[-1, :, 0], 0.1))  # where the back wall holds the fluid [m]
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--spacings", default="0.02,0.01")
    parser.add_argument("--runs", default="dfsph,wcsph,dfsph-nu,voxsph")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/peer-dam-break-cpu.json")
    args = parser.parse_args()
    wp.init()
    warnings.simplefilter("ignore")
    rows = []
    report = {"card": "2-core CPU", "host": "2-core CPU", "cpu": platform.processor() or platform.machine(),
              "date": time.strftime("%Y-%m-%d"), "splishsplash": sph_version(), "voxsph": foundation.__version__,
              "warp": wp.__version__, "python": platform.python_version(), "numpy": np.__version__,
              "setup": {"tank": TANK, "column": COLUMN, "end_s": END, "frame_rate_hz": RATE, "a": A,
                        "sound_speed_voxsph_wcsph": C0, "splishsplash_wall_gap_r": WALL_GAP, "wcsph_cfl_h": WCSPH_CFL,
                        "voxsph": "scenes/dam_break.toml at the spacing, end 0.45, output_rate 60 (validate.dam_break)",
                        "front": "99.9% (q99.9) and 99% (q99) quantiles of x", "curves": [c.name for c in CURVES]},
              "rows": rows}
    nu_av = 0.05 * C0 * 0.01 / 10  # α c0 ℓ / (2 (d + 2)), ℓ = our av_h = s, at s = 0.01 (scaled below)
    with tempfile.TemporaryDirectory() as tmp:
        for spacing in (float(s) for s in args.spacings.split(",")):
            for name in args.runs.split(","):
                if name == "voxsph":
                    t, x, info = run_voxsph(Path(tmp), spacing)
                else:
                    nu = nu_av * spacing / 0.01 if name == "dfsph-nu" else 1e-6
                    t, x, info = run_splishsplash(Path(tmp), name, spacing, 0 if name == "wcsph" else 4, nu)
                    info["viscosity_nu"] = nu
                rows.append(dict(solver=name, spacing=spacing, **info, front=fronts(t, x)))
                args.out.write_text(json.dumps(report, indent=1))
                r = rows[-1]
                z = {k[-12:]: [round(v, 3) for v in e["Z_simulated"]] for k, e in r["front"]["q99.9"]["curves"].items()}
                print(f"{name:8s} s={spacing} n={r['particles']} {r['wall_s']:.0f} s ({r['ms_per_step']:.1f} ms/step, "
                      f"{r['steps']} steps): front RMS {r['front']['q99.9']['rms_worse']:.1%} "
                      f"(99%: {r['front']['q99']['rms_worse']:.1%}) Z {z}", flush=True)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
