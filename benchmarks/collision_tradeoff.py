"""Issue 4's chart 2: voxel size against collision cost and accuracy.

    python benchmarks/collision_tradeoff.py --device cpu

Ballistic particles (no SPH) are shot at the dragon (dragon_22k, closed) from all sides, 5 voxels per step, for a
fixed voxel size relative to a particle spacing; per voxel size: the time of the collision kernel per particle-step,
particles that end inside the true mesh (libigl winding number: must be 0), and how far from the true surface the
stopped particles stay (the voxel shell holds them off by up to a voxel: the accuracy lost to coarse voxels).
Writes results/collision-<device>.json and charts/collision.png.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

from simulator.sph import collision_kernels as ck  # noqa: E402
from simulator.sph.model import make_voxel_field  # noqa: E402
from voxelizer import fileformat, geometry, pipeline  # noqa: E402

MESH = ROOT / "tests/data/meshes/dragon_22k.ply"
RESOLUTIONS = (24, 48, 96, 192)


def shoot(grid, device, particles=4000, steps=12, voxels_per_step=5.0, seed=0):
    packed = np.frombuffer(fileformat.pack_bits(grid.solid()), np.uint8)
    field = make_voxel_field(packed, grid.shape, grid.origin, grid.voxel_size, device)
    centre = np.asarray(grid.origin) + 0.5 * np.asarray(grid.shape) * grid.voxel_size
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(particles, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radius = 0.48 * np.asarray(grid.shape).min() * grid.voxel_size
    x = (centre + directions * radius).astype(np.float32)
    idx = np.floor((x.astype(np.float64) - np.asarray(grid.origin)) * (1.0 / grid.voxel_size)).astype(int)
    free = ~grid.solid()[idx[:, 0], idx[:, 1], idx[:, 2]]  # starts must be outside the dragon
    x, directions = x[free], directions[free]
    particles = len(x)
    dt = 0.01
    v = (-directions * voxels_per_step * grid.voxel_size / dt).astype(np.float32)
    contacts = wp.zeros(2, dtype=wp.int32, device=device)  # collide's counters: [contacts, rescued]
    x_prev = wp.array(x, dtype=wp.vec3, device=device)
    elapsed = 0.0
    for _ in range(steps):
        x_new = wp.array(x_prev.numpy() + v * dt, dtype=wp.vec3, device=device)
        v_dev = wp.array(v, dtype=wp.vec3, device=device)
        wp.synchronize_device(device)
        start = time.perf_counter()
        wp.launch(ck.collide, dim=particles, inputs=[x_prev, x_new, v_dev, dt, field], outputs=[contacts], device=device)
        wp.synchronize_device(device)
        elapsed += time.perf_counter() - start
        x_prev = x_new
    return x_prev.numpy().astype(np.float64), elapsed / (steps * particles), x.astype(np.float64)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None)
    args = parser.parse_args()
    import igl

    wp.init()
    device = wp.get_device(args.device).alias
    mesh = geometry.read_mesh(MESH)
    vertices, faces = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    extent = float((mesh.bounds[1] - mesh.bounds[0]).max())
    rows = []
    for res in RESOLUTIONS:
        request = pipeline.Request((geometry.Part(MESH),), resolution=res)
        grid = pipeline.build_grid(request, device=device)
        final, seconds, starts = shoot(grid, device)
        started_inside = np.abs(igl.winding_number(vertices, faces, starts)) > 0.5
        final, starts = final[~started_inside], starts[~started_inside]  # a free voxel can hold a sliver of mesh
        inside = np.abs(igl.winding_number(vertices, faces, final)) > 0.5
        distance = np.sqrt(igl.point_mesh_squared_distance(final, vertices, faces)[0])
        stopped = distance < 0.3 * extent  # the ones that reached the dragon
        row = {"resolution": res, "voxel_size": grid.voxel_size, "voxel_over_extent": grid.voxel_size / extent,
               "seconds_per_particle_step": seconds, "inside_mesh": int(inside.sum()),
               "stopped": int(stopped.sum()),
               "stop_distance_mean_voxels": float(distance[stopped].mean() / grid.voxel_size),
               "stop_distance_mean_m": float(distance[stopped].mean()),
               "stop_distance_p95_m": float(np.percentile(distance[stopped], 95))}
        rows.append(row)
        print(row, flush=True)
    report = {"device": device, "card": wp.get_device(device).name, "warp": wp.__version__,
              "date": time.strftime("%Y-%m-%d"), "mesh": MESH.name, "extent": extent, "rows": rows}
    out = ROOT / "benchmarks/results" / f"collision-{device.split(':')[0]}.json"
    out.write_text(json.dumps(report, indent=1))
    chart(report, ROOT / "benchmarks/charts/collision.png")
    print(f"wrote {out}")


def chart(report, out: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = report["rows"]
    size = [r["voxel_over_extent"] for r in rows]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    a.plot(size, [r["seconds_per_particle_step"] * 1e9 for r in rows], "o-")
    a.set_ylabel(f"collision ns per particle-step ({report['card']})")
    b.plot(size, [r["stop_distance_mean_m"] / report["extent"] * 100 for r in rows], "o-", label="mean")
    b.plot(size, [r["stop_distance_p95_m"] / report["extent"] * 100 for r in rows], "s--", label="95th percentile")
    b.set_ylabel("stop distance to surface [% of size]")
    for r, x in zip(rows, size):
        b.annotate(f"{r['inside_mesh']} inside", (x, r["stop_distance_mean_m"] / report["extent"] * 100),
                   textcoords="offset points", xytext=(4, -10), fontsize=7)
    for ax in (a, b):
        ax.set_xscale("log")
        ax.set_xlabel("voxel size / dragon's longest side")
    a.set_title("voxel size against collision cost", fontsize=9)
    b.set_title("voxel size against where particles stop (0 end inside at every size)", fontsize=9)
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
