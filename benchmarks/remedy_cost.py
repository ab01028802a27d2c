"""What each of issue 15's remedies costs per step: dragon_box scaled to ~1M particles (as simulate_bench.py), timed
with each physics variant, every variant twice in alternating order after a warm-up (compile, graph capture), the
device synchronised around the timed steps.

    python benchmarks/remedy_cost.py --device cuda
    python benchmarks/remedy_cost.py --device cuda --variants "none;density_diffusion=0.1"

A variant is `none` (every remedy off) or `key=value[,key=value]` over [physics] keys. Writes
benchmarks/results/remedy-cost-<device>.json and prints a table.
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

#: every remedy off, then each alone (the defaults as the scene format sets them are one of these)
VARIANTS = "none;density_diffusion=0.1;shifting=2"
OFF = {"density_diffusion": 0.0, "shifting": 0.0}


def variant_scene(base: Path, variant: str) -> Path:
    raw = tomllib.loads(base.read_text())
    physics = raw.setdefault("physics", {})
    physics.update(OFF)
    if variant != "none":
        for item in variant.split(","):
            key, value = item.split("=")
            physics[key.strip()] = json.loads(value)
    path = base.with_name(f"{base.stem}-{len(list(base.parent.glob('*.toml')))}.toml")
    path.write_text(to_toml(raw))
    return path


def main():
    parser = benchmark_arguments(__doc__, size=16.0)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--variants", default=VARIANTS)
    args = parser.parse_args()
    wp.init()
    device = wp.get_device(args.device).alias
    variants = args.variants.split(";")
    with tempfile.TemporaryDirectory() as tmp:
        base = scaled_scene(Path(tmp), args.size)
        setups = {}
        for variant in variants:
            setup = prepare(variant_scene(base, variant), device=device, cache_directory=Path(tmp) / "cache")
            setup.solver.advance(20, setup.dt)  # compile, capture
            wp.synchronize_device(device)
            setups[variant] = setup
        times = {v: [] for v in variants}
        for r in range(args.repeats):
            for variant in (variants if r % 2 == 0 else variants[::-1]):
                solver, dt = setups[variant].solver, setups[variant].dt
                start = time.perf_counter()
                solver.advance(args.steps, dt)
                wp.synchronize_device(device)
                times[variant].append((time.perf_counter() - start) / args.steps)
    base_time = min(times[variants[0]])
    rows = [{"variant": v, "particles": setups[v].solver.n, "ms_per_step": min(times[v]) * 1e3,
             "ms_per_step_all": [t * 1e3 for t in times[v]], "overhead": min(times[v]) / base_time - 1,
             "graph": setups[v].solver.replays_graphs} for v in variants]
    dev = wp.get_device(device)
    print(f"cost per step on {dev.name} ({rows[0]['particles']:,} particles):")
    for r in rows:
        print(f"  {r['variant']:<32} {r['ms_per_step']:8.3f} ms  {100 * r['overhead']:+6.2f}%")
    report = {"device": device, "card": dev.name, "host": platform.node(), "warp": wp.__version__,
              "date": time.strftime("%Y-%m-%d"), "command": "python benchmarks/remedy_cost.py " + " ".join(
                  f"--{k} {v!r}" for k, v in vars(args).items() if v is not None and k != "out"), "rows": rows}
    out = args.out or ROOT / f"benchmarks/results/remedy-cost-{device.split(':')[0]}.json"
    out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
