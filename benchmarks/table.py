"""Markdown tables from the voxelize benchmark JSON files: python benchmarks/table.py results/*.json"""

import json
import sys


def rows(path):
    report = json.load(open(path))
    by_key = {}
    for r in report["rows"]:
        by_key[(r["mesh"], r["resolution"], r["method"])] = r
    print(f"\n{report['card']} ({report['device']}), Warp {report['warp']}, {report['date']}\n")
    print("| mesh | res | grid | ours ms (conservative) | paper ms | trimesh ms | trimesh / ours | compile s | "
          "compress ms | packed → file bytes | wrong >1 voxel (ours / paper / trimesh) | shell gaps ours / paper | leaks ours / paper |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for (mesh, res, method), r in by_key.items():
        if method != "conservative":
            continue
        paper = by_key.get((mesh, res, "paper"), {})
        tm = by_key.get((mesh, res, "trimesh voxelized(pitch).fill()"), {})
        acc = [x.get("accuracy", {}) for x in (r, paper, tm)]
        wrong = " / ".join(str(a.get("wrong_beyond_1_voxel", "–")) for a in acc)
        gaps = " / ".join(str(a.get("surface_samples_missed", "–")) for a in acc[:2])
        leaks = " / ".join(str(a.get("flood_fill_reached_inside", "–")) for a in acc[:2])
        tms = f"{tm['voxelize_s'] * 1e3:.0f}" if tm else "–"
        ratio = f"{tm['time_ratio_trimesh_over_ours']:.0f}×" if tm else "–"
        print(f"| {mesh} | {res} | {'×'.join(map(str, r['shape']))} | {r['voxelize_s'] * 1e3:.1f} | "
              f"{paper.get('voxelize_s', 0) * 1e3:.1f} | {tms} | {ratio} | {r['compile_s']:.2f} | "
              f"{r['compress_s'] * 1e3:.1f} | {r['raw_bytes']:,} → {r['file_bytes']:,} | {wrong} | {gaps} | {leaks} |")


for p in sys.argv[1:]:
    rows(p)
