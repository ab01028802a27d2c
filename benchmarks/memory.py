"""Issue 17's memory: the bytes a particle the solver holds (`Solver.device_bytes`, counted from its arrays, which
are the same on the CPU as on a GPU), by part, for dragon_box and the dam break scaled (their spacing divided by
the size's cube root), with the dense cell table and the two-level one (neighbors.TWO_LEVEL). Set-up only: no step.

    python benchmarks/memory.py                       # about 65,536 and 1M particles in each scene
    python benchmarks/memory.py --sizes 65536 --scenes dam_break

Writes benchmarks/results/memory-cpu.json and prints a table.
"""

from __future__ import annotations

import argparse
import gc
import json
import tempfile
from pathlib import Path

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

from simulator.config import load_scene  # noqa: E402
from simulator.pipeline.run import prepare  # noqa: E402
from simulator.sph import neighbors  # noqa: E402

PARTS = ("particles", "neighbours", "wall_samples", "gradient", "voxels", "total")


#: each scene's particles as shipped, at its spacing 0.01
BASE_COUNT = {"dragon_box": 65_536, "dam_break": 8_000}


def scaled(name: str, particles: float):
    """scenes/<name>.toml with about `particles` particles: its spacing 0.01 divided by the factor's cube root."""
    spacing = 0.01 / (particles / BASE_COUNT[name]) ** (1.0 / 3.0)
    return load_scene(ROOT / "scenes" / f"{name}.toml", overrides={"scene.particle_spacing": spacing})


def held_per_particle(scene, cache: Path, two_level: bool) -> dict:
    neighbors.TWO_LEVEL = two_level
    setup = prepare(scene, device="cpu", cache_directory=cache)
    solver = setup.solver
    held = solver.device_bytes()
    row = {"count": solver.n, "wall_sample_count": solver.model.wall.count, "two_level": two_level,
           **{part: held[part] / solver.n for part in PARTS}}
    del setup, solver
    gc.collect()
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="65536,1000000", help="about how many particles each scene holds")
    parser.add_argument("--scenes", default="dragon_box,dam_break", help=f"of {', '.join(BASE_COUNT)}")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/memory-cpu.json")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenes.split(","):
            for size in (float(s) for s in args.sizes.split(",")):
                for two_level in (False, True):
                    rows.append({"scene": name, "factor": size / BASE_COUNT[name],
                                 **held_per_particle(scaled(name, size), Path(tmp) / "cache", two_level)})
                    r = rows[-1]
                    print(f"{name:10s} {r['count']:>9,d} {'two-level' if two_level else 'dense':9s} "
                          f"samples {r['wall_sample_count']:>8,d} "
                          + " ".join(f"{part} {r[part]:6.1f}" for part in PARTS), flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"unit": "bytes a particle", "rows": rows}, indent=1))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
