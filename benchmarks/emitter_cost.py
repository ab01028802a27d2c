"""Issue 19's cost target: a step of an emitting run at ~1M live particles against the same run without the
emitter (dragon_box scaled, as simulate_bench.py), on the GPU. The emitting run has a 0.1 m square nozzle above
the block, open through the timed steps, so its steps run in chunks between layers without CUDA graphs, plus the
layers' uploads and re-sorts; a floor sink in the emitting run is timed as well (its once-a-frame compaction), and
the same nozzle as an inlet (kind = "inlet": its buffer zone's launch each step).
Each variant is warmed up, then timed twice in alternating order over whole frames.

    python benchmarks/emitter_cost.py --device cuda

Prints a table; writes benchmarks/results/emitter-cost-<device>.json.
"""

from __future__ import annotations

import json
import platform
import tempfile
import time
import tomllib
from pathlib import Path

from common import ROOT, benchmark_arguments  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

from simulate_bench import scaled_scene  # noqa: E402
from simulator.pipeline.run import prepare  # noqa: E402
from foundation.tables import to_toml  # noqa: E402


def variant_scene(base: Path, name: str, frames: int) -> Path:
    raw = tomllib.loads(base.read_text())
    (lower, upper) = (raw["scene"]["domain"]["min"], raw["scene"]["domain"]["max"])
    top = max(block["max"][1] for block in raw["fluid"])
    if name != "none":
        raw["emitter"] = [{"name": "tap", "centre": [0.5 * (lower[0] + upper[0]), min(top + 0.05, upper[1] - 0.02),
                                                     0.5 * (lower[2] + upper[2])],
                           "normal": [0.0, -1.0, 0.0], "size": [0.1, 0.1], "speed": 1.0}]
    if name == "inlet":
        raw["emitter"][0]["kind"] = "inlet"
    if name == "emitter+sink":
        raw["sink"] = [{"face": "y-"}]
    raw["time"]["end"] = (frames + 4) / raw["time"].get("output_rate", 30.0)
    path = base.with_name(f"{base.stem}-{name.replace('+', '-')}.toml")
    path.write_text(to_toml(raw))
    return path


def main():
    parser = benchmark_arguments(__doc__, size=16.0)
    parser.add_argument("--frames", type=int, default=6, help="frames timed per repeat")
    args = parser.parse_args()
    wp.init()
    device = wp.get_device(args.device).alias
    variants = ("none", "emitter", "emitter+sink", "inlet")
    times = {v: [] for v in variants}
    live = {}
    with tempfile.TemporaryDirectory() as tmp:
        base = scaled_scene(Path(tmp), args.size)
        setups = {v: prepare(variant_scene(base, v, 2 * args.frames + 2), device=device,
                             cache_directory=Path(tmp) / "cache") for v in variants}

        def frames(v, count):
            setup = setups[v]
            for _ in range(count):
                if setup.flows:
                    setup.flows.advance(setup.solver, setup.substeps, setup.dt)
                else:
                    setup.solver.advance(setup.substeps, setup.dt)
            wp.synchronize_device(device)

        for v in variants:
            frames(v, 1)  # compile, capture
        for r in range(2):
            for v in variants if r == 0 else variants[::-1]:
                start = time.perf_counter()
                frames(v, args.frames)
                times[v].append((time.perf_counter() - start) / (args.frames * setups[v].substeps))
                live[v] = setups[v].solver.n
    base_time = min(times["none"])
    rows = [{"variant": v, "live_particles": live[v], "ms_per_step": min(times[v]) * 1e3,
             "ms_per_step_all": [t * 1e3 for t in times[v]], "overhead": min(times[v]) / base_time - 1}
            for v in variants]
    dev = wp.get_device(device)
    print(f"{'variant':14s} {'live':>11s} {'ms/step':>9s} {'overhead':>9s}   ({dev.name})")
    for row in rows:
        print(f"{row['variant']:14s} {row['live_particles']:>11,} {row['ms_per_step']:9.3f} {row['overhead']:+9.1%}")
    out = args.out or ROOT / "benchmarks/results" / f"emitter-cost-{device.split(':')[0]}.json"
    out.write_text(json.dumps({"device": device, "card": dev.name, "warp": wp.__version__, "host": platform.node(),
                               "date": time.strftime("%Y-%m-%d"), "rows": rows}, indent=1))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
