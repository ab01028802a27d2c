"""`simulate render | export | surface | probes`: the commands that read a run's trajectory file. Parses options,
calls simulator.output, maps errors (cli/simulate.py adds them to the `simulate` group)."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from .common import (
    POSITIVE_NUMBER,
    cache_dir_option,
    check_device,
    device_option,
    exit_codes_epilog,
    frame_options,
    frames_output_option,
    print_json,
    quiet_warp,
    run_file_argument,
    user_errors,
)


@click.command("render", epilog=exit_codes_epilog())
@run_file_argument()
@click.option("-o", "--output", type=click.Path(path_type=Path, dir_okay=False),
              help="OUT.png (one frame), OUT.gif or OUT.mp4 (a movie; MP4 needs imageio-ffmpeg). "
                   "Default: <RUN stem>.png here, .gif for several frames.")
@frame_options("One frame (from 0; -1 is the last). Default: the last, for a PNG.",
               "Frames A to B (B excluded, as in Python) for a movie. Default: all, for a GIF or MP4.")
@click.option("--color", "quantity", type=click.Choice(("speed", "density", "pressure")), default="speed", show_default=True,
              help="speed: |velocity|; density: (ρ − ρ0)/ρ0; pressure: k (ρ − ρ0) ≥ 0 [Pa]. One scale over all frames drawn.")
@click.option("--view", type=click.Choice(("x", "y", "z", "iso")), default="z", show_default=True,
              help="Look along x, y or z (orthographic), or from the front-right above (iso).")
@click.option("--size", default="1000x700", show_default=True, metavar="WxH", help="Picture size in pixels.")
@click.option("--fps", type=POSITIVE_NUMBER, default=10.0, show_default=True, help="Movie frames per second.")
@cache_dir_option("Where to look for the run's voxel file when the path it names is gone [env VOXSPH_CACHE].")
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


@click.command("export", epilog=exit_codes_epilog())
@run_file_argument()
@frames_output_option("out/dam_{frame:04d}.ply", " With --obstacles or --voxels: a folder.")
@frame_options("One frame (from 0; -1 is the last).",
               "Frames A to B (B excluded). Default: all, or none with --obstacles or --voxels.")
@click.option("--format", "fmt", type=click.Choice(("ply", "vtk", "obj")),
              help="ply: binary point cloud (splashsurf, MeshLab); vtk: legacy VTK unstructured grid of vertices (ParaView); "
                   "obj: obstacles only. Default: the pattern's suffix, else ply.")
@click.option("--obstacles", is_flag=True,
              help="Write the scene's objects as placed (scale, rotate, translate), one mesh <RUN stem>_<object>.<format> "
                   "each, instead of frames (add --frame/--frames for both).")
@click.option("--voxels", is_flag=True,
              help="Write the voxel boundary the run felt (solid voxels' faces towards free space) as <RUN stem>_voxels.<format>.")
@cache_dir_option("Where to look for the run's voxel file (--voxels) when the path it names is gone [env VOXSPH_CACHE].")
@click.option("--json", "as_json", is_flag=True, help="Print the files written as JSON on stdout.")
def export_command(run_path, output, frame, frame_range, fmt, obstacles, voxels, cache_dir, as_json):
    """Write frames of RUN.h5 as point files, one per frame: position, velocity, density and speed per point;
    or (--obstacles, --voxels) the scene's objects as meshes. The HDF5 file and its .xmf sidecar (which shows the
    obstacles too) stay the main format; these are for tools that read PLY, VTK or OBJ."""
    from foundation.errors import OptionError
    from simulator.output.export import export
    from simulator.output.obstacles import export_obstacles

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


@click.command("surface", epilog=exit_codes_epilog())
@run_file_argument()
@frames_output_option("out/surface_{frame:04d}.ply")
@frame_options("One frame (from 0; -1 is the last).",
               "Frames A to B (B excluded). Default: all.")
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


@click.command("probes", epilog=exit_codes_epilog())
@run_file_argument()
@click.option("--scene", "probes_path", type=click.Path(path_type=Path, dir_okay=False),
              help="Evaluate this file's [[probe]], [[gauge]] and [forces] sections on the run's stored frames "
                   "(one sample per frame), instead of reading what the run sampled.")
@click.option("--csv", "csv_path", type=click.Path(path_type=Path, dir_okay=False),
              help="Write every sample as CSV (long form: series, unit, point, component, time, step, value).")
@click.option("--plot", "plot_path", type=click.Path(path_type=Path, dir_okay=False),
              help="Draw pressures, gauge levels and forces against time into a PNG.")
@click.option("--size", default="1200x800", show_default=True, metavar="WxH", help="Plot size in pixels.")
@device_option("Warp device for --scene: cpu, cuda, cuda:N (default: CUDA where present).")
@cache_dir_option("Where to look for the run's voxel file (--scene) when the path it names is gone [env VOXSPH_CACHE].")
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
