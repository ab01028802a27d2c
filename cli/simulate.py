"""`simulate`: SPH runs of scene files and sweeps. Parses options, calls simulator.pipeline.run and
simulator.batch, maps errors; the commands on a run's file (render, export, surface, probes) are run_files.py."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import click

from simulator.config.numerics import COLLISIONS, NEIGHBORS  # plain tuples: no Warp imported

from . import run_files
from .common import (
    POSITIVE_NUMBER,
    cache_dir_option,
    check_device,
    device_option,
    parse_settings,
    print_json,
    quiet_warp,
    tool_group,
    user_errors,
)

#: wall seconds between progress lines when stderr is not a terminal (and the first frame's and the last's always)
PROGRESS_LOG_SECONDS = 10.0


@tool_group
def main():
    """Run SPH fluid (Müller 2003) against voxelized static scenes, trajectories to HDF5 + XDMF."""


@main.command("scene")
@click.argument("scene_path", metavar="SCENE", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path, dir_okay=False),
              help="Trajectory file (.h5; an .xmf sidecar is written beside it). Default: [output] path of the "
                   "scene, else <scene name>.h5 here.")
@click.option("--end-time", type=POSITIVE_NUMBER, help="Simulated seconds (default: the scene's).")
@device_option()
@click.option("--neighbors", type=click.Choice(NEIGHBORS),
              help="sorted: counting sort by cell with the state reordered; linked: the paper's per-cell linked "
                   f"lists. Default: the scene's [numerics] neighbors, else {NEIGHBORS[0]}.")
@click.option("--collision", type=click.Choice(COLLISIONS),
              help="swept: the paper's marched collision; point: current position only (fails on thin walls); "
                   f"none. Default: the scene's [numerics] collision, else {COLLISIONS[0]}.")
@cache_dir_option("Voxel file cache [env VOXSPH_CACHE].")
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

    from simulator.config import load_scene
    from simulator.pipeline.run import run_scene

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

    stages = set()

    def on_stage(text):
        bar.set_description_str(text)
        stage = text.split(":")[0]
        if not (quiet or terminal) and stage.startswith("settling") and stage not in stages:
            click.echo(text, err=True)  # a log sees the settling start (it is not a frame), not its ticks
        stages.add(stage)

    with user_errors():
        if overwrite and resume:
            raise click.UsageError("give --resume (continue the run in the output file) or --overwrite (replace it), "
                              "not both")
        check_device(device)
        scene = load_scene(scene_path, parse_settings(settings)) if settings else scene_path
        try:
            summary = run_scene(scene, output=output, end_time=end_time, device=device, neighbors=neighbors,
                                collision=collision, cache_directory=cache_dir, on_stage=on_stage,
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
    if "settled_s" in summary:  # still water settled before t = 0 ([time] settle; not in wall_s)
        click.echo(f"  settled the still water for {summary['settled_s']:.3g} s before t = 0 ({summary['settle_steps']:,} "
                   f"steps, {summary['quenches']} quenches, {summary['settle_wall_s']:.1f} s; [time] settle = 0 turns "
                   "it off)")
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


@main.command("batch")
@click.argument("sweep_path", metavar="SWEEP", type=click.Path(path_type=Path))
@click.option("-o", "--output", type=click.Path(path_type=Path, file_okay=False),
              help="Folder of the cases and the summary. Default: [sweep] output, else runs/<sweep name>.")
@click.option("--scheduler", metavar="ADDRESS",
              help="Run on an existing Dask cluster: its scheduler address (tcp://host:8786) or scheduler file. "
                   "Default: a local pool on this machine.")
@click.option("--workers", type=click.IntRange(min=1),
              help="Local pool size. Default: one worker per visible CUDA card, else one per CPU core.")
@device_option("cpu, cuda (one worker per card, each pinned to its card) or cuda:N. Default: CUDA where present.")
@cache_dir_option("Voxel file cache, shared by all workers [env VOXSPH_CACHE].")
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


main.add_command(run_files.render_command)
main.add_command(run_files.export_command)
main.add_command(run_files.surface_command)
main.add_command(run_files.probes_command)
