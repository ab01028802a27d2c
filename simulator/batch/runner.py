"""Run a sweep's cases through dask.distributed, skip what is finished, and keep the summary up to date.

Each case runs in its own folder <output>/<case id>/ (trajectory run.h5 + run.xmf). Its case.json, written
atomically when the case ends, done or failed, is the finished marker: a folder without one belongs to an
interrupted case, which continues from its run's last complete frame (pipeline/resume.py; bit for bit the run it would
have been), or is emptied and run again from the start when its file cannot be continued. A lock per case (<output>/.locks/) makes two
processes that reach the same case (a re-run while an old cluster still works on it, overlapping job-array tasks)
run it once. Voxel files come from the shared cache, whose per-key lock voxelizes a static scene once however
many workers ask for it at the same moment.

A sweep's statistics (its [[statistic]] tables) are computed from a done case's run.h5 as it ends and kept in its
case.json; they are no part of the case's hash, so a sweep whose statistics change computes the new ones for its
finished cases from their files, without running them again.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import socket
import sys
import time
import traceback
import warnings
from collections.abc import Callable
from pathlib import Path

from foundation import __version__, quiet_warp
from foundation.errors import OptionError, VoxsphError
from foundation.files import file_lock, write_atomic

from ..output import statistics
from . import pool, summary
from .sweep import Sweep

MARKER = "case.json"
TRAJECTORY = "run.h5"
LOCKS = ".locks"


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """What a sweep invocation leaves: one row per case (summary.row), the counts, the summary files.
    exit_code: 0, or the exit code of the first failed case in sweep order."""

    rows: list
    counts: dict
    csv_path: Path
    json_path: Path
    exit_code: int
    wall_s: float


def read_marker(folder: Path) -> dict | None:
    """A finished case's record, or None (not started, interrupted, or a marker from another tool)."""
    try:
        record = json.loads((Path(folder) / MARKER).read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and record.get("status") in ("done", "failed") else None


def finished(record: dict | None, retry_failed: bool) -> bool:
    return record is not None and (record["status"] == "done" or not retry_failed)


def _write_marker(folder: Path, record: dict) -> None:
    record = {k: v for k, v in record.items() if k != "reused"}  # how this invocation found it, not the case's
    write_atomic(Path(folder) / MARKER, (json.dumps(record, indent=2) + "\n").encode())


def _stale(record: dict | None, wanted) -> list:
    """The statistics of `wanted` a done case's record lacks, or holds for another spec."""
    if record is None or record.get("status") != "done":
        return []
    stored = record.get("statistics") or {}
    return [s for s in wanted if (stored.get(s.name) or {}).get("spec") != s.spec()]


def with_statistics(record: dict, folder: Path, wanted) -> dict:
    """`record` with the statistics of `wanted` it lacks computed from the case's run file (done cases only; a
    failed run's partial file gives none). The record itself when nothing was missing, else a new one; entries
    of other statistics stay (another sweep over the same folder may want them)."""
    stale = _stale(record, wanted)
    if not stale:
        return record
    computed = statistics.evaluate(Path(folder) / TRAJECTORY, stale)
    return dict(record, statistics={**(record.get("statistics") or {}), **computed})


def run_case(case, output: Path, *, device=None, cache_directory=None, retry_failed=False, wanted=()) -> dict:
    """Run one case in this process (a Dask task, or `simulate batch --case`) unless it is finished.

    wanted: the sweep's statistics (statistics.Statistic), computed from the run file of a done case into its
    record, also for a finished one that lacks them. Returns its record, the content of case.json plus "reused"
    (True when an earlier run had finished it). A failing case (SimulationError, SceneError, any exception) is a
    record with status "failed", never a raise; only an interruption (KeyboardInterrupt, a killed process)
    leaves the case unfinished.
    """
    output = Path(output)
    folder = output / case.case_id
    with file_lock(output / LOCKS, case.case_id):
        record = read_marker(folder)
        if finished(record, retry_failed):
            updated = with_statistics(record, folder, wanted)
            if updated is not record:
                _write_marker(folder, updated)
            return dict(updated, reused=True)
        resume = record is None and _resumable(case, folder / TRAJECTORY)
        if not resume:  # a retried case, or an interrupted one whose file cannot be continued, starts from nothing
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir(parents=True)
        record = with_statistics(_execute(case, folder, device, cache_directory, resume), folder, wanted)
        _write_marker(folder, record)
    return dict(record, reused=False)


def _refreshed(case, output: Path, record: dict, wanted) -> dict:
    """A finished case's record (marked reused) with the sweep's statistics, computed and written to its
    case.json under the case's lock where they were missing; read again under the lock, so that a record
    another process rewrote meanwhile is not overwritten with an older one."""
    if not _stale(record, wanted):
        return record
    with file_lock(output / LOCKS, case.case_id):
        current = read_marker(output / case.case_id) or record
        updated = with_statistics(current, output / case.case_id, wanted)
        if updated is not current:
            _write_marker(output / case.case_id, updated)
    return dict(updated, reused=True)


def _resumable(case, trajectory: Path) -> bool:
    """Whether an interrupted case's trajectory file holds a complete frame of this case's run to continue from."""
    from ..pipeline.resume import check_run

    if not trajectory.is_file():
        return False
    try:
        check_run(trajectory, case.scene())
    except VoxsphError:
        return False
    return True


def _execute(case, folder: Path, device, cache_directory, resume: bool = False) -> dict:
    from ..pipeline.run import run_scene

    # a local pool's workers share the user's stdout: Warp's banner there would spoil `--json`
    quiet_warp()
    record = dict(_base_record(case), started_at=time.time())
    started = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(sys.stderr):
        warnings.simplefilter("always")
        try:
            try:
                record["summary"] = run_scene(case.scene(), output=folder / TRAJECTORY, device=device,
                                              cache_directory=cache_directory, resume=resume)
            except OptionError as exc:
                if not resume:
                    raise
                # the file cannot be continued here (another voxel key after an upgrade, another dt): start over
                warnings.warn(f"{case.case_id}: its interrupted run cannot be continued ({exc}); run from the start",
                              stacklevel=1)
                shutil.rmtree(folder, ignore_errors=True)
                folder.mkdir(parents=True)
                record["summary"] = run_scene(case.scene(), output=folder / TRAJECTORY, device=device,
                                              cache_directory=cache_directory)
            record["status"] = "done"
        except VoxsphError as exc:
            record.update(status="failed", error=str(exc), error_type=type(exc).__name__, exit_code=exc.exit_code)
        except Exception as exc:  # noqa: BLE001  a bug or a device error: recorded, and the sweep goes on
            record.update(status="failed", error=f"{type(exc).__name__}: {exc}", error_type=type(exc).__name__,
                          exit_code=1, traceback=traceback.format_exc())
    record["wall_s"] = time.perf_counter() - started
    record["warnings"] = [str(w.message) for w in caught if not issubclass(w.category, DeprecationWarning)]
    record["finished_at"] = time.time()
    return record


def _base_record(case) -> dict:
    try:
        from distributed import get_worker

        worker = get_worker().name
    except (ImportError, ValueError):
        worker = None
    return {
        "case": case.case_id, "index": case.index, "scene": case.scene_label, "base": str(case.base),
        "values": case.values, "overrides": case.overrides, "run": case.run, "status": None, "error": None,
        "exit_code": 0, "worker": worker, "host": socket.gethostname(), "pid": os.getpid(),
        "cuda_visible_devices": os.environ.get("CUDA_VISIBLE_DEVICES"), "tool_version": __version__,
    }


def lost_record(case, exc: BaseException) -> dict:
    """The record of a case whose task never returned: its worker died (killed, out of memory) or was lost."""
    return dict(_base_record(case), worker=None, status="failed", exit_code=1, wall_s=None,
                error=f"the case's worker was lost ({type(exc).__name__}: {exc}); --retry-failed runs it again",
                error_type=type(exc).__name__)


def statuses(sweep: Sweep, output: Path) -> list:
    """Every case's record on disk, or None for a case that has not finished."""
    adopt_legacy_folders(sweep, output)
    return [read_marker(Path(output) / case.case_id) for case in sweep.cases]


def adopt_legacy_folders(sweep: Sweep, output: Path) -> None:
    """Rename the folders an earlier voxsph named "<scene>-<hash>" to the cases' names with their values, so that
    a sweep run before the names changed is not run again (the hash is the same)."""
    for case in sweep.cases:
        old, new = Path(output) / case.legacy_id, Path(output) / case.case_id
        if case.legacy_id and old != new and old.is_dir() and not new.exists():
            with contextlib.suppress(OSError):  # another process renamed it first
                old.rename(new)


def run_sweep(sweep: Sweep, output, *, scheduler=None, workers=None, device=None, cache_directory=None,
              retry_failed=False, only=None, on_record: Callable[[dict, int, int], None] = lambda r, n, t: None
              ) -> SweepResult:
    """Run every case of `sweep` not finished in `output`; write the summary after each one that ends.

    scheduler: a Dask scheduler address or scheduler file; None starts a local pool (pool.plan_workers with
    `device` and `workers`). only: a list of case indices to run in this process, without Dask (a job-array
    task). on_record(record, finished count, total) is called on the client as each case ends.
    Raises PoolError when the pool cannot start; a failed case is in the result, not raised.
    """
    started = time.perf_counter()
    output = Path(output).resolve()
    output.mkdir(parents=True, exist_ok=True)
    cache_directory = Path(cache_directory).resolve() if cache_directory else None
    wanted = sweep.statistics
    records = {case.case_id: _refreshed(case, output, dict(r, reused=True), wanted)
               for case, r in zip(sweep.cases, statuses(sweep, output)) if finished(r, retry_failed)}
    selected = sweep.cases if only is None else [sweep.cases[i] for i in only]
    pending = [case for case in selected if case.case_id not in records]
    total = len(sweep.cases)

    def ended(case, record):
        records[case.case_id] = record
        # cases other processes finished meanwhile (job-array tasks sharing this output) join the summary too;
        # only the markers not yet known are read, not all of them each time
        for other in sweep.cases:
            if other.case_id not in records:
                found = read_marker(output / other.case_id)
                if finished(found, retry_failed):
                    records[other.case_id] = _refreshed(other, output, dict(found, reused=True), wanted)
        summary.write(sweep, output, _rows(sweep, output, records))
        on_record(record, len(records), total)

    summary.write(sweep, output, _rows(sweep, output, records))
    options = {"cache_directory": cache_directory, "retry_failed": retry_failed, "wanted": wanted}
    if only is not None:
        for case in pending:
            ended(case, run_case(case, output, device=device, **options))
    elif pending:
        slots = None if scheduler else pool.plan_workers(device, workers)
        task_device = device if scheduler else slots[0].device
        with pool.open_client(scheduler, slots) as client:
            _dispatch(client, pending, output, task_device, options, ended)
    rows = _rows(sweep, output, records)
    csv_path, json_path = summary.write(sweep, output, rows)
    # a job-array task answers for its own cases only, not for failures other tasks recorded
    mine = {case.case_id for case in selected}
    failed = [records[r["case"]] for r in rows if r["status"] == "failed" and r["case"] in mine]
    exit_code = (failed[0].get("exit_code") or 1) if failed else 0
    return SweepResult(rows, summary.counts(rows), csv_path, json_path, exit_code, time.perf_counter() - started)


def _dispatch(client, pending, output, device, options, ended) -> None:
    from distributed import KilledWorker, as_completed

    # one task per case; Dask runs them in submission order as workers free up, and re-runs a task whose worker
    # died on another worker (distributed.scheduler.allowed-failures) before giving up on it
    futures = {client.submit(run_case, case, output, device=device, key=f"voxsph-case-{case.case_id}", pure=False,
                             **options): case for case in pending}
    for future in as_completed(futures):
        case = futures[future]
        try:
            record = future.result()
        except KilledWorker as exc:  # its workers died (out of memory, killed) more often than Dask retries
            record = _record_lost(case, output, exc)
        except Exception as exc:  # noqa: BLE001  the task itself never raises: the cluster is gone
            # cancelled futures (a lost scheduler) say nothing about the cases: they stay pending for a re-run
            raise pool.PoolError(f"the Dask cluster stopped answering ({type(exc).__name__}: {exc}); finished "
                                 "cases are kept, run the sweep again for the rest") from None
        ended(case, record)


def _record_lost(case, output: Path, exc: BaseException) -> dict:
    """Mark a case whose workers died as failed, unless a worker still finished it meanwhile."""
    with file_lock(output / LOCKS, case.case_id):
        record = read_marker(output / case.case_id)
        if record is not None:
            return dict(record, reused=False)
        record = lost_record(case, exc)
        (output / case.case_id).mkdir(parents=True, exist_ok=True)
        _write_marker(output / case.case_id, record)
    return dict(record, reused=False)


def _rows(sweep, output, records) -> list:
    return [summary.row(case, records.get(case.case_id), output / case.case_id, sweep.statistics)
            for case in sweep.cases]
