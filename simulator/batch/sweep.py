"""Sweep files (TOML): one or more base scenes and the parameters to vary; each combination is one case.

docs/sweep-format.md describes the format. Every case is resolved to a full scene (the same validation as a
scene file) and named by a content hash of what determines its result, so the same case always lands in the same
output folder and a re-run of the sweep finds what is already finished. Errors name the sweep file and the key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import re
import warnings
from pathlib import Path

import numpy as np

from foundation.errors import InputFileError, SceneError
from foundation.tables import read_toml

from ..config import Scene, load_scene, override_keys
from ..output import statistics
from . import summary

#: bump when the hashed content changes meaning: every case of every sweep then runs again (2: the calibrated
#: pressure gradient, the CFL default 0.8 and the physics.density key change every result; 3: the sound speed's
#: default 20 √(2gH) and the continuity density by default)
HASH_VERSION = 3
#: the run options' names before they were scene keys ([numerics], issue 20): named in the error a sweep gets
FORMER_RUN_OPTIONS = {"run.neighbors": "numerics.neighbors", "run.collision": "numerics.collision"}
SWEEP_KEYS = ("name", "base", "output")
SECTIONS = ("sweep", "set", "parameters", "statistic")
#: keys of a [[statistic]] table: the summary columns computed from each finished case's run file
STATISTIC_KEYS = ("name", "series", "point", "component", "stat", "window")
RANGE_KEYS = ("start", "stop", "num", "step")
#: a range typo (step = 1e-9) should be an error, not a sweep of a billion cases
MAX_CASES = 100_000


class SweepError(SceneError):
    """A sweep file has an unknown key, an empty list, a bad range, or a case that is not a valid scene."""


@dataclasses.dataclass(frozen=True)
class Case:
    """One run of a sweep.

    index: position in the sweep, from 0 (`simulate batch --case`, a Slurm array's task id).
    case_id: "<scene name>-<varied key>=<value>…-<12 hex digits of the hash>", the name of the case's output
    folder (the values cut to FOLDER_VALUES_CHARACTERS; the hash alone tells cases apart). legacy_id: the name
    voxsph gave it before the values were in it, "<scene name>-<hash>" (runner.py renames such a folder).
    base: the base scene file (absolute path). scene_label: the base as the sweep file writes it.
    values: {parameter: value} of the varied parameters, in the sweep's order (the summary's columns).
    overrides: every scene key the case sets ([set] and [parameters]), as load_scene takes them.
    run: {"neighbors": ..., "collision": ...}, the case's scene's [numerics] (its record, and its hash as before
    they were scene keys).
    """

    index: int
    case_id: str
    base: Path
    scene_label: str
    values: dict
    overrides: dict
    run: dict
    legacy_id: str = ""

    def scene(self) -> Scene:
        """The resolved scene. Raises SceneError or InputFileError if the files changed since the sweep was read."""
        return load_scene(self.base, self.overrides)


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A validated sweep file and its cases.

    output: the [sweep] output folder as written (relative to the current folder), or None for runs/<name>.
    parameters: the varied parameters in file order ("scene" first when there are several bases).
    fixed: the [set] overrides every case shares. merged: combinations dropped because an earlier one resolved
    to the same run (e.g. a stiffness written equal to its default). statistics: the [[statistic]] tables
    (statistics.Statistic), the summary's last columns; they are computed from the runs, not part of the cases.
    """

    path: Path
    text: str
    name: str
    output: Path | None
    parameters: tuple
    fixed: dict
    cases: tuple
    merged: int
    statistics: tuple = ()

    def default_output(self) -> Path:
        return self.output if self.output is not None else Path("runs") / self.name


def allowed_keys() -> list:
    return override_keys()


def _known(name: str) -> bool:
    return re.sub(r"^([a-z_]+)\.\d+\.", r"\1.N.", name) in allowed_keys()


def _flatten(table: dict, prefix: str = ""):
    """(dotted name, value) pairs: `physics.viscosity = [...]` unquoted is a nested table in TOML, and the same as
    `"physics.viscosity" = [...]`. A known key or a range table ends the descent."""
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value and not _known(name) and not set(value) & set(RANGE_KEYS):
            yield from _flatten(value, name + ".")
        else:
            yield name, value


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def expand_range(spec: dict, what: str) -> list:
    """Values of {start, stop, num} (num evenly spaced, both ends included) or {start, stop, step} (start, start +
    step, ... up to stop included). Rounded to 12 significant digits so 0.1 + 0.2 reads 0.3."""
    unknown = sorted(set(spec) - set(RANGE_KEYS))
    if unknown:
        raise SweepError(f"{what}: unknown range key '{unknown[0]}'; a range is {{start, stop, num}} or "
                         "{start, stop, step}")
    if "start" not in spec or "stop" not in spec or ("num" in spec) == ("step" in spec):
        raise SweepError(f"{what}: a range needs start, stop and exactly one of num or step, got {spec}")
    start, stop = spec["start"], spec["stop"]
    if not (_number(start) and _number(stop)):
        raise SweepError(f"{what}: range start and stop must be numbers, got {start!r} and {stop!r}")
    if "num" in spec:
        num = spec["num"]
        if not (isinstance(num, int) and not isinstance(num, bool) and 1 <= num <= MAX_CASES):
            raise SweepError(f"{what}: range num = {num!r} must be an integer from 1 to {MAX_CASES}")
        values = np.linspace(start, stop, num).tolist() if num > 1 else [start]
        integral = False
    else:
        step = spec["step"]
        if not _number(step) or step == 0 or (stop - start) / step < 0:
            raise SweepError(f"{what}: range step = {step!r} must be a non-zero number leading from start "
                             f"{start} to stop {stop}")
        count = math.floor((stop - start) / step * (1 + 1e-12) + 1e-9) + 1
        if count > MAX_CASES:
            raise SweepError(f"{what}: range gives {count:,} values, more than {MAX_CASES:,}")
        values = [start + i * step for i in range(count)]
        integral = all(isinstance(v, int) for v in (start, stop, step))
    return [int(v) if integral else float(f"{v:.12g}") for v in values]


def _values(name: str, spec, what: str) -> list:
    if isinstance(spec, dict):
        return expand_range(spec, what)
    if not isinstance(spec, list):
        raise SweepError(f"{what} = {spec!r}: give a list of values (write [{spec!r}] for one, or put it in [set]) "
                         "or a range {start, stop, num} / {start, stop, step}")
    if not spec:
        raise SweepError(f"{what}: the list of values is empty")
    return list(spec)


def load_sweep(path) -> Sweep:
    """Read a sweep file, check it, and resolve every case. Raises InputFileError or SweepError (exit code 6)."""
    path = Path(path)
    text, raw = read_toml(path, "sweep", SweepError)
    where = str(path)
    unknown = sorted(set(raw) - set(SECTIONS))
    if unknown:
        raise SweepError(f"{where}: unknown section '{unknown[0]}'; allowed: {', '.join(SECTIONS)}")
    head = raw.get("sweep")
    if not isinstance(head, dict) or "base" not in head:
        raise SweepError(f"{where}: needs a [sweep] table with base = \"SCENE.toml\" (or a list of scenes)")
    unknown = sorted(set(head) - set(SWEEP_KEYS))
    if unknown:
        raise SweepError(f"{where}: unknown key '{unknown[0]}' in [sweep]; allowed: {', '.join(SWEEP_KEYS)}")
    labels = head["base"] if isinstance(head["base"], list) else [head["base"]]
    if not labels or not all(isinstance(b, str) and b for b in labels):
        raise SweepError(f"{where}: [sweep] base = {head['base']!r} is not a scene path or a non-empty list of them")
    for key in ("name", "output"):
        if key in head and not (isinstance(head[key], str) and head[key]):
            raise SweepError(f"{where}: [sweep] {key} = {head[key]!r} is not a non-empty string")
    bases = [(label, (path.parent / label).resolve()) for label in labels]
    for label, base in bases:
        if not base.is_file():
            raise InputFileError(f"{where}: [sweep] base '{label}' not found (looked for {base})")
    fixed, varied = {}, {}
    for section, target in (("set", fixed), ("parameters", varied)):
        table = raw.get(section, {})
        if not isinstance(table, dict):
            raise SweepError(f"{where}: [{section}] must be a table")
        for name, value in _flatten(table):
            if name in FORMER_RUN_OPTIONS:
                raise SweepError(f"{where}: [{section}] '{name}' is now the scene key '{FORMER_RUN_OPTIONS[name]}' "
                                 "(a scene's [numerics]): rename it")
            if not _known(name):
                raise SweepError(f"{where}: [{section}] unknown key '{name}'; allowed: {', '.join(allowed_keys())}")
            if name in fixed or name in varied:
                raise SweepError(f"{where}: '{name}' is given in both [set] and [parameters]")
            target[name] = value if section == "set" else _values(name, value, f"{where}: [parameters] {name}")
    parameters = (("scene",) if len(bases) > 1 else ()) + tuple(varied)
    chosen = _statistics(raw.get("statistic"), where, (*summary.CASE_COLUMNS, *parameters, *summary.COLUMNS,
                                                        summary.NOTE_COLUMN))
    count = len(bases) * math.prod(len(v) for v in varied.values())
    if count > MAX_CASES:
        raise SweepError(f"{where}: {count:,} cases, more than {MAX_CASES:,}")
    cases, seen, digests = [], set(), {}
    for (label, base), combo in itertools.product(bases, itertools.product(*varied.values())):
        values = dict(zip(varied, combo))
        settings = {**fixed, **values}
        overrides = dict(settings)
        try:
            scene = load_scene(base, overrides)
        except SceneError as exc:
            shown = ", ".join(f"{k} = {json.dumps(v)}" for k, v in values.items()) or "no parameters"
            raise SweepError(f"{where}: the case {label} with {shown} is not a valid scene: {exc}") from None
        # what the case runs with, recorded and hashed as before [numerics] held it (same ids for same runs)
        run = {"neighbors": scene.numerics["neighbors"], "collision": scene.numerics["collision"]}
        digest = case_hash(scene, run, digests)
        if digest in seen:
            continue
        seen.add(digest)
        name = _folder_part(scene.name)
        legacy = f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', scene.name)}-{digest[:12]}"  # the name before values
        shown = _folder_part("-".join(f"{key.rsplit('.', 1)[-1]}={_short(value)}" for key, value in values.items()
                                      if key != "scene"))[:FOLDER_VALUES_CHARACTERS]
        case_id = f"{name}-{shown}-{digest[:12]}" if shown else f"{name}-{digest[:12]}"
        cases.append(Case(len(cases), case_id, base, label, values, overrides, run, legacy))
    merged = count - len(cases)
    if merged:
        warnings.warn(f"{where}: {merged} of {count} combinations resolve to a run another one already names; "
                      "each is run once", stacklevel=2)
    return Sweep(path, text, head.get("name") or path.stem, Path(head["output"]) if "output" in head else None,
                 parameters, fixed, tuple(cases), merged, chosen)


def _window(value, what: str) -> tuple:
    if not (isinstance(value, list) and len(value) == 2 and _number(value[0])
            and (_number(value[1]) or value[1] == math.inf)):
        raise SweepError(f"{what}: window = {value!r} must be [t0, t1], two numbers of simulated seconds (t1 may "
                         "be inf: to the end)")
    if value[0] >= value[1]:
        raise SweepError(f"{what}: window = {value!r} must have t0 < t1")
    return float(value[0]), float(value[1])


def _statistic(table: dict, what: str) -> statistics.Statistic:
    unknown = sorted(set(table) - set(STATISTIC_KEYS))
    if unknown:
        raise SweepError(f"{what}: unknown key '{unknown[0]}'; allowed: {', '.join(STATISTIC_KEYS)}")
    for key in ("series", "stat"):
        if key not in table:
            raise SweepError(f"{what}: needs {key} = ... (series = \"probes/S1/pressure\", stat = \"peak\")")
    series, stat = table["series"], table["stat"]
    if not isinstance(series, str):
        raise SweepError(f"{what}: series = {series!r} is not a string")
    try:
        pointed, vector = statistics.layout(series)
    except ValueError as exc:
        raise SweepError(f"{what}: series = {series!r}: {exc}") from None
    if stat not in statistics.STATS:
        raise SweepError(f"{what}: stat = {stat!r} is not one of {', '.join(statistics.STATS)}")
    point = table.get("point", 0 if pointed else None)
    if "point" in table and not pointed:
        raise SweepError(f"{what}: point picks one point of a probe; series '{series}' has no points")
    if point is not None and not (isinstance(point, int) and not isinstance(point, bool) and point >= 0):
        raise SweepError(f"{what}: point = {point!r} must be an integer ≥ 0 (the probe's points count from 0)")
    component = table.get("component", "magnitude" if vector else None)
    if "component" in table and not vector:
        raise SweepError(f"{what}: component applies to a vector series (a probe's velocity, a gauge's surface, "
                         f"a force or moment); '{series}' is a scalar")
    if component is not None and component not in statistics.COMPONENTS:
        raise SweepError(f"{what}: component = {component!r} is not one of {', '.join(statistics.COMPONENTS)}")
    window = _window(table["window"], what) if "window" in table else None
    name = table.get("name", statistics.default_name(series, stat, point, component, window))
    if not (isinstance(name, str) and name.strip()):
        raise SweepError(f"{what}: name = {name!r} is not a non-empty string")
    return statistics.Statistic(name, series, stat, point, component, window)


def _statistics(tables, where: str, taken: tuple) -> tuple:
    """The [[statistic]] tables, checked; taken: the summary's other columns, which their names may not repeat."""
    if tables is None:
        return ()
    if not isinstance(tables, list):
        raise SweepError(f"{where}: write each statistic as its own [[statistic]] table (two brackets)")
    found, columns = [], {}
    for n, table in enumerate(tables, 1):
        what = f"{where}: [[statistic]] {n}"
        found.append(_statistic(table, what))
        name = found[-1].name
        if name in columns:
            raise SweepError(f"{what}: the column '{name}' is [[statistic]] {columns[name]}'s already; give one of "
                             "them its own name = \"...\"")
        if name in taken:
            raise SweepError(f"{what}: the column '{name}' is a column of the summary already; give it another "
                             "name = \"...\"")
        columns[name] = n
    return tuple(found)


def _canonical(value):
    """JSON-ready and type-blind: 1 and 1.0 are the same viscosity, (1, 2) and [1, 2] the same vector."""
    if isinstance(value, dict):
        return {k: _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_canonical(v) for v in value]
    if isinstance(value, (int, float, np.floating)) and not isinstance(value, bool):
        return float(value)
    return value


def _observed(scene: Scene) -> dict:
    """What the run samples besides the particles: probes, gauges and forces (with the objects' names, which name
    the forces' groups) change the run file, so a case whose scene gains a probe runs again rather than being
    reused without it. Empty for a scene that samples nothing."""
    observed = {key: [dataclasses.asdict(item) for item in getattr(scene, key, ()) or ()]
                for key in ("probes", "gauges")}
    forces = getattr(scene, "forces", None)
    if forces is not None:
        observed["forces"] = {**forces, "objects": [getattr(o, "name", "") for o in scene.objects]}
    return {key: value for key, value in observed.items() if value}


#: how much of a case's folder name its varied values may take (file systems allow 255 bytes a name)
FOLDER_VALUES_CHARACTERS = 96


def _folder_part(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.=+-]+", "_", text).strip("_")


def _short(value) -> str:
    """A value as a folder name shows it: numbers as %g, lists joined by commas, strings as they are."""
    if isinstance(value, bool) or not isinstance(value, (int, float, list)):
        return str(value)
    if isinstance(value, list):
        return ",".join(_short(v) for v in value)
    return f"{value:g}"


#: [physics] keys that came after the hash did; left out of it while unset (None), so that a sweep run before
#: they existed finds its finished cases
LATER_PHYSICS_KEYS = ("wall_friction",)
#: [time] keys added after sweeps were run, with the default they count only when set to something else
LATER_TIME_DEFAULTS = {"settle": "auto"}


def case_hash(scene: Scene, run: dict, digests: dict | None = None) -> str:
    """Content hash (hex) of what determines a case's result: the resolved scene (defaults filled in, mesh files
    by their bytes, not their paths; what it samples, `_observed`) and the run options. The scene's name and
    description and output paths are left out, and so are a sweep's statistics (computed from the run's file).
    digests: a {path: sha256} memo shared across the cases of one sweep."""
    digests = {} if digests is None else digests
    for obj in scene.objects:
        if obj.mesh not in digests:
            digests[obj.mesh] = hashlib.sha256(obj.mesh.read_bytes()).hexdigest()
    content = {
        "version": HASH_VERSION, "run": run, "particle_spacing": scene.particle_spacing,
        "voxel_size": scene.default_voxel_size(), "domain": scene.domain,
        "objects": [[digests[o.mesh], np.round(np.asarray(o.transform, np.float64), 12), o.fluid] for o in scene.objects],
        "fluid": [[b.lower, b.upper, b.velocity] for b in scene.fluid],
        # keys added after sweeps were run count only when set: a new key's default keeps the old hashes
        "physics": {k: v for k, v in scene.physics.items() if not (k in LATER_PHYSICS_KEYS and v is None)},
        "time": {k: v for k, v in scene.time.items() if not (k in LATER_TIME_DEFAULTS and v == LATER_TIME_DEFAULTS[k])},
    }
    observed = _observed(scene)
    if observed:  # only then: the cases of scenes without probes keep the hashes they had before probes existed
        content["observed"] = observed
    if scene.emitters or scene.sinks:  # only then, likewise (issue 19)
        content["flows"] = [[dataclasses.astuple(e) for e in scene.emitters],
                            [dataclasses.astuple(k) for k in scene.sinks]]
    return hashlib.sha256(json.dumps(_canonical(content), sort_keys=True).encode()).hexdigest()
