"""Simulation speed on dragon_box (65,536 particles) and a scaled-up copy (~1M), per neighbour method, with and
without collision, beside Warp's own example_sph.py at the same particle count, in one run on one device.

    python benchmarks/simulate_bench.py --device cuda --example .gpu/b/example_sph.py

Writes benchmarks/results/simulate-<device>.json and prints a table. Steps are timed after a warm-up that compiles
the kernels and captures the CUDA graph; the device is synchronised around the timed loop.
"""

from __future__ import annotations

import json
import platform
import tempfile
import time
from pathlib import Path


from common import ROOT, benchmark_arguments  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

try:
    from simulator.pipeline.run import prepare  # noqa: E402
except ImportError:  # a tree from before issue 20's layout (the GPU scripts' "before", .gpu/old)
    from simulator.run import prepare  # noqa: E402

BASE_SCENE = ROOT / "scenes/dragon_box.toml"
BASE_PARTICLES = 65536


def scaled_scene(directory: Path, factor: float) -> Path:
    """dragon_box with `factor` times the particles: spacing (and voxel size) divided by factor^(1/3)."""
    text = BASE_SCENE.read_text()
    spacing = 0.01 / factor ** (1.0 / 3.0)
    text = text.replace("particle_spacing = 0.01", f"particle_spacing = {spacing:.8f}")
    text = text.replace('mesh = "meshes/dragon_50k.obj"', f'mesh = "{(ROOT / "scenes/meshes/dragon_50k.obj").as_posix()}"')
    path = directory / f"dragon_box_x{factor:g}.toml"
    path.write_text(text)
    return path


def time_ours(scene: Path, neighbors: str, collision: str, steps: int, device: str, cache: Path) -> dict:
    setup = prepare(scene, device=device, neighbors=neighbors, collision=collision, cache_directory=cache)
    solver, dt = setup.solver, setup.dt
    start = time.perf_counter()
    solver.advance(20, dt)  # compiles, captures the graph
    wp.synchronize_device(device)
    warm = time.perf_counter() - start
    start = time.perf_counter()
    solver.advance(steps, dt)
    wp.synchronize_device(device)
    elapsed = time.perf_counter() - start
    diag = solver.diagnostics()
    return {"particles": solver.n, "neighbors": neighbors, "collision": collision, "steps": steps,
            "seconds": elapsed, "steps_per_s": steps / elapsed, "particle_steps_per_s": steps * solver.n / elapsed,
            "warmup_s": warm, "graph": solver.replays_graphs, "inside_solid": diag["inside_solid"],
            "max_speed": diag["max_speed"], "dt": dt, "h_over_spacing": setup.params.h / setup.params.spacing}


def load_example(path: Path, smoothing_length: float):
    """Warp's example_sph.py as shipped, but for the line its own comment names to change the particle count."""
    source = path.read_text()
    marker = "self.smoothing_length = 0.8"
    if marker not in source:
        raise RuntimeError(f"{path}: cannot find '{marker}' to set the particle count")
    namespace = {"__name__": "example_sph"}
    exec(compile(source.replace(marker, f"self.smoothing_length = {smoothing_length!r}"), str(path), "exec"), namespace)
    return namespace["Example"]


def time_example(path: Path, particles: int, frames: int, device: str) -> dict:
    smoothing = (32000.0 / particles) ** (1.0 / 3.0)  # their n = 80 · 20 · 20 / h³
    example_class = load_example(path, smoothing)
    with wp.ScopedDevice(device):
        example = example_class(stage_path=None)
        import contextlib
        import io

        with contextlib.redirect_stdout(io.StringIO()):  # their ScopedTimer prints every step
            example.step()
            wp.synchronize_device(device)
            start = time.perf_counter()
            for _ in range(frames):
                example.step()
            wp.synchronize_device(device)
            elapsed = time.perf_counter() - start
    substeps = frames * example.sim_step_to_frame_ratio
    return {"particles": example.n, "substeps": substeps, "seconds": elapsed, "steps_per_s": substeps / elapsed,
            "particle_steps_per_s": substeps * example.n / elapsed, "h_over_spacing": 1.0}


def main():
    parser = benchmark_arguments(__doc__, sizes="1,16")
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--example", type=Path, default=None, help="path of Warp's example_sph.py")
    parser.add_argument("--example-frames", type=int, default=3)
    args = parser.parse_args()
    wp.init()
    device = wp.get_device(args.device).alias
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for factor in (float(s) for s in args.sizes.split(",")):
            scene = scaled_scene(tmp, factor)
            for neighbors in ("sorted", "linked"):
                for collision in ("swept", "none"):
                    row = dict(time_ours(scene, neighbors, collision, args.steps, device, tmp / "cache"),
                               code="voxsph", size=factor)
                    rows.append(row)
                    print(_line(row), flush=True)
            if args.example:
                n = next(r["particles"] for r in rows if r["size"] == factor)
                row = dict(time_example(args.example, n, args.example_frames, device), code="warp example_sph.py",
                           size=factor, neighbors="wp.HashGrid", collision="box clamp")
                rows.append(row)
                print(_line(row), flush=True)
    dev = wp.get_device(device)
    report = {"device": device, "card": dev.name, "host": platform.node(), "warp": wp.__version__,
              "date": time.strftime("%Y-%m-%d"), "rows": rows}
    out = args.out or ROOT / "benchmarks/results" / f"simulate-{device.split(':')[0]}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=1))
    print(f"wrote {out} ({dev.name})")


def _line(r) -> str:
    return (f"{r['code']:>22} {r['particles']:>9,} {r['neighbors']:>11} {r['collision']:>9} "
            f"{r['steps_per_s']:10.1f} steps/s {r['particle_steps_per_s']:.3e} particle-steps/s")


if __name__ == "__main__":
    main()
