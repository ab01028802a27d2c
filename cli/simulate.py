"""`simulate`: SPH runs of scene files. Parses options, calls simulator.run, maps errors."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from .common import exit_codes_epilog, print_json, quiet_warp, user_errors

NEIGHBOR_CHOICES = ("sorted", "linked")
COLLISION_CHOICES = ("swept", "point", "none")


@click.group(epilog=exit_codes_epilog())
@click.version_option(package_name="voxsph")
def main():
    """Run SPH fluid (Müller 2003) against voxelized static scenes, trajectories to HDF5 + XDMF."""


@main.command("scene", epilog=exit_codes_epilog())
@click.argument("scene_path", metavar="SCENE", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path, dir_okay=False),
              help="Trajectory file (.h5; an .xmf sidecar is written beside it). Default: [output] path of the "
                   "scene, else <scene name>.h5 here.")
@click.option("--end-time", type=click.FloatRange(min=0.0, min_open=True), help="Simulated seconds (default: the scene's).")
@click.option("--device", default=None, help="Warp device: cpu, cuda, cuda:N (default: CUDA where present).")
@click.option("--neighbors", type=click.Choice(NEIGHBOR_CHOICES), default="sorted", show_default=True,
              help="sorted: counting sort by cell with the state reordered; linked: the paper's per-cell linked lists.")
@click.option("--collision", type=click.Choice(COLLISION_CHOICES), default="swept", show_default=True,
              help="swept: the paper's marched collision; point: current position only (fails on thin walls); none.")
@click.option("--cache-dir", type=click.Path(path_type=Path, file_okay=False), envvar="VOXSPH_CACHE",
              help="Voxel file cache [env VOXSPH_CACHE].")
@click.option("--json", "as_json", is_flag=True, help="Print a machine-readable summary on stdout.")
def scene_command(scene_path, output, end_time, device, neighbors, collision, cache_dir, as_json):
    """Simulate SCENE (.toml): voxelize its static objects (or take them from the cache), fill its fluid blocks,
    run, and append one frame at a time to the trajectory file."""
    quiet_warp()
    from tqdm import tqdm

    from simulator.run import run_scene

    bar = tqdm(total=None, file=sys.stderr, disable=not sys.stderr.isatty(), leave=False, unit="frame")

    def on_frame(info):
        if bar.total is None:
            bar.total = info["frames"]
        bar.set_postfix_str(f"t={info['time']:.3f}/{info['end']:.3g} s, {info['steps_per_s']:.0f} steps/s, "
                            f"{info['particles']:,} particles")
        bar.update(1)

    with user_errors():
        try:
            summary = run_scene(scene_path, output=output, end_time=end_time, device=device, neighbors=neighbors,
                                collision=collision, cache_directory=cache_dir, on_stage=bar.set_description_str,
                                on_frame=on_frame)
        finally:
            bar.close()
    if as_json:
        print_json(summary)
        return
    removed = summary["removed_particles"]
    click.echo(f"simulated {summary['particles']:,} particles for {summary['frames']} frames "
               f"({summary['steps']:,} steps of {summary['dt'] * 1e3:.3g} ms) on {summary['device']} "
               f"in {summary['wall_s']:.1f} s ({summary['steps_per_s']:.0f} steps/s, "
               f"{summary['particle_steps_per_s']:.3g} particle-steps/s)")
    click.echo(f"  voxel file {'from cache' if summary['vox_from_cache'] else 'voxelized'}: {summary['vox_path']}")
    if removed["outside_domain"] or removed["inside_solid"]:
        click.echo(f"  removed at start: {removed['inside_solid']:,} inside solids, "
                   f"{removed['outside_domain']:,} outside the domain")
    click.echo(f"  max density error {summary['max_density_error']:.2%}, wall contacts {summary['wall_contacts']:,}, "
               f"particles inside solids {summary['inside_solid']}")
    click.echo(f"  trajectories: {summary['output']} (open {summary['xdmf']} in ParaView, or h5py: "
               "/particles/fluid/position/value)")
