"""`simulate`: SPH runs of scene files. Parses options, calls simulator.pipeline.run, maps errors."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import click

from .common import (
    POSITIVE_NUMBER,
    check_device,
    exit_codes_epilog,
    parse_settings,
    print_json,
    quiet_warp,
    user_errors,
)

from simulator.config.numerics import COLLISIONS, NEIGHBORS  # noqa: E402  (plain tuples: no Warp imported)

#: wall seconds between progress lines when stderr is not a terminal (and the first frame's and the last's always)
PROGRESS_LOG_SECONDS = 10.0


@click.group(epilog=exit_codes_epilog())
@click.version_option(package_name="voxsph")
def main():
    """Run SPH fluid (Müller 2003) against voxelized static scenes, trajectories to HDF5 + XDMF."""


@main.command("scene", epilog=exit_codes_epilog())
@click.argument("scene_path", metavar="SCENE", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path, dir_okay=False),
              help="Trajectory file (.h5; an .xmf sidecar is written beside it). Default: [output] path of the "
                   "scene, else <scene name>.h5 here.")
@click.option("--end-time", type=POSITIVE_NUMBER, help="Simulated seconds (default: the scene's).")
@click.option("--device", default=None, help="Warp device: cpu, cuda, cuda:N (default: CUDA where present).")
@click.option("--neighbors", type=click.Choice(NEIGHBORS), default=NEIGHBORS[0], show_default=True,
              help="sorted: counting sort by cell with the state reordered; linked: the paper's per-cell linked lists.")
@click.option("--collision", type=click.Choice(COLLISIONS), default=COLLISIONS[0], show_default=True,
              help="swept: the paper's marched collision; point: current position only (fails on thin walls); none.")
@click.option("--cache-dir", type=click.Path(path_type=Path, file_okay=False), envvar="VOXSPH_CACHE",
              help="Voxel file cache [env VOXSPH_CACHE].")
@click.option("--set", "settings", multiple=True, metavar="KEY=VALUE",
              help="Override a scene key, as a sweep does (physics.viscosity=0.002, time.output_rate=200, "
                   "fluid.1.max=[0.2,0.4,0.1]); repeatable; checked like the file; recorded in the run.")
@click.option("--overwrite", is_flag=True, help="Replace an existing output file (refused without it).")
@click.option("--resume", is_flag=True,
              help="Continue the output file's run (killed, interrupted, or to a later --end-time) from its last "
                   "complete frame; the scene and --set must be the run's. Equals the uninterrupted run (bit for "
                   "bit on the CPU).")
@click.option("--quiet", is_flag=True, help="No progress (a bar on a terminal, else a line every "
                                            f"{PROGRESS_LOG_SECONDS:g} s of wall time).")
@click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary on stdout.")
def scene_command(scene_path, output, end_time, device, neighbors, collision, cache_dir, settings, overwrite, resume,
                  quiet, as_json):
    """Simulate SCENE (.toml): voxelize its static objects (or take them from the cache), fill its fluid blocks,
    run, and append one frame at a time to the trajectory file."""
    quiet_warp()
    from tqdm import tqdm

    from simulator.pipeline.run import run_scene
    from simulator.config import load_scene

    terminal = sys.stderr.isatty()
    bar = tqdm(total=None, file=sys.stderr, disable=quiet or not terminal, leave=False, unit="frame")
    started, last_line = time.monotonic(), [None]

    def on_frame(info):
        if bar.total is None:
            bar.total = info["frames"]
        bar.set_postfix_str(f"t={info['time']:.3f}/{info['end']:.3g} s, {info['steps_per_s']:.0f} steps/s, "
                            f"{info['particles']:,} particles")
        bar.update(1)
        now = time.monotonic()
        last = info["frame"] == info["frames"]
        if quiet or terminal or not (last or last_line[0] is None or now - last_line[0] >= PROGRESS_LOG_SECONDS):
            return
        # a log (a file, nohup, a batch job) sees a line now and then, not a bar it cannot draw
        last_line[0] = now
        elapsed = now - started
        eta = elapsed * (info["end"] - info["time"]) / max(info["time"] - info.get("from_time", 0.0), 1e-12)
        click.echo(f"frame {info['frame']}/{info['frames']}: t = {info['time']:.4g} of {info['end']:.4g} s, "
                   f"{info['steps_per_s']:.0f} steps/s, {elapsed:.0f} s elapsed, ~{eta:.0f} s left", err=True)

    with user_errors():
        if overwrite and resume:
            raise click.UsageError("give --resume (continue the run in the output file) or --overwrite (replace it), "
                              "not both")
        check_device(device)
        scene = load_scene(scene_path, parse_settings(settings)) if settings else scene_path
        try:
            summary = run_scene(scene, output=output, end_time=end_time, device=device, neighbors=neighbors,
                                collision=collision, cache_directory=cache_dir, on_stage=bar.set_description_str,
                                on_frame=on_frame, overwrite=overwrite, resume=resume)
        finally:
            bar.close()
    if as_json:
        print_json(summary)
        return
    removed = summary["removed_particles"]
    if "resumed_from" in summary:
        done = summary["frames"] - summary["resumed_from"]
        click.echo(f"resumed {summary['output']} from frame {summary['resumed_from']}: "
                   + (f"{done} more frames" if done > 0 else "nothing to do, the run already reaches its end time "
                      "(give a later --end-time to go on)"))
    # frame 0 is the start: N frames simulated are N + 1 stored (render's "frame N (of 0-N)", export's N + 1 files)
    click.echo(f"simulated {summary['particles']:,} particles for {summary['frames']} frames "
               f"({summary['steps']:,} steps of {summary['dt'] * 1e3:.3g} ms; frames 0-{summary['frames']} stored) "
               f"on {summary['device']} "
               f"in {summary['wall_s']:.1f} s ({summary['steps_per_s']:.0f} steps/s, "
               f"{summary['particle_steps_per_s']:.3g} particle-steps/s)")
    click.echo(f"  voxel file {'from cache' if summary['vox_from_cache'] else 'voxelized'}: {summary['vox_path']}")
    if "emitted" in summary:
        click.echo(f"  emitters and sinks: {summary['emitted']:,} particles emitted, {summary['removed']:,} removed, "
                   f"{summary['particles']:,} in the scene at the end (room for {summary['capacity']:,})")
    if removed["outside_domain"] or removed["inside_solid"]:
        click.echo(f"  removed at start: {removed['inside_solid']:,} inside solids, "
                   f"{removed['outside_domain']:,} outside the domain")
    click.echo(f"  density: compressed up to {summary['max_compression']:.2%}, expanded up to "
               f"{summary['max_expansion']:.2%} (|ρ − ρ0| / ρ0); wall contacts {summary['wall_contacts']:,}, "
               f"particles inside solids {summary['inside_solid']}"
               + (f", moved out of solids {summary['rescued']:,}" if summary.get("rescued") else ""))
    click.echo(f"  energy (kinetic + potential + elastic) {summary['energy_change']:+.2%} since the start, "
               f"largest gain {summary['energy_gain']:+.2%}")
    click.echo(f"  trajectories: {summary['output']} (open {summary['xdmf']} in ParaView, or h5py: "
               "/particles/fluid/position/value)")


@main.command("batch", epilog=exit_codes_epilog())
@click.argument("sweep_path", metavar="SWEEP", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path, file_okay=False),
              help="Folder of the cases and the summary. Default: [sweep] output, else runs/<sweep name>.")
@click.option("--scheduler", metavar="ADDRESS",
              help="Run on an existing Dask cluster: its scheduler address (tcp://host:8786) or scheduler file. "
                   "Default: a local pool on this machine.")
@click.option("--workers", type=click.IntRange(min=1),
              help="Local pool size. Default: one worker per visible CUDA card, else one per CPU core.")
@click.option("--device", default=None,
              help="cpu, cuda (one worker per card, each pinned to its card) or cuda:N. Default: CUDA where present.")
@click.option("--cache-dir", type=click.Path(path_type=Path, file_okay=False), envvar="VOXSPH_CACHE",
              help="Voxel file cache, shared by all workers [env VOXSPH_CACHE].")
@click.option("--case", "only", multiple=True, metavar="N|ID",
              help="Run only this case (its index from --list, from 0, or its id) here, without Dask: one task "
                   "of a Slurm job array. Repeatable.")
@click.option("--retry-failed", is_flag=True, help="Run failed cases again (finished cases are skipped otherwise).")
@click.option("--list", "list_only", is_flag=True, help="Print the cases and their status; run nothing.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary (or the --list) as JSON on stdout.")
def batch_command(sweep_path, output, scheduler, workers, device, cache_dir, only, retry_failed, list_only, as_json):
    """Run every case of SWEEP (.toml): a base scene and the parameters to vary (docs/sweep-format.md). Finished
    cases are skipped, interrupted ones run again; summary.csv and summary.json land in the output folder."""
    quiet_warp()
    from tqdm import tqdm

    from simulator.batch import runner as batch
    from simulator.batch.sweep import load_sweep

    if scheduler and workers:
        raise click.UsageError("--workers sizes the local pool; an existing cluster (--scheduler) has its own workers")
    if only and scheduler:
        raise click.UsageError("--case runs cases in this process, without Dask; leave out --scheduler")
    with user_errors():
        sweep = load_sweep(sweep_path)
        output = output or sweep.default_output()
        indices = [_case_index(sweep, name) for name in only] if only else None
        if list_only:
            _list_cases(sweep, output, as_json)
            return
        records = batch.statuses(sweep, output)
        bar = tqdm(total=len(sweep.cases), initial=sum(batch.finished(r, retry_failed) for r in records),
                   file=sys.stderr, disable=not sys.stderr.isatty(), unit="case", desc=sweep.name)

        def on_record(record, count, total):
            took = f" in {record['wall_s']:.1f} s" if record.get("wall_s") is not None else ""
            speed = (record.get("summary") or {}).get("steps_per_s")
            line = (f"[{count}/{total}] {record['case']}: {record['status']}{' (earlier run)' if record['reused'] else ''}"
                    f"{took}{f', {speed:.0f} steps/s' if speed else ''}"
                    f"{': ' + record['error'] if record.get('error') else ''}")
            bar.write(line, file=sys.stderr)
            bar.update(1)

        try:
            result = batch.run_sweep(sweep, output, scheduler=scheduler, workers=workers, device=device,
                                     cache_directory=cache_dir, retry_failed=retry_failed, only=indices,
                                     on_record=on_record)
        finally:
            bar.close()
    if as_json:
        print_json(json.loads(result.json_path.read_text()))
    else:
        c = result.counts
        click.echo(f"sweep {sweep.name}: {c['cases']} cases: {c['done']} done, {c['failed']} failed, "
                   f"{c['pending']} pending ({c['reused']} finished by an earlier run) in {result.wall_s:.1f} s")
        click.echo(f"  summary: {result.csv_path} and {result.json_path}")
        for row in result.rows:
            if row["status"] == "failed":
                click.echo(f"  failed: {row['case']} ({_describe(row, sweep)}): {row['error']}")
    sys.exit(result.exit_code)


def _case_index(sweep, name: str) -> int:
    for case in sweep.cases:
        if name == case.case_id or (name.isdigit() and int(name) == case.index):
            return case.index
    raise click.UsageError(f"--case {name}: the sweep has cases 0-{len(sweep.cases) - 1} (see --list)")


def _describe(row: dict, sweep) -> str:
    return ", ".join(f"{p} = {json.dumps(row[p])}" for p in sweep.parameters) or "no parameters"


def _list_cases(sweep, output, as_json) -> None:
    from simulator.batch import runner as batch

    rows = []
    for case, record in zip(sweep.cases, batch.statuses(sweep, output)):
        folder = Path(output) / case.case_id
        status = record["status"] if record else ("interrupted" if folder.exists() else "pending")
        rows.append({"index": case.index, "case": case.case_id, "scene": case.scene_label, "status": status,
                     "values": case.values, "run": case.run, "folder": str(folder)})
    if as_json:
        print_json({"sweep": str(sweep.path), "output": str(output), "parameters": list(sweep.parameters),
                    "cases": rows})
        return
    for r in rows:
        values = ", ".join(f"{k} = {json.dumps(v)}" for k, v in r["values"].items())
        click.echo(f"{r['index']:>4}  {r['case']}  {r['status']:<11}  {r['scene']}  {values}")


@main.command("render", epilog=exit_codes_epilog())
@click.argument("run_path", metavar="RUN.h5", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path, dir_okay=False),
              help="OUT.png (one frame), OUT.gif or OUT.mp4 (a movie; MP4 needs imageio-ffmpeg). "
                   "Default: <RUN stem>.png here, .gif for several frames.")
@click.option("--frame", type=int, help="One frame (from 0; -1 is the last). Default: the last, for a PNG.")
@click.option("--frames", "frame_range", metavar="A:B[:STEP]",
              help="Frames A to B (B excluded, as in Python) for a movie. Default: all, for a GIF or MP4.")
@click.option("--color", "quantity", type=click.Choice(("speed", "density", "pressure")), default="speed", show_default=True,
              help="speed: |velocity|; density: (ρ − ρ0)/ρ0; pressure: k (ρ − ρ0) ≥ 0 [Pa]. One scale over all frames drawn.")
@click.option("--view", type=click.Choice(("x", "y", "z", "iso")), default="z", show_default=True,
              help="Look along x, y or z (orthographic), or from the front-right above (iso).")
@click.option("--size", default="1000x700", show_default=True, metavar="WxH", help="Picture size in pixels.")
@click.option("--fps", type=POSITIVE_NUMBER, default=10.0, show_default=True, help="Movie frames per second.")
@click.option("--cache-dir", type=click.Path(path_type=Path, file_okay=False), envvar="VOXSPH_CACHE",
              help="Where to look for the run's voxel file when the path it names is gone [env VOXSPH_CACHE].")
@click.option("--surface", is_flag=True,
              help="Draw the fluid's surface (splashsurf, as `simulate surface`) and the scene's objects as shaded "
                   "meshes, instead of particles.")
@click.option("--json", "as_json", is_flag=True, help="Print what was drawn as JSON on stdout.")
def render_command(run_path, output, frame, frame_range, quantity, view, size, fps, cache_dir, surface, as_json):
    """Draw frames of RUN.h5: particles coloured by speed or density error, over the scene's boundary (from the
    run's voxel file; without it, the domain box and a note). Offscreen: no display needed."""
    from foundation import picture
    from simulator.output.render import render

    with user_errors():
        summary = render(run_path, output, frame=frame, frames=frame_range, quantity=quantity, view=view,
                         size=picture.parse_size(size), fps=fps, cache_directory=cache_dir, surface=surface)
    if as_json:
        print_json(summary)
        return
    frames = summary["frames"]
    which = f"frame {frames[0]}" if len(frames) == 1 else f"{len(frames)} frames ({frames[0]}-{frames[-1]})"
    click.echo(f"drew {which} of {summary['run']} ({summary['particles']:,} particles) into {summary['output']} "
               f"({summary['size'][0]}x{summary['size'][1]}, {summary['seconds_per_frame']:.2f} s per frame)")
    click.echo(f"  colour: {summary['color_label']} from {summary['color_range'][0]:.3g} to "
               f"{summary['color_range'][1]:.3g}; {summary['note']}")


@main.command("export", epilog=exit_codes_epilog())
@click.argument("run_path", metavar="RUN.h5", type=click.Path(path_type=Path))
@click.option("-o", "--output", required=True, metavar="DIR|PATTERN",
              help="A folder (files <RUN stem>_<frame>.<format>), a pattern with {frame} such as "
                   "out/dam_{frame:04d}.ply, or one file for one frame. With --obstacles or --voxels: a folder.")
@click.option("--frame", type=int, help="One frame (from 0; -1 is the last).")
@click.option("--frames", "frame_range", metavar="A:B[:STEP]",
              help="Frames A to B (B excluded). Default: all, or none with --obstacles or --voxels.")
@click.option("--format", "fmt", type=click.Choice(("ply", "vtk", "obj")),
              help="ply: binary point cloud (splashsurf, MeshLab); vtk: legacy VTK unstructured grid of vertices (ParaView); "
                   "obj: obstacles only. Default: the pattern's suffix, else ply.")
@click.option("--obstacles", is_flag=True,
              help="Write the scene's objects as placed (scale, rotate, translate), one mesh <RUN stem>_<object>.<format> "
                   "each, instead of frames (add --frame/--frames for both).")
@click.option("--voxels", is_flag=True,
              help="Write the voxel boundary the run felt (solid voxels' faces towards free space) as <RUN stem>_voxels.<format>.")
@click.option("--cache-dir", type=click.Path(path_type=Path, file_okay=False), envvar="VOXSPH_CACHE",
              help="Where to look for the run's voxel file (--voxels) when the path it names is gone [env VOXSPH_CACHE].")
@click.option("--json", "as_json", is_flag=True, help="Print the files written as JSON on stdout.")
def export_command(run_path, output, frame, frame_range, fmt, obstacles, voxels, cache_dir, as_json):
    """Write frames of RUN.h5 as point files, one per frame: position, velocity, density and speed per point;
    or (--obstacles, --voxels) the scene's objects as meshes. The HDF5 file and its .xmf sidecar (which shows the
    obstacles too) stay the main format; these are for tools that read PLY, VTK or OBJ."""
    from simulator.output.export import export
    from simulator.output.obstacles import export_obstacles

    from foundation.errors import OptionError

    summary = {}
    frames_too = not (obstacles or voxels) or frame is not None or frame_range is not None
    with user_errors():
        if frames_too and fmt == "obj":  # refused before anything is written
            raise OptionError("--format obj: OBJ holds meshes, not point clouds; frames are ply or vtk")
        if obstacles or voxels:
            if "{" in str(output) or Path(output).suffix.lower() in (".ply", ".vtk", ".obj"):
                raise OptionError(f"-o {output}: --obstacles and --voxels write one file per object into a folder; "
                                  "give a folder")
            summary = export_obstacles(run_path, Path(output), meshes=obstacles, voxels=voxels, fmt=fmt or "ply",
                                       cache_directory=cache_dir)
        if frames_too:
            summary = {**summary, **export(run_path, output, frame=frame, frames=frame_range, fmt=fmt)}
    if as_json:
        print_json(summary)
        return
    for item in summary.get("obstacles", []):
        click.echo(f"wrote {item['name']}: {item['triangles']:,} triangles into {item['file']}")
    files = summary.get("files", [])
    if files:
        click.echo(f"wrote {len(files)} {summary['format'].upper()} file{'s' if len(files) > 1 else ''} of "
                   f"{summary['particles']:,} points ({summary['bytes']:,} bytes): {files[0]}"
                   + (f" ... {files[-1]}" if len(files) > 1 else ""))


@main.command("surface", epilog=exit_codes_epilog())
@click.argument("run_path", metavar="RUN.h5", type=click.Path(path_type=Path))
@click.option("-o", "--output", required=True, metavar="DIR|PATTERN",
              help="A folder (files <RUN stem>_<frame>.<format>), a pattern with {frame} such as "
                   "out/surface_{frame:04d}.ply, or one file for one frame.")
@click.option("--frame", type=int, help="One frame (from 0; -1 is the last).")
@click.option("--frames", "frame_range", metavar="A:B[:STEP]", help="Frames A to B (B excluded). Default: all.")
@click.option("--format", "fmt", type=click.Choice(("ply", "obj", "vtk")),
              help="ply: binary, normals and speed per vertex (Blender, MeshLab); obj: text, normals; vtk: legacy "
                   "VTK unstructured grid of triangles (ParaView). Default: the pattern's suffix, else ply.")
@click.option("--particle-radius", type=POSITIVE_NUMBER, help="[m] Default: the run's spacing / 2.")
@click.option("--kernel-radius", type=POSITIVE_NUMBER,
              help="[m] The colour field's support. Default: the run's h (its kernels' support).")
@click.option("--cell-size", type=POSITIVE_NUMBER,
              help="[m] Marching-cubes cell edge. Default: half the particle radius (splashsurf's advice).")
@click.option("--iso", type=float, help="Level of the colour field (0-1) the surface is drawn at. Default: 0.6.")
@click.option("--smoothing", type=int,
              help="Weighted Laplacian smoothing iterations of the mesh (0: raw marching cubes). Default: 25.")
@click.option("--quiet", is_flag=True, help="No progress bar.")
@click.option("--json", "as_json", is_flag=True, help="Print the files written and their sizes as JSON on stdout.")
def surface_command(run_path, output, frame, frame_range, fmt, particle_radius, kernel_radius, cell_size, iso,
                    smoothing, quiet, as_json):
    """Reconstruct the fluid's surface in frames of RUN.h5 with splashsurf and write one triangle mesh per
    frame (closed where the fluid is, vertex normals, the speed interpolated onto it)."""
    from tqdm import tqdm

    from simulator.output.surface import surface

    bar = tqdm(total=None, file=sys.stderr, disable=quiet or not sys.stderr.isatty(), leave=False, unit="frame")

    def on_frame(index, done, total):
        bar.total = total
        bar.update(1)

    with user_errors():
        try:
            summary = surface(run_path, output, frame=frame, frames=frame_range, fmt=fmt, on_frame=on_frame,
                              particle_radius=particle_radius, kernel_radius=kernel_radius, cell_size=cell_size,
                              iso=iso, smoothing=smoothing)
        finally:
            bar.close()
    if as_json:
        print_json(summary)
        return
    rows, files = summary["frames"], summary["files"]
    click.echo(f"wrote {len(files)} {summary['format'].upper()} surface{'s' if len(files) > 1 else ''} of "
               f"{summary['particles']:,} particles: {files[0]}" + (f" ... {files[-1]}" if len(files) > 1 else ""))
    click.echo(f"  {sum(r['triangles'] for r in rows) / len(rows):,.0f} triangles a frame, "
               f"{sum(r['seconds'] for r in rows) / len(rows):.2f} s a frame; particle radius "
               f"{summary['parameters']['particle_radius']:g} m, kernel radius {summary['parameters']['kernel_radius']:g} m, "
               f"cell {summary['parameters']['cell_size']:g} m")


@main.command("probes", epilog=exit_codes_epilog())
@click.argument("run_path", metavar="RUN.h5", type=click.Path(path_type=Path))
@click.option("--scene", "probes_path", type=click.Path(path_type=Path, dir_okay=False),
              help="Evaluate this file's [[probe]], [[gauge]] and [forces] sections on the run's stored frames "
                   "(one sample per frame), instead of reading what the run sampled.")
@click.option("--csv", "csv_path", type=click.Path(path_type=Path, dir_okay=False),
              help="Write every sample as CSV (long form: series, unit, point, component, time, step, value).")
@click.option("--plot", "plot_path", type=click.Path(path_type=Path, dir_okay=False),
              help="Draw pressures, gauge levels and forces against time into a PNG.")
@click.option("--size", default="1200x800", show_default=True, metavar="WxH", help="Plot size in pixels.")
@click.option("--device", default=None, help="Warp device for --scene: cpu, cuda, cuda:N (default: CUDA where present).")
@click.option("--cache-dir", type=click.Path(path_type=Path, file_okay=False), envvar="VOXSPH_CACHE",
              help="Where to look for the run's voxel file (--scene) when the path it names is gone [env VOXSPH_CACHE].")
@click.option("--json", "as_json", is_flag=True, help="Print the summary rows as JSON on stdout.")
def probes_command(run_path, probes_path, csv_path, plot_path, size, device, cache_dir, as_json):
    """Print the probes, gauges and forces of RUN.h5 (min, max and its time, mean, last value per series);
    export them as CSV or plot them. With --scene, evaluate probes afterwards on the stored frames."""
    from foundation import picture
    from foundation.files import write_atomic
    from simulator.output import probes

    with user_errors():
        check_device(device)
        pixels = picture.parse_size(size)
        for path, suffix in ((csv_path, ".csv"), (plot_path, ".png")):
            if path is not None and path.suffix.lower() != suffix:
                raise click.UsageError(f"{path}: expected a {suffix} file")
        if probes_path is not None:
            quiet_warp()
            series = probes.evaluate_on_frames(run_path, probes_path, device=device, cache_directory=cache_dir)
        else:
            series = probes.read_series(run_path)
        if not series:
            raise click.UsageError(f"{run_path}: the run sampled no probe, gauge or force; evaluate some on its "
                                   "frames with --scene PROBES.toml")
        rows = probes.summarise(series)
        if csv_path is not None:
            write_atomic(csv_path, probes.to_csv(series).encode())
        if plot_path is not None:
            picture.write_images(plot_path, [picture.pixels(probes.plot(series, pixels))])
    if as_json:
        print_json({"run": str(run_path), "evaluated": probes_path is not None, "series": rows,
                    "csv": str(csv_path) if csv_path else None, "plot": str(plot_path) if plot_path else None})
        return
    width = max(len(r["series"]) for r in rows)
    click.echo(f"{'series':<{width}}  {'unit':<6} {'samples':>7} {'min':>11} {'max':>11} {'at [s]':>8} "
               f"{'mean':>11} {'last':>11}")
    for r in rows:
        if "max" not in r:
            click.echo(f"{r['series']:<{width}}  {r['unit']:<6} {r['samples']:>7}  (no fluid at any sample)")
            continue
        click.echo(f"{r['series']:<{width}}  {r['unit']:<6} {r['samples']:>7} {r['min']:>11.4g} {r['max']:>11.4g} "
                   f"{r['time_of_max']:>8.4g} {r['mean']:>11.4g} {r['last']:>11.4g}")
    for path in (csv_path, plot_path):
        if path is not None:
            click.echo(f"wrote {path}")
