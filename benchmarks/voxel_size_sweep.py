"""Issue 4: the voxel size of a scene against cost and accuracy, with the scene-derived default (one voxel per
particle spacing) marked.

    python benchmarks/voxel_size_sweep.py run --device cuda --positions positions.npz   # on a GPU (no libigl needed)
    python benchmarks/voxel_size_sweep.py score --positions positions.npz               # here: libigl, JSON, chart
    python benchmarks/voxel_size_sweep.py run --device cpu --scenes dragons_dam_break --end 0.5   # the 2-core CPU

`run`: each scene (dragon_box, dragons_dam_break) with voxel_size = ratio × particle_spacing, ratio 4 … 1/4: voxel
file time, steps/s, and the particle positions at two times (saved to --positions). `score`: against the true
meshes (libigl): particles inside them (0 expected: the voxel shell is conservative) and the stand-off, the mean
distance from the true surface of the fluid particles within 3 spacings of it: coarse voxels hold the fluid off by
up to a voxel; below about a spacing the boundary pressure, not the voxels, sets the gap. Writes
results/voxel-size-<device>.json and charts/voxel_size.png.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

SCENES = {"dragon_box": 1.0, "dragons_dam_break": 2.0}  # scene: simulated seconds
RATIOS = (4.0, 2.0, 1.0, 0.5, 0.25)
RESULTS = ROOT / "benchmarks/results"


def scene_variant(directory: Path, name: str, ratio: float, end: float) -> Path:
    from simulator.config import load_scene

    base = load_scene(ROOT / "scenes" / f"{name}.toml")
    text = base.text.replace('mesh = "meshes/', f'mesh = "{ROOT}/scenes/meshes/')
    text = text.replace("[scene]\n", f"[scene]\nvoxel_size = {ratio * base.particle_spacing!r}\n", 1)
    text = text.replace(f"end = {base.time['end']}", f"end = {end}")
    path = directory / f"{name}_{ratio:g}.toml"
    path.write_text(text)
    return path


def run(args):
    import h5py
    import warp as wp

    from simulator.pipeline.run import run_scene
    from simulator.config import load_scene

    wp.init()
    device = wp.get_device(args.device).alias
    warnings.simplefilter("ignore")
    rows, saved = [], {}
    report = {"device": device, "card": wp.get_device(device).name, "warp": wp.__version__,
              "date": time.strftime("%Y-%m-%d"), "default_ratio": 1.0, "rows": rows}
    out = args.out or RESULTS / f"voxel-size-{device.split(':')[0]}.json"

    def save():  # after every case: a run cut short keeps what it measured
        np.savez_compressed(args.positions, **saved)
        out.write_text(json.dumps(report, indent=1))

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run_scene(scene_variant(tmp, "dam_break", 1.0, 0.01), output=tmp / "warm.h5", device=device,
                  cache_directory=tmp / "warm")  # compiles the kernels outside the timings
        for name in args.scenes.split(","):
            end = args.end or SCENES[name]
            for ratio in (float(r) for r in args.ratios.split(",")):
                scene = scene_variant(tmp, name, ratio, end)
                start = time.perf_counter()
                s = run_scene(scene, output=tmp / f"{name}_{ratio:g}.h5", device=device, cache_directory=tmp / "cache")
                total = time.perf_counter() - start
                with h5py.File(tmp / f"{name}_{ratio:g}.h5", "r") as f:
                    t = f["particles/fluid/position/time"][:]
                    picks = [int(np.argmin(np.abs(t - end * q))) for q in (0.5, 1.0)]
                    for q, i in zip(("mid", "end"), picks):
                        saved[f"{name}_{ratio:g}_{q}"] = f["particles/fluid/position/value"][i]
                    times = t[picks]
                row = {"scene": name, "ratio": ratio, "voxel_size": ratio * load_scene(scene).particle_spacing,
                       "particles": s["particles"], "steps": s["steps"], "steps_per_s": s["steps_per_s"],
                       "ms_per_step": 1e3 / s["steps_per_s"], "simulate_wall_s": s["wall_s"],
                       "voxelize_and_setup_s": total - s["wall_s"], "max_density_error": s["max_density_error"],
                       "inside_solid_voxels": s["inside_solid"], "rescued": s["rescued"], "removed": s["removed_particles"],
                       "frame_times": times.tolist()}
                rows.append(row)
                save()
                print(f"{name} voxel {ratio:g}× spacing: {row['ms_per_step']:.3f} ms/step, setup "
                      f"{row['voxelize_and_setup_s']:.2f} s, density error {row['max_density_error']:.1%}", flush=True)
    print(f"wrote {out} and {args.positions}")


def true_meshes(name: str):
    """(vertices, faces) of each object of the scene, placed as the scene places it."""
    from voxelizer import geometry
    from simulator.config import load_scene

    meshes = []
    for obj in load_scene(ROOT / "scenes" / f"{name}.toml").objects:
        mesh = geometry.read_mesh(obj.mesh)
        mesh.apply_transform(np.asarray(obj.transform, dtype=np.float64))
        meshes.append((np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)))
    return meshes


def score(args):
    import igl

    path = args.out or max(RESULTS.glob("voxel-size-*.json"), key=lambda p: p.stat().st_mtime)
    report = json.loads(path.read_text())
    positions = np.load(args.positions)
    for name in dict.fromkeys(r["scene"] for r in report["rows"]):
        meshes = true_meshes(name)
        for row in (r for r in report["rows"] if r["scene"] == name):
            spacing = row["voxel_size"] / row["ratio"]
            for q in ("mid", "end"):
                x = positions[f"{name}_{row['ratio']:g}_{q}"].astype(np.float64)
                inside = np.zeros(len(x), bool)
                distance = np.full(len(x), np.inf)
                for v, f in meshes:
                    inside |= np.abs(igl.winding_number(v, f, x)) > 0.5
                    distance = np.minimum(distance, np.sqrt(igl.point_mesh_squared_distance(x, v, f)[0]))
                near = ~inside & (distance < 3 * spacing)
                row[f"inside_mesh_{q}"] = int(inside.sum())
                row[f"near_surface_{q}"] = int(near.sum())
                row[f"standoff_{q}_m"] = float(distance[near].mean()) if near.any() else None
            gaps = [f"{row[f'standoff_{q}_m'] / spacing:.2f}" if row[f"near_surface_{q}"] else "-" for q in ("mid", "end")]
            print(f"{name} {row['ratio']:g}×: inside {row['inside_mesh_mid']}/{row['inside_mesh_end']}, stand-off "
                  f"{' / '.join(gaps)} spacings, {row['ms_per_step']:.3f} ms/step", flush=True)
    path.write_text(json.dumps(report, indent=1))
    chart(report, args.chart)
    print(f"updated {path}, wrote {args.chart}")


def chart(report, out: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from plot_tradeoffs import pareto

    names = list(dict.fromkeys(r["scene"] for r in report["rows"]))
    fig, axes = plt.subplots(1, len(names), figsize=(max(6.5, 5 * len(names)), 4), squeeze=False)
    for ax, name in zip(axes[0], names):
        # rows whose fluid never came within 3 spacings of the mesh have no stand-off to chart
        rows = [r for r in report["rows"] if r["scene"] == name and r.get("standoff_end_m") is not None]
        if not rows:
            continue
        spacing = rows[0]["voxel_size"] / rows[0]["ratio"]
        cost = [r["ms_per_step"] + 1e3 * r["voxelize_and_setup_s"] / r["steps"] for r in rows]
        error = [r["standoff_end_m"] / spacing for r in rows]
        ax.plot(cost, error, "o", color="tab:blue")
        for r, x, y in zip(rows, cost, error):
            ax.annotate(f"voxel {r['ratio']:g} s ({r['inside_mesh_end']} in mesh)", (x, y),
                        textcoords="offset points", xytext=(4, 4), fontsize=7)
        front = pareto(list(zip(cost, error)))
        ax.plot([cost[i] for i in front], [error[i] for i in front], "-", color="tab:orange", label="Pareto front")
        default = [i for i, r in enumerate(rows) if r["ratio"] == report["default_ratio"]]
        ax.plot(cost[default[0]], error[default[0]], "*", ms=16, color="tab:red", label="default: voxel = spacing s")
        ax.set_title(f"{name}, {rows[0]['particles']:,} particles, {rows[0]['frame_times'][-1]:g} s",
                     fontsize=9)
        ax.set_xlabel(f"ms per step incl. voxel file and setup ({report['card']})")
        ax.set_ylabel("stand-off from the true surface [spacings]")
        ax.legend(fontsize=8)
    fig.suptitle("voxel size against cost and how close the fluid gets to the true surface", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("what", choices=("run", "score"))
    parser.add_argument("--device", default=None)
    parser.add_argument("--positions", type=Path, default=Path("voxel-size-positions.npz"))
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--chart", type=Path, default=ROOT / "benchmarks/charts/voxel_size.png", help="score: the PNG")
    parser.add_argument("--scenes", default=",".join(SCENES), help="run: which scenes, comma-separated")
    parser.add_argument("--end", type=float, default=None, help="run: simulated seconds (default: per scene)")
    parser.add_argument("--ratios", default=",".join(f"{r:g}" for r in RATIOS), help="run: voxel size / spacing")
    args = parser.parse_args()
    (run if args.what == "run" else score)(args)


if __name__ == "__main__":
    main()
