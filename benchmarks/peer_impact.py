"""Issue 15's pour targets on a peer with a solved pressure: SPlisHSPlasH's DFSPH (incompressible: density and
divergence solved each step, Bender & Koschier 2015) against voxsph on the same dropped-block scenes, scored the
same way (analysis.spray_scores' definitions: the fastest particle over the free-fall speed from the highest
start to the lowest point reached, frames at the scene's rate; particles risen over a spacing above the highest
start). Question: is a flat block's impact jet (voxsph 1.7-1.8× free fall, benchmarks/README.md "The jet is the
fluid's compressibility") a weakly compressible scheme's, or does an incompressible code make it too?

    /tmp/sphv/bin/pip install pysplishsplash==2.19.0 && /tmp/sphv/bin/pip install -e .   # both in one environment
    LD_PRELOAD=/lib/x86_64-linux-gnu/libGLdispatch.so.0 /tmp/sphv/bin/python benchmarks/peer_impact.py
    ... peer_impact.py --scenes benchmarks/scenes/glass_pour.toml --spacings 0.005,0.0025 --runs dfsph

The peer's scene is built from ours: the domain as a box wall (an inverted unit box, as peer_dam_break.py), each
[[object]] as a static rigid body from the same mesh with the same scale, rotation and translation, each [[fluid]]
block on the lattice (i + ½) s from its lower corner (FluidBlocks), particleRadius s/2 (support 4r = 2s, our h),
water's ν = 1e-6 m²/s, no wall friction (their walls slip), DFSPH at their defaults. Volume maps: the box's in
cells of h, an object's in cells of s/2 so that a 4 mm wall has cells inside it. Writes benchmarks/results/peer-impact-cpu.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import tempfile
import time
import tomllib
import warnings
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import pysplishsplash as sph  # noqa: E402
import warp as wp  # noqa: E402

from simulator.config import load_scene  # noqa: E402
from simulator.output import analysis  # noqa: E402
from simulator.pipeline.run import run_scene  # noqa: E402

G = 9.81
MAP_CELLS_PER_SPACING = 2
UNIT_BOX = Path(sys.prefix) / "bin/data/models/UnitBox.obj"  # pysplishsplash's wheel installs its data there
SCENES = ["benchmarks/scenes/tuning/floor_drop.toml", "benchmarks/scenes/tuning/cup_pour.toml",
          "benchmarks/scenes/glass_pour.toml"]


def rigid_body(obj: dict, base: Path, spacing: float) -> dict:
    """One [[object]] as SPlisHSPlasH's static body: scale, then rotation (x, y, z, as ours), then translation."""
    scale = obj.get("scale", 1.0)
    scale = [scale] * 3 if isinstance(scale, (int, float)) else list(scale)
    body = {"geometryFile": str((base / obj["mesh"]).resolve()), "translation": obj.get("translate", [0, 0, 0]),
            "scale": scale, "isDynamic": False, "isWall": False, "mapInvert": False, "mapThickness": 0.0}
    angles = obj.get("rotate_deg", [0, 0, 0])
    if any(angles):
        nonzero = [a for a in range(3) if angles[a]]
        if len(nonzero) > 1:
            raise SystemExit(f"{obj['mesh']}: one rotation axis only in this peer scene (got {angles})")
        axis = [0.0, 0.0, 0.0]
        axis[nonzero[0]] = 1.0
        body.update(rotationAxis=axis, rotationAngle=math.radians(angles[nonzero[0]]))
    return body


def peer_scene(scene_path: Path, spacing: float) -> tuple[dict, float, float]:
    """The SPlisHSPlasH scene of one of ours, its end time and frame rate."""
    text = tomllib.loads(scene_path.read_text())
    r = spacing / 2
    lo, hi = (np.array(text["scene"]["domain"][k], dtype=float) for k in ("min", "max"))
    bodies = [{"geometryFile": str(UNIT_BOX), "translation": ((lo + hi) / 2).tolist(), "scale": (hi - lo).tolist(),
               "isDynamic": False, "isWall": True, "mapInvert": True, "mapThickness": 0.0}]
    bodies += [rigid_body(o, scene_path.parent, spacing) for o in text.get("object", [])]
    # the box's map in cells of h over it and a margin of 8 h (peer_dam_break.py's); an object's in cells of about
    # s/2 (MAP_CELLS_PER_SPACING) over the domain's size, an upper bound of its own box, so that thin walls have
    # cells inside them (the map's build is most of a small run's time)
    bodies[0]["mapResolution"] = [math.ceil((b + 16 * 2 * spacing) / (2 * spacing)) for b in (hi - lo)]
    for body in bodies[1:]:
        body["mapResolution"] = [math.ceil(b * MAP_CELLS_PER_SPACING / spacing) for b in (hi - lo)]
    blocks = [{"denseMode": 0, "start": [c - spacing / 2 for c in f["min"]], "end": [c + spacing / 2 for c in f["max"]]}
              for f in text["fluid"]]
    config = {"particleRadius": r, "simulationMethod": 4, "gravitation": [0, -G, 0], "boundaryHandlingMethod": 2,
              "cflMethod": 1, "cflFactor": 0.5, "cflMaxTimeStepSize": 0.005, "enablePartioExport": False,
              "enableVTKExport": False,
              "DFSPH": {"minIterations": 2, "maxIterations": 100, "maxError": 0.01, "maxIterationsV": 100,
                        "maxErrorV": 0.1, "enableDivergenceSolver": True}}  # their defaults (errors in %)
    scene = {"Configuration": config, "Materials": [{"id": "Fluid", "density0": 1000, "viscosityMethod": 1,
                                                     "Standard viscosity": {"viscosity": 1e-6}}],
             "RigidBodies": bodies, "FluidBlocks": blocks}
    return scene, float(text["time"]["end"]), float(text["time"]["output_rate"])


def scores(x: np.ndarray, v: np.ndarray, spacing: float) -> dict:
    """spray_scores' definitions on frames held in memory (a start from rest), and the same over shares of the
    water: the largest 99th and 99.9th percentile of the speed over the frames, and the share risen."""
    top, low = float(x[0][:, 1].max()), float(x[:, :, 1].min())
    free_fall = math.sqrt(2 * G * (top - low))
    speed = np.linalg.norm(v, axis=2)
    risen = analysis.risen(x, spacing, 1, top)
    depth = top - low + spacing  # runup.py's H: the lattice's top layer is half a spacing below the water's top
    return {"highest_over_H": float((x[:, :, 1].max() - low) / depth), "particles": int(x.shape[1]), "max_speed": float(speed.max()), "free_fall_speed": free_fall,
            "speed_over_free_fall": float(speed.max() / free_fall), "risen": risen,
            "risen_share": risen / x.shape[1],
            "p99_speed_over_free_fall": float(np.percentile(speed, 99, axis=1).max() / free_fall),
            "p99.9_speed_over_free_fall": float(np.percentile(speed, 99.9, axis=1).max() / free_fall)}


def their_scene(path: Path) -> tuple[dict, float]:
    """One of SPlisHSPlasH's own scenes as shipped (its model paths made absolute), and its spacing 2r."""
    scene = json.loads(path.read_text())
    for body in scene.get("RigidBodies", []):
        body["geometryFile"] = str((path.parent / body["geometryFile"]).resolve())
    return scene, 2 * scene["Configuration"]["particleRadius"]


def run_dfsph(directory: Path, scene_path: Path, spacing: float, end: float | None = None,
              rate: float | None = None) -> dict:
    """DFSPH on our scene at `spacing`, or on one of SPlisHSPlasH's own (a .json) with its settings to `end`."""
    if scene_path.suffix == ".json":
        scene, spacing = their_scene(scene_path)
    else:
        scene, end, rate = peer_scene(scene_path, spacing)
    path = directory / f"{scene_path.stem}_{spacing}.json"
    path.write_text(json.dumps(scene, indent=1))
    base = sph.Exec.SimulatorBase()
    base.init(["peer", "--no-gui", "--stopAt", str(end), "--output-dir", str(directory / f"out_{path.stem}"),
               str(path)], path.stem)
    base.initSimulation()
    model, clock = sph.Simulation.getCurrent().getFluidModel(0), sph.TimeManager.getCurrent()
    xs, vs, fastest, steps = [], [], [0.0], [0]

    def state():
        n = model.numActiveParticles()
        return (np.array([model.getPosition(i) for i in range(n)]).reshape(-1, 3),
                np.array([model.getVelocity(i) for i in range(n)]).reshape(-1, 3))

    def step():
        steps[0] += 1
        x, v = state() if clock.getTime() >= len(xs) / rate - 1e-9 else (None, None)
        if x is not None:  # the first step at or past each frame time
            xs.append(x)
            vs.append(v)
        else:
            v = np.array([model.getVelocity(i) for i in range(model.numActiveParticles())]).reshape(-1, 3)
        fastest[0] = max(fastest[0], float(np.linalg.norm(v, axis=1).max()))

    x, v = state()
    xs.append(x)
    vs.append(v)
    base.setTimeStepCB(step)
    started = time.perf_counter()
    base.runSimulation()
    wall = time.perf_counter() - started
    base.cleanup()
    row = scores(np.stack(xs), np.stack(vs), spacing)
    return dict(row, spacing=spacing, max_speed_any_step=fastest[0],
                any_step_over_free_fall=fastest[0] / row["free_fall_speed"], wall_s=wall, steps=steps[0])


def run_voxsph(directory: Path, scene_path: Path, spacing: float) -> dict:
    output = directory / f"{scene_path.stem}_{spacing}.h5"
    summary = run_scene(load_scene(scene_path, {"scene.particle_spacing": spacing}), output=output, device="cpu",
                        cache_directory=directory / "cache")
    frames = analysis.read_frames(output)
    row = scores(frames["x"], frames["v"], spacing)
    check = analysis.spray_scores(output)  # the tool's own scoring of the same file must agree
    assert abs(check["speed_over_free_fall"] - row["speed_over_free_fall"]) < 1e-4 and check["risen"] == row["risen"]
    return dict(row, spacing=spacing, wall_s=summary["wall_s"], energy_gain=check["energy_gain"])


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", default=",".join(SCENES))
    parser.add_argument("--spacings", default="0.005")
    parser.add_argument("--runs", default="dfsph,voxsph")
    parser.add_argument("--their-scene", type=Path, default=None,
                        help="run one of SPlisHSPlasH's own scenes as shipped (DFSPH only), e.g. "
                             "$VENV/bin/data/Scenes/DamBreakModelDragons.json, to --end at --rate frames/s")
    parser.add_argument("--end", type=float, default=1.2)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/peer-impact-cpu.json")
    args = parser.parse_args()
    wp.init()
    warnings.simplefilter("ignore")
    from importlib.metadata import version
    rows = []
    report = {"host": "2-core CPU", "cpu": platform.processor() or platform.machine(), "date": time.strftime("%Y-%m-%d"),
              "splishsplash": f"pysplishsplash {version('pysplishsplash')}", "warp": wp.__version__, "rows": rows}
    with tempfile.TemporaryDirectory() as tmp:
        if args.their_scene:
            row = dict(run_dfsph(Path(tmp), args.their_scene, 0.0, args.end, args.rate), solver="dfsph",
                       scene=args.their_scene.name, end=args.end)
            rows.append(row)
            args.out.write_text(json.dumps(report, indent=1) + "\n")
            print(f"{row['scene']}: n={row['particles']:,} {row['wall_s']:.0f} s: fastest {row['speed_over_free_fall']:.2f} "
                  f"× free fall, risen {row['risen']}, highest {row['highest_over_H']:.2f} H")
            return
        for scene in (Path(s) for s in args.scenes.split(",")):
            for spacing in (float(s) for s in args.spacings.split(",")):
                for name in args.runs.split(","):
                    run = run_dfsph if name == "dfsph" else run_voxsph
                    row = dict(run(Path(tmp), scene, spacing), solver=name, scene=scene.stem)
                    rows.append(row)
                    args.out.write_text(json.dumps(report, indent=1) + "\n")
                    print(f"{scene.stem:<12} {name:<7} s={spacing} n={row['particles']:>6,} {row['wall_s']:6.0f} s: "
                          f"max {row['max_speed']:.2f} m/s = {row['speed_over_free_fall']:.2f} × free fall "
                          f"({row['free_fall_speed']:.2f}), risen {row['risen']}; 99.9th / 99th percentile "
                          f"{row['p99.9_speed_over_free_fall']:.2f} / {row['p99_speed_over_free_fall']:.2f} ×"
                          + (f"; any step {row['any_step_over_free_fall']:.2f} ×" if "any_step_over_free_fall" in row
                             else ""), flush=True)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
