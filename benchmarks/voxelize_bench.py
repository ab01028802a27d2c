"""Voxelizer speed per stage, accuracy, and trimesh's voxelizer side by side, on one device.

    python benchmarks/voxelize_bench.py --device cuda            # timings (GPU machine)
    python benchmarks/voxelize_bench.py --device cpu --accuracy  # timings + accuracy (needs libigl)

Writes benchmarks/results/voxelize-<device>-<card>.json (or --out) and prints a table.
Times: median of --repeat runs after a warm-up run; the warm-up's extra time is reported as compile time.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

from voxelizer import fileformat, geometry, methods  # noqa: E402
from voxelizer.grid import fit_grid  # noqa: E402

MESHES = {"dragon_50k": ROOT / "scenes/meshes/dragon_50k.obj",
          "armadillo_86k": ROOT / "tests/data/meshes/armadillo_86k.obj"}
DEVICE_STAGES = ("upload", "crossings", "classify", "surface", "combine", "pack", "download")


def time_ours(soup, spec, method, device, repeat):
    runs = []
    for _ in range(repeat + 1):
        start = time.perf_counter()
        result = methods.voxelize_soup(soup, spec, method, device)
        total = time.perf_counter() - start
        encode_start = time.perf_counter()
        data = fileformat.encode_packed(spec, {"method": method}, result.packed)
        runs.append((total, time.perf_counter() - encode_start, result, len(data)))
    steady = runs[1:]
    stages = {k: statistics.median(r[2].times.get(k, 0.0) for r in steady) for k in DEVICE_STAGES}
    return {
        "voxelize_s": statistics.median(r[0] for r in steady),
        "compile_s": max(runs[0][0] - statistics.median(r[0] for r in steady), 0.0),
        "compress_s": statistics.median(r[1] for r in steady),
        "stages_s": stages,
        "raw_bytes": sum(len(v) for v in steady[0][2].packed.values()),
        "file_bytes": steady[0][3],
        "counts": steady[0][2].counts,
    }, steady[0][2]


def trimesh_voxels(vertices, faces, pitch):
    """trimesh's own voxelizer: mesh.voxelized(pitch).fill(). Returns (time [s], trimesh VoxelGrid)."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=False)
    start = time.perf_counter()
    grid = mesh.voxelized(pitch).fill()
    return time.perf_counter() - start, grid


def accuracy(solid, boundary, centres, vertices, faces, voxel_size, samples=1_000_000):
    """Against libigl's winding number at voxel centres; shell gaps from surface samples."""
    import igl
    import trimesh
    from scipy import ndimage

    w = igl.fast_winding_number(vertices, faces.astype(np.int64), centres.reshape(-1, 3)).reshape(solid.shape)
    inside = np.abs(w) > 0.5
    wrong = solid != inside
    far = 0
    if wrong.any():
        sq, _, _ = igl.point_mesh_squared_distance(centres[wrong], vertices, faces.astype(np.int64))
        far = int(np.count_nonzero(np.sqrt(sq) > voxel_size))
    out = {"wrong_voxels": int(wrong.sum()), "wrong_beyond_1_voxel": far,
           "inside_not_solid": int(np.count_nonzero(inside & ~solid)), "reference_inside": int(inside.sum())}
    if boundary is not None:
        origin = centres[0, 0, 0] - 0.5 * voxel_size
        pts, _ = trimesh.sample.sample_surface(trimesh.Trimesh(vertices, faces, process=False), samples, seed=0)
        idx = np.clip(np.floor((pts - origin) / voxel_size).astype(int), 0, np.array(solid.shape) - 1)
        out["surface_samples_missed"] = int(np.count_nonzero(~boundary[idx[:, 0], idx[:, 1], idx[:, 2]]))
        labels, _ = ndimage.label(~boundary, structure=np.ones((3, 3, 3), bool))
        edge = np.zeros(solid.shape, bool)
        edge[[0, -1]] = edge[:, [0, -1]] = edge[:, :, [0, -1]] = True
        outer = np.unique(labels[edge & ~boundary])
        reached = np.isin(labels, outer[outer > 0])
        out["flood_fill_reached_inside"] = int(np.count_nonzero(reached & inside))
    return out


def card_name(device) -> str:
    dev = wp.get_device(device)
    return dev.name if dev.is_cuda else (platform.processor() or platform.machine()) + f" ({_cores()} cores)"


def _cores() -> int:
    import os

    return len(os.sched_getaffinity(0))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None)
    parser.add_argument("--resolutions", default="128,256,512")
    parser.add_argument("--meshes", default=",".join(MESHES))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--accuracy", action="store_true", help="also measure accuracy (libigl), up to --accuracy-max")
    parser.add_argument("--accuracy-max", type=int, default=256)
    parser.add_argument("--trimesh-max", type=int, default=512, help="largest resolution to run trimesh at")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    wp.init()
    device = wp.get_device(args.device).alias
    rows = []
    for name in args.meshes.split(","):
        start = time.perf_counter()
        loaded = geometry.load_parts([geometry.Part(MESHES[name])])
        soup = geometry.build_soup(loaded)
        prep = time.perf_counter() - start
        for res in (int(r) for r in args.resolutions.split(",")):
            spec = fit_grid(*soup.bounds, resolution=res)
            for method in methods.METHODS:
                row = {"mesh": name, "resolution": res, "shape": list(spec.shape), "method": method,
                       "voxel_size": spec.voxel_size, "read_repair_s": prep}
                timing, result = time_ours(soup, spec, method, device, args.repeat)
                row.update(timing)
                if args.accuracy and res <= args.accuracy_max:
                    planes = result.planes()
                    solid = planes["boundary"] | planes["interior"]
                    row["accuracy"] = accuracy(solid, planes["boundary"], spec.centres(), soup.vertices, soup.faces,
                                               spec.voxel_size)
                rows.append(row)
                print(_line(row), flush=True)
            if res <= args.trimesh_max:
                elapsed, tgrid = trimesh_voxels(soup.vertices, soup.faces, spec.voxel_size)
                row = {"mesh": name, "resolution": res, "method": "trimesh voxelized(pitch).fill()",
                       "voxel_size": spec.voxel_size, "voxelize_s": elapsed, "shape": list(tgrid.shape)}
                if args.accuracy and res <= args.accuracy_max:
                    dense = np.asarray(tgrid.matrix, bool)
                    idx = np.indices(dense.shape).reshape(3, -1).T
                    points = tgrid.indices_to_points(idx).reshape(dense.shape + (3,))
                    row["accuracy"] = accuracy(dense, None, points, soup.vertices, soup.faces, spec.voxel_size)
                ours = next(r for r in rows if r["mesh"] == name and r["resolution"] == res
                            and r["method"] == "conservative")
                row["time_ratio_trimesh_over_ours"] = elapsed / ours["voxelize_s"]
                rows.append(row)
                print(_line(row), flush=True)
    report = {"device": device, "card": card_name(device), "host": platform.node(), "warp": wp.__version__,
              "python": platform.python_version(), "date": time.strftime("%Y-%m-%d"), "rows": rows}
    out = args.out or ROOT / "benchmarks/results" / f"voxelize-{device.split(':')[0]}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1))
    print(f"wrote {out}  ({report['card']})")


def _line(row) -> str:
    acc = row.get("accuracy", {})
    parts = [f"{row['mesh']:>14} {row['resolution']:>4} {row['method'][:12]:>12}",
             f"{row['voxelize_s'] * 1e3:9.1f} ms"]
    if "compile_s" in row:
        parts.append(f"compile {row['compile_s']:.2f} s, compress {row['compress_s'] * 1e3:.1f} ms, "
                     f"{row['raw_bytes']:,} -> {row['file_bytes']:,} B")
    if acc:
        parts.append(f"wrong {acc['wrong_voxels']} (>1 voxel {acc['wrong_beyond_1_voxel']}), "
                     f"holes {acc['inside_not_solid']}, missed {acc.get('surface_samples_missed', '-')}, "
                     f"leaks {acc.get('flood_fill_reached_inside', '-')}")
    if "time_ratio_trimesh_over_ours" in row:
        parts.append(f"trimesh/ours {row['time_ratio_trimesh_over_ours']:.1f}x")
    return " | ".join(parts)


if __name__ == "__main__":
    main()
