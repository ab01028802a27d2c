"""`voxelize`: meshes and scenes to cached .vox files. Parses options, calls the library, maps errors."""

from __future__ import annotations

from pathlib import Path

import click

from .common import (
    POSITIVE_NUMBER,
    StageBar,
    cache_dir_option,
    check_device,
    device_option,
    print_json,
    quiet_warp,
    tool_group,
    user_errors,
)

METHOD_CHOICES = ("conservative", "paper")


@tool_group
def main():
    """Turn meshes and scenes into compressed 1-bit voxel boundary files (.vox), cached per static scene."""


@main.command("mesh")
@click.argument("input_path", metavar="INPUT", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path, dir_okay=False),
              help="Also write the .vox file here (without it the file stays in the cache; its path is printed).")
@click.option("--resolution", type=click.IntRange(min=3), help="Voxels along the longest side, margins included.")
@click.option("--voxel-size", type=POSITIVE_NUMBER, help="Voxel edge length [scene units].")
@click.option("--method", type=click.Choice(METHOD_CHOICES), default="conservative", show_default=True,
              help="conservative: all depth layers plus every voxel the surface touches; "
                   "paper: the paper's six depth maps only (for comparison).")
@device_option()
@cache_dir_option("Cache folder [env VOXSPH_CACHE; default $XDG_CACHE_HOME/voxsph or ~/.cache/voxsph].")
@click.option("--no-cache", is_flag=True, help="Neither read nor write the cache (needs -o).")
@click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary on stdout.")
def mesh_command(input_path, output, resolution, voxel_size, method, device, cache_dir, no_cache, as_json):
    """Voxelize INPUT: a mesh file (OBJ, PLY, STL, GLB, ...) or a scene file (.toml).

    The grid comes from --resolution or --voxel-size; for a mesh the default is 128 voxels along the longest side,
    for a scene one voxel per particle spacing over the scene's domain.
    """
    if resolution is not None and voxel_size is not None:
        raise click.UsageError("give --resolution or --voxel-size, not both")
    if no_cache and output is None:
        raise click.UsageError("--no-cache needs -o/--output")
    quiet_warp()
    from simulator.config import load_scene
    from voxelizer import pipeline

    with user_errors():
        check_device(device)
        if input_path.suffix.lower() == ".toml":
            request = pipeline.request_for_scene(load_scene(input_path), resolution=resolution,
                                                 voxel_size=voxel_size, method=method)
        else:
            request = pipeline.request_for_mesh(input_path, resolution=resolution, voxel_size=voxel_size,
                                                method=method)
        bar = StageBar(total=5)  # read, repair, voxelize, label, write
        try:
            outcome = pipeline.voxelize(request, cache_directory=cache_dir, output=output, device=device,
                                        use_cache=not no_cache, on_stage=bar)
        finally:
            bar.close()
    summary = outcome.summary
    if output is not None:
        summary["output"] = str(output)
    if as_json:
        print_json(summary)
        return
    click.echo(_describe(summary))


def _describe(s: dict) -> str:
    shape = "×".join(str(n) for n in s["shape"])
    lines = [
        f"{'cache hit' if s['cache_hit'] else 'voxelized'}: {s['path']}",
        f"  grid {shape}, voxel size {s['voxel_size']:.6g}, method {s['method']}",
        f"  boundary voxels {s['boundary_voxels']:,}, solid voxels {s['solid_voxels']:,}",
        f"  planes {s['raw_bytes']:,} bytes packed, file {s['file_bytes']:,} bytes compressed",
        f"  labels: {s.get('label_count') or 0} object(s)",
    ]
    if s.get("label_nearest_voxels"):
        lines.append(f"  {s['label_nearest_voxels']:,} solid voxels only the union holds: given the nearest "
                     "object's label")
    if s.get("shell_gap_voxels"):
        lines.append(f"  shell gaps {s['shell_gap_voxels']:,} (interior voxels touching free ones)")
    if s.get("undecided_voxels"):
        lines.append(f"  undecided voxels {s['undecided_voxels']:,} (open surfaces: inside/outside unknown, "
                     "taken as outside)")
    for part in s.get("repair", {}).get("parts", []):
        if not part.get("closed_solid"):
            lines.append(f"  note: {part['name']} is not a closed manifold ({part['open_edges']} open, "
                         f"{part['nonmanifold_edges']} non-manifold edges): not unioned; its surface is boundary, "
                         "its inside decided by the three axes' winding numbers")
    if s.get("output"):
        lines.append(f"  written to {s['output']}")
    lines.append("  times: " + ", ".join(f"{k} {v * 1e3:.1f} ms" for k, v in s["times_s"].items()))
    return "\n".join(lines)


@main.command("info")
@click.argument("path", type=click.Path(path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the header as JSON on stdout.")
def info_command(path, as_json):
    """Describe a .vox file (after verifying its checksum)."""
    from voxelizer import fileformat

    with user_errors():
        header = fileformat.read_header(path)
    header["file_bytes"] = path.stat().st_size
    if as_json:
        print_json(header)
        return
    counts = header.get("counts", {})
    shape = "×".join(str(n) for n in header["shape"])
    click.echo(f"{path}: .vox format {header['format_version']}, checksum ok")
    click.echo(f"  grid {shape}, origin {tuple(round(o, 6) for o in header['origin'])}, "
               f"voxel size {header['voxel_size']:.6g}")
    click.echo(f"  method {header.get('method')}, scene key {header.get('scene_key')}, "
               f"made by voxsph {header.get('tool_version')} on {header.get('device')}")
    click.echo(f"  boundary voxels {counts.get('boundary_voxels', 0):,}, solid voxels {counts.get('solid_voxels', 0):,}")
    click.echo(f"  planes {sum(p['raw_bytes'] for p in header['planes']):,} bytes packed, "
               f"file {header['file_bytes']:,} bytes")
    if header["format_version"] >= 2:
        click.echo(f"  labels plane: {header.get('label_count', 0)} object(s)")
    else:
        click.echo("  no labels plane (format 1): voxels are not attributed to objects")


@main.command("show")
@click.argument("path", metavar="FILE.vox", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path, dir_okay=False),
              help="PNG to write. Default: <FILE stem>.png here.")
@click.option("--mesh", type=click.Path(path_type=Path),
              help="Mesh or scene file whose cross-section is drawn over the slice (the .vox header names none).")
@click.option("--axis", type=click.Choice(("x", "y", "z")), default="z", show_default=True,
              help="Axis the slice is normal to (and the enclosed regions are projected along).")
@click.option("--slice", "slice_at", metavar="INDEX|FRACTION",
              help="Slice position: a voxel index (12) or a fraction of the extent (0.5). Default: the middle.")
@click.option("--size", default="1500x900", show_default=True, metavar="WxH", help="Picture size in pixels.")
@click.option("--json", "as_json", is_flag=True, help="Print the counts and where the picture is as JSON on stdout.")
def show_command(path, output, mesh, axis, slice_at, size, as_json):
    """Draw FILE.vox into one PNG: solid voxels projected along x, y and z, a slice (boundary, interior, free and
    enclosed free voxels), the enclosed free regions (cavities only the refinement finds), and the counts."""
    from foundation import picture
    from voxelizer import show

    with user_errors():
        summary = show.show(path, output or Path(f"{path.stem}.png"), mesh=mesh, axis=axis, slice_at=slice_at,
                            size=picture.parse_size(size))
    if as_json:
        print_json(summary)
        return
    regions = summary["enclosed_region_voxels"]
    click.echo(f"drew {summary['path']} into {summary['output']} ({summary['size'][0]}x{summary['size'][1]})")
    click.echo(f"  voxels {summary['voxels']:,}: boundary {summary['boundary_voxels']:,}, solid "
               f"{summary['solid_voxels']:,}, free {summary['free_voxels']:,}")
    click.echo(f"  enclosed free regions {len(regions)}" + (f" ({', '.join(f'{n:,}' for n in regions[:10])}"
                                                            f"{', ...' if len(regions) > 10 else ''} voxels)"
                                                            if regions else ""))
