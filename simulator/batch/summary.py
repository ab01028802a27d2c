"""The sweep summary: one row per case (parameters, status, timing, accuracy, the sweep's statistics), as CSV
and JSON.

Both files are rewritten atomically after every case that ends, so an interrupted sweep still has a summary
(its unfinished cases read "pending"). Rows derive from the cases' records (their case.json), nothing else.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from foundation.files import write_atomic

CSV_NAME = "summary.csv"
JSON_NAME = "summary.json"
STATUSES = ("done", "failed", "pending")
#: the first columns, before the parameters
CASE_COLUMNS = ("index", "case", "scene")
#: after the case's own columns and its parameters; docs/sweep-format.md says what each holds
COLUMNS = ("status", "reused", "wall_s", "steps", "steps_per_s", "particle_steps_per_s", "particles", "frames",
           "max_density_error", "max_compression", "max_expansion", "inside_solid", "rescued", "wall_contacts", "removed_inside_solid", "removed_outside_domain",
           "settled_s", "vox_from_cache", "device", "worker", "output", "error")
#: after the statistics' columns (a sweep with [[statistic]] tables only): why a statistic's cell is empty
NOTE_COLUMN = "statistics_note"


def row(case, record: dict | None, folder: Path, statistics=()) -> dict:
    """The summary row of `case`; record: its case.json (plus "reused"), or None while it has not ended.
    statistics: the sweep's (statistics.Statistic); their values come from the record's "statistics", where
    computed for the same spec (simulator/batch/runner.py keeps them current)."""
    out = {**dict(zip(CASE_COLUMNS, (case.index, case.case_id, case.scene_label))), **case.values}
    record = record or {}
    run = record.get("summary") or {}
    removed = run.get("removed_particles") or {}
    out.update({
        "status": record.get("status", "pending"), "reused": record.get("reused", False),
        "wall_s": record.get("wall_s"), "steps": run.get("steps"), "steps_per_s": run.get("steps_per_s"),
        "particle_steps_per_s": run.get("particle_steps_per_s"), "particles": run.get("particles"),
        "frames": run.get("frames_written"), "max_density_error": run.get("max_density_error"),
        "max_compression": run.get("max_compression"), "max_expansion": run.get("max_expansion"),
        "inside_solid": run.get("inside_solid"), "rescued": run.get("rescued"), "wall_contacts": run.get("wall_contacts"),
        "removed_inside_solid": removed.get("inside_solid"), "removed_outside_domain": removed.get("outside_domain"),
        # 0 for a case that did not settle (or ran before settling existed: a reused tank's case ran unsettled)
        "settled_s": run.get("settled_s", 0.0) if run else None,
        "vox_from_cache": run.get("vox_from_cache"), "device": run.get("device"), "worker": record.get("worker"),
        "output": run.get("output") or (str(folder) if record else None), "error": record.get("error"),
    })
    if statistics:
        stored, notes = record.get("statistics") or {}, []
        for s in statistics:
            entry = stored.get(s.name) or {}
            current = entry.get("spec") == s.spec()
            out[s.name] = entry.get("value") if current else None
            if current and entry.get("note"):
                notes.append(f"{s.name}: {entry['note']}")
        out[NOTE_COLUMN] = "; ".join(notes) or None
    return out


def counts(rows: list) -> dict:
    tally = {status: sum(r["status"] == status for r in rows) for status in STATUSES}
    return dict(cases=len(rows), reused=sum(bool(r["reused"]) for r in rows), **tally)


def write(sweep, output: Path, rows: list) -> tuple:
    """Write summary.csv and summary.json into `output`. Returns their paths."""
    output = Path(output)
    statistics = [s.name for s in sweep.statistics]
    columns = [*CASE_COLUMNS, *[p for p in sweep.parameters if p != "scene"], *COLUMNS,
               *((*statistics, NOTE_COLUMN) if statistics else ())]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for r in rows:
        # vectors (gravity, a fluid block's corner) as JSON, so the cell reads back with json.loads
        writer.writerow({k: json.dumps(v) if isinstance(v, (list, dict)) else ("" if v is None else v)
                         for k, v in r.items()})
    document = {
        "sweep": str(sweep.path), "name": sweep.name, "output": str(output), "parameters": list(sweep.parameters),
        "fixed": sweep.fixed, "statistics": [{"name": s.name, **s.spec()} for s in sweep.statistics],
        "counts": counts(rows), "cases": rows, "sweep_text": sweep.text,
    }
    csv_path, json_path = output / CSV_NAME, output / JSON_NAME
    write_atomic(csv_path, text.getvalue().encode())
    write_atomic(json_path, (json.dumps(document, indent=2) + "\n").encode())
    return csv_path, json_path
