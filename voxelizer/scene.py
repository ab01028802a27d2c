"""Scene files (TOML): the static objects, the fluid blocks, the constants, the time span, the output.

docs/scene-format.md lists every key. Unknown keys, wrong types and impossible values raise SceneError naming
the key and what is allowed. The voxelizer reads [scene] and [[object]]; the simulator reads the rest.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np

from . import flows
from foundation.errors import InputFileError, SceneError

FLUID_SIDES = ("outside", "inside")
#: points of one [[probe]]: each is a thread of the sampling kernel and a column of its HDF5 dataset
MAX_PROBE_POINTS = 100_000


@dataclasses.dataclass(frozen=True)
class SceneObject:
    """A static mesh placed in the scene.

    mesh: path of the mesh file. transform: 4 × 4, file coordinates to scene coordinates [m] (scale, then rotate
    about x, y, z in that order, then translate). fluid: "outside" for an obstacle, "inside" for a tank whose
    inside holds the fluid (everything outside it is then solid).
    """

    mesh: Path
    transform: tuple
    fluid: str = "outside"
    name: str = ""


@dataclasses.dataclass(frozen=True)
class FluidBlock:
    """An axis-aligned box filled with particles at the scene's spacing. lower, upper [m]; velocity [m/s]."""

    lower: tuple
    upper: tuple
    velocity: tuple = (0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class Probe:
    """Points where pressure, velocity and density are sampled during a run (simulator/observe.py).

    points: ((x, y, z), ...) [m]. rate: samples per simulated second, or None for every step (capped)."""

    name: str
    points: tuple
    rate: float | None = None


@dataclasses.dataclass(frozen=True)
class Gauge:
    """A line along which the free surface is found: from `start` (in the water) towards `end` [m]."""

    name: str
    start: tuple
    end: tuple
    rate: float | None = None


@dataclasses.dataclass(frozen=True)
class Scene:
    """A whole scene file, validated. Units SI: m, s, kg/m³, Pa·s.

    particle_spacing: lattice spacing of the fluid particles [m]; also sets the default voxel size.
    voxel_size: voxel edge [m], or None to derive it from the particle spacing.
    domain: (lower, upper) [m] walls of the simulation, or None to fit the objects and fluid with a margin.
    physics, time, output: the simulator's sections as validated dicts (keys in docs/scene-format.md).
    probes, gauges: the [[probe]] and [[gauge]] sections; forces: the [forces] section as a dict, or None when
    the scene asks for no forces. emitters, sinks: flows.Emitter and flows.Sink of [[emitter]] and [[sink]].
    """

    path: Path
    text: str
    name: str
    particle_spacing: float
    voxel_size: float | None
    domain: tuple | None
    objects: tuple
    fluid: tuple
    physics: dict
    time: dict
    output: dict
    probes: tuple = ()
    gauges: tuple = ()
    forces: dict | None = None
    emitters: tuple = ()
    sinks: tuple = ()

    def default_voxel_size(self) -> float:
        """One voxel per particle spacing: finer grids cost memory without stopping more particles."""
        return self.voxel_size if self.voxel_size is not None else self.particle_spacing


# key: (type check, description of what is allowed, default); None default = optional
_NUMBER = (lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v), "a number")
_POSITIVE = (lambda v: _NUMBER[0](v) and v > 0, "a positive number")
_NONNEG = (lambda v: _NUMBER[0](v) and v >= 0, "a number ≥ 0")
_VEC3 = (lambda v: isinstance(v, list) and len(v) == 3 and all(_NUMBER[0](x) for x in v), "a list of 3 numbers")
_STRING = (lambda v: isinstance(v, str) and v != "", "a non-empty string")
_SCALE = (lambda v: _POSITIVE[0](v) or (_VEC3[0](v) and all(x > 0 for x in v)),
          "a positive number or a list of 3 positive numbers")
_SIDE = (lambda v: v in FLUID_SIDES, "one of " + ", ".join(f'"{s}"' for s in FLUID_SIDES))
#: a scene's name names its default output file (<name>.h5 here): no folders, no control characters
_SCENE_NAME = (lambda v: isinstance(v, str) and 0 < len(v) <= 200 and v not in (".", "..")
               and not any(c in v for c in "/\\") and all(c.isprintable() for c in v),
               "a name of 1-200 printable characters without / or \\ (it names the default output file)")
_RATIO = (lambda v: _NUMBER[0](v) and 1 < v <= 5,
          "a number above 1 and at most 5 (h = ratio × spacing must reach the nearest lattice neighbours)")
_NAME = (lambda v: isinstance(v, str) and re.fullmatch(r"[A-Za-z0-9_.+-]{1,64}", v) is not None,
         "a name of 1-64 letters, digits and _ . + - (it names an HDF5 group)")
_POINTS = (lambda v: isinstance(v, list) and 0 < len(v) <= MAX_PROBE_POINTS and all(_VEC3[0](p) for p in v),
           f"a list of 1 to {MAX_PROBE_POINTS:,} points [x, y, z]")
_LINE = (lambda v: isinstance(v, dict) and set(v) == {"start", "end", "count"} and _VEC3[0](v["start"])
         and _VEC3[0](v["end"]) and isinstance(v["count"], int) and not isinstance(v["count"], bool)
         and 2 <= v["count"] <= MAX_PROBE_POINTS,
         f"a table {{start = [x, y, z], end = [x, y, z], count = N}} with 2 ≤ N ≤ {MAX_PROBE_POINTS:,}")
_PAIR = (lambda v: isinstance(v, list) and len(v) == 2 and all(_POSITIVE[0](x) for x in v),
         "a list of 2 positive numbers [a, b]")
_FACE = (lambda v: v in flows.FACES, "one of " + ", ".join(f'"{f}"' for f in flows.FACES))
_BOX = (lambda v: isinstance(v, dict) and set(v) == {"min", "max"} and _VEC3[0](v["min"]) and _VEC3[0](v["max"])
        and all(a < b for a, b in zip(v["min"], v["max"])), "a table {min = [x, y, z], max = [x, y, z]} with min < max")

#: δ-SPH's δ with the continuity density (Antuono et al. 2010 and DualSPHysics use 0.1): issue 15's numbers,
#: benchmarks/README.md "Density diffusion"
DEFAULT_DENSITY_DIFFUSION = 0.1

SCHEMA = {
    "scene": {"name": (_SCENE_NAME, None), "description": ((lambda v: isinstance(v, str), "a string"), ""),
              "particle_spacing": (_POSITIVE, None), "voxel_size": (_POSITIVE, None), "domain": (_BOX, None)},
    "object": {"name": (_NAME, None), "mesh": (_STRING, None), "scale": (_SCALE, 1.0), "rotate_deg": (_VEC3, [0.0, 0.0, 0.0]),
               "translate": (_VEC3, [0.0, 0.0, 0.0]), "fluid": (_SIDE, "outside")},
    "fluid": {"min": (_VEC3, None), "max": (_VEC3, None), "velocity": (_VEC3, [0.0, 0.0, 0.0])},
    "physics": {"rest_density": (_POSITIVE, 1000.0), "viscosity": (_NONNEG, 1.0e-3), "gravity": (_VEC3, [0.0, -9.81, 0.0]),
                "stiffness": (_POSITIVE, None), "sound_speed": (_POSITIVE, None),
                "smoothing_ratio": (_RATIO, 2.0), "artificial_viscosity": (_NONNEG, 0.05),
                # Monaghan's α against the wall samples (None: artificial_viscosity's): the walls' friction
                "wall_friction": (_NONNEG, None),
                "formulation": ((lambda v: v in ("consistent", "muller"), 'one of "consistent", "muller"'),
                                "consistent"),
                # None: derived, "continuity" for "consistent" and the paper's "summation" for "muller"
                "density": ((lambda v: v in ("summation", "continuity"), 'one of "summation", "continuity"'),
                            None),
                # δ-SPH's δ; None: derived, DEFAULT_DENSITY_DIFFUSION with "continuity", 0 with "summation"
                "density_diffusion": (_NONNEG, None),
                # None: derived, "hydrostatic" with "continuity", "uniform" with "summation" (which recomputes it)
                "initial_density": ((lambda v: v in ("hydrostatic", "uniform"), 'one of "hydrostatic", "uniform"'),
                                    None),
                # particle shifting's A (DualSPHysics' default 2); 0: none
                "shifting": (_NONNEG, 0.0)},
    "time": {"end": (_POSITIVE, 1.0), "output_rate": (_POSITIVE, 30.0), "dt": (_POSITIVE, None), "cfl": (_POSITIVE, 0.8)},
    "output": {"path": (_STRING, None)},
    # observables (simulator/observe.py): rate None = every step, capped
    "probe": {"name": (_NAME, None), "point": (_VEC3, None), "points": (_POINTS, None), "line": (_LINE, None),
              "rate": (_POSITIVE, None)},
    "gauge": {"name": (_NAME, None), "start": (_VEC3, None), "end": (_VEC3, None), "rate": (_POSITIVE, None)},
    "forces": {"rate": (_POSITIVE, None), "about": (_VEC3, None)},
    # where fluid enters and leaves (flows.py): a nozzle, a box or a domain face
    "emitter": {"name": (_NAME, None), "centre": (_VEC3, None), "normal": (_VEC3, None), "radius": (_POSITIVE, None),
                "size": (_PAIR, None), "speed": (_POSITIVE, None), "rate": (_POSITIVE, None),
                "start": (_NONNEG, 0.0), "stop": (_POSITIVE, None)},
    "sink": {"name": (_NAME, None), "min": (_VEC3, None), "max": (_VEC3, None), "face": (_FACE, None)},
}
_REQUIRED = {"scene": ("particle_spacing",), "object": ("mesh",), "fluid": ("min", "max"), "gauge": ("start", "end"),
             "emitter": ("centre", "normal")}
_ARRAYS = ("object", "fluid", "probe", "gauge", "emitter", "sink")  # written [[object]], ...: arrays of tables


def _section(raw, name: str, where: str) -> dict:
    if not isinstance(raw, dict):
        raise SceneError(f"{where}: [{name}] must be a table")
    schema = SCHEMA[name]
    unknown = sorted(set(raw) - set(schema))
    if unknown:
        raise SceneError(f"{where}: unknown key '{unknown[0]}' in [{name}]; allowed: {', '.join(schema)}")
    out = {}
    for key, ((check, allowed), default) in schema.items():
        if key in raw:
            if not check(raw[key]):
                raise SceneError(f"{where}: [{name}] {key} = {raw[key]!r} is not {allowed}")
            out[key] = raw[key]
        elif key in _REQUIRED.get(name, ()):
            raise SceneError(f"{where}: [{name}] needs '{key}' ({allowed})")
        else:
            out[key] = default
    return out


def transform_matrix(scale, rotate_deg, translate) -> np.ndarray:
    """4 × 4: scale, then rotate about x, y, z (degrees, in that order), then translate."""
    s = np.diag(np.append(np.broadcast_to(np.asarray(scale, dtype=np.float64), 3), 1.0))
    r = np.eye(4)
    for axis, angle in enumerate(np.radians(rotate_deg)):
        c, n = math.cos(angle), math.sin(angle)
        b, d = (axis + 1) % 3, (axis + 2) % 3
        rot = np.eye(4)
        rot[b, b], rot[b, d], rot[d, b], rot[d, d] = c, -n, n, c
        r = rot @ r
    t = np.eye(4)
    t[:3, 3] = translate
    return t @ r @ s


def read_toml(path: Path, kind: str, invalid=SceneError) -> tuple:
    """(text, parsed) of a TOML file. Raises InputFileError when it cannot be read, `invalid` when it is not TOML;
    kind names the file in the message ("scene", "sweep")."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise InputFileError(f"{path}: no such {kind} file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path}: cannot read: {exc}") from None
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise invalid(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:  # the reader recurses per level of nested arrays or inline tables
        raise invalid(f"{path}: arrays or tables nested too deeply to read (a {kind} file nests a few levels)") \
            from None


def load_scene(path, overrides: dict | None = None) -> Scene:
    """Read and validate a scene file. Raises InputFileError or SceneError.

    overrides: {dotted key: value} set before validation (`override_keys()` lists the keys; a sweep's cases),
    so an override passes exactly the checks a value written in the file passes. Mesh paths stay relative to
    the file; the scene's `text` is then the whole resolved scene as TOML.
    """
    path = Path(path)
    text, raw = read_toml(path, "scene")
    if not overrides:
        return scene_from_dict(raw, path, text)
    scene = scene_from_dict(apply_overrides(raw, overrides, str(path)), path)
    header = ", ".join(f"{key} = {json.dumps(value)}" for key, value in overrides.items())
    return dataclasses.replace(scene, text=f"# {path.name} with {header}\n{scene.text}")


def override_keys() -> list:
    """Every dotted key an override may set: "section.key", or "object.N.key" / "fluid.N.key" (N from 1)."""
    return [f"{section}.N.{key}" if section in _ARRAYS else f"{section}.{key}"
            for section, schema in SCHEMA.items() for key in schema]


def apply_overrides(raw: dict, overrides: dict, where: str) -> dict:
    """A copy of the parsed TOML `raw` with the dotted keys set. Values are checked later, by scene_from_dict.

    Raises SceneError for a key that names no scene key (the message lists the allowed ones) or a block the
    scene does not have.
    """
    raw = copy.deepcopy(raw)
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        section = parts[0]
        if section in _ARRAYS and len(parts) == 3 and parts[1].isdigit() and parts[2] in SCHEMA[section]:
            entries = raw.get(section)
            count = len(entries) if isinstance(entries, list) else 0
            if not 1 <= int(parts[1]) <= count:
                raise SceneError(f"{where}: '{dotted}' names [[{section}]] {parts[1]}, but the scene has "
                                 f"{count} (numbered from 1)")
            if isinstance(entries[int(parts[1]) - 1], dict):  # else validation names the broken table
                entries[int(parts[1]) - 1][parts[2]] = value
        elif section in SCHEMA and section not in _ARRAYS and len(parts) == 2 and parts[1] in SCHEMA[section]:
            table = raw.setdefault(section, {})
            if isinstance(table, dict):
                table[parts[1]] = value
        else:
            raise SceneError(f"{where}: unknown key '{dotted}'; allowed: {', '.join(override_keys())}")
    return raw


def to_toml(raw: dict) -> str:
    """TOML text of a parsed scene (tables, arrays of tables, inline tables) that tomllib reads back equal."""
    lines = []
    for name, section in raw.items():
        for table in section if name in _ARRAYS else [section]:
            lines += [f"[[{name}]]" if name in _ARRAYS else f"[{name}]"]
            lines += [f"{key} = {_toml_value(value)}" for key, value in table.items()] + [""]
    return "\n".join(lines)


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)  # repr of a float round-trips exactly; inf and nan are TOML too
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # JSON's escapes are a subset of TOML's basic strings
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"no TOML form for {value!r}")


def scene_from_dict(raw: dict, path, text: str | None = None) -> Scene:
    """Validate parsed scene TOML. path: the scene file (mesh paths are relative to its folder; its stem is the
    default name). text: the scene's TOML text, or None to write it from `raw`. Raises SceneError."""
    path = Path(path)
    where = str(path)
    unknown = sorted(set(raw) - set(SCHEMA))
    if unknown:
        raise SceneError(f"{where}: unknown section '{unknown[0]}'; allowed: {', '.join(SCHEMA)}")
    if "scene" not in raw:
        raise SceneError(f"{where}: needs a [scene] table with particle_spacing")
    if "object" not in raw and "fluid" not in raw and "emitter" not in raw:
        raise SceneError(f"{where}: needs at least one [[object]], [[fluid]] or [[emitter]]")
    for name in ("object", "fluid", "emitter", "sink"):
        if name in raw and not (isinstance(raw[name], list) and raw[name]):
            raise SceneError(f"{where}: '{name}' must be an array of tables, written [[{name}]]")
    scene = _section(raw["scene"], "scene", where)
    objects = []
    for n, entry in enumerate(raw.get("object", [])):
        obj = _section(entry, "object", f"{where}: object {n + 1}")
        mesh = (path.parent / obj["mesh"]).resolve()
        if not mesh.is_file():
            raise SceneError(f"{where}: object {n + 1}: mesh '{obj['mesh']}' not found (looked for {mesh})")
        matrix = transform_matrix(obj["scale"], obj["rotate_deg"], obj["translate"])
        objects.append(SceneObject(mesh, tuple(map(tuple, matrix)), obj["fluid"], obj["name"] or ""))
    objects = _name_objects(objects, where)
    blocks = []
    for n, entry in enumerate(raw.get("fluid", [])):
        block = _section(entry, "fluid", f"{where}: fluid {n + 1}")
        if not all(a < b for a, b in zip(block["min"], block["max"])):
            raise SceneError(f"{where}: fluid {n + 1}: min {block['min']} must be below max {block['max']} on every axis")
        blocks.append(FluidBlock(tuple(block["min"]), tuple(block["max"]), tuple(block["velocity"])))
    domain = scene["domain"]
    physics = _section(raw.get("physics", {}), "physics", where)
    if physics["density"] is None:
        # the continuity equation holds a tank at rest within 0.2% of hydrostatic where the summation's free surface
        # packs denser (+2.8%, surface −1.3%: benchmarks/README.md); the paper's formulation keeps the paper's density
        physics["density"] = "summation" if physics["formulation"] == "muller" else "continuity"
    if physics["density"] == "continuity" and physics["formulation"] == "muller":
        raise SceneError(f"{where}: [physics] density = \"continuity\" needs formulation = \"consistent\" (the "
                         "paper's poly6 density has no matching rate); allowed with \"muller\": \"summation\"")
    if physics["density_diffusion"] is None:
        physics["density_diffusion"] = DEFAULT_DENSITY_DIFFUSION if physics["density"] == "continuity" else 0.0
    elif physics["density_diffusion"] > 0 and physics["density"] != "continuity":
        raise SceneError(f"{where}: [physics] density_diffusion = {physics['density_diffusion']} needs density = "
                         "\"continuity\" (it diffuses the integrated density); allowed with \"summation\": 0")
    if physics["initial_density"] is None:
        physics["initial_density"] = "hydrostatic" if physics["density"] == "continuity" else "uniform"
    elif physics["initial_density"] == "hydrostatic" and physics["density"] != "continuity":
        raise SceneError(f"{where}: [physics] initial_density = \"hydrostatic\" needs density = \"continuity\" (the "
                         "summation recomputes the density from the positions); allowed with \"summation\": \"uniform\"")
    return Scene(
        path=path, text=text if text is not None else to_toml(raw), name=scene["name"] or path.stem,
        particle_spacing=float(scene["particle_spacing"]),
        voxel_size=scene["voxel_size"], domain=(tuple(domain["min"]), tuple(domain["max"])) if domain else None,
        objects=tuple(objects), fluid=tuple(blocks),
        emitters=emitters_from(raw, where),
        sinks=tuple(flows.sink_from(_section(e, "sink", f"{where}: sink {n + 1}"), n, where)
                    for n, e in enumerate(raw.get("sink", []))),
        physics=physics, time=_section(raw.get("time", {}), "time", where),
        output=_section(raw.get("output", {}), "output", where),
        **observations_from_dict(raw, where),
    )


def emitters_from(raw: dict, where: str) -> tuple:
    """The [[emitter]] sections of parsed scene TOML, validated (also what a run file's stored scene declares)."""
    return tuple(flows.emitter_from(_section(e, "emitter", f"{where}: emitter {n + 1}"), n, where)
                 for n, e in enumerate(raw.get("emitter", [])))


#: the name of the domain's walls among the objects that feel forces (simulator/observe.py)
DOMAIN_NAME = "domain"


def _name_objects(objects: list, where: str) -> list:
    """Every object gets a unique name: its own, else its mesh file's stem (numbered when stems repeat)."""
    given = [o.name for o in objects if o.name]
    for name in set(given + [DOMAIN_NAME]):
        if given.count(name) > 1 or (name == DOMAIN_NAME and name in given):
            raise SceneError(f"{where}: two [[object]]s are named '{name}'; names must be unique and "
                             f"'{DOMAIN_NAME}' is the domain's walls")
    taken, named = set(given) | {DOMAIN_NAME}, []
    for o in objects:
        name, k = o.name or o.mesh.stem, 1
        while not o.name and name in taken:
            k += 1
            name = f"{o.mesh.stem}_{k}"
        taken.add(name)
        named.append(dataclasses.replace(o, name=name))
    return named


OBSERVATION_SECTIONS = ("probe", "gauge", "forces")


def observations_from_dict(raw: dict, where: str) -> dict:
    """{"probes", "gauges", "forces"} of parsed scene TOML, validated. Raises SceneError."""
    for name in ("probe", "gauge"):
        if name in raw and not (isinstance(raw[name], list) and raw[name]):
            raise SceneError(f"{where}: '{name}' must be an array of tables, written [[{name}]]")
    probes = tuple(_probe(entry, n, where) for n, entry in enumerate(raw.get("probe", [])))
    gauges = tuple(_gauge(entry, n, where) for n, entry in enumerate(raw.get("gauge", [])))
    for kind, items in (("probe", probes), ("gauge", gauges)):
        names = [item.name for item in items]
        twice = sorted({name for name in names if names.count(name) > 1})
        if twice:
            raise SceneError(f"{where}: two [[{kind}]]s are named '{twice[0]}'; each needs its own name")
    forces = _section(raw["forces"], "forces", where) if "forces" in raw else None
    return {"probes": probes, "gauges": gauges, "forces": forces}


def load_observations(path) -> dict:
    """The [[probe]], [[gauge]] and [forces] sections of a TOML file (a scene file, whose other sections are
    ignored, or a file of these alone), as `observations_from_dict` gives them. Raises InputFileError or
    SceneError (also when the file has none of them)."""
    path = Path(path)
    _, raw = read_toml(path, "probes")
    unknown = sorted(set(raw) - set(SCHEMA))
    if unknown:
        raise SceneError(f"{path}: unknown section '{unknown[0]}'; allowed: {', '.join(OBSERVATION_SECTIONS)} "
                         "(and the other scene sections, which are ignored here)")
    if not any(name in raw for name in OBSERVATION_SECTIONS):
        raise SceneError(f"{path}: no [[probe]], [[gauge]] or [forces] section to evaluate")
    return observations_from_dict(raw, str(path))


def object_names(raw: dict) -> list:
    """The names a parsed scene's [[object]]s get (`_name_objects`), without reading their meshes."""
    objects = [SceneObject(Path(str(o.get("mesh", "object"))), (), name=str(o.get("name") or ""))
               for o in raw.get("object", []) if isinstance(o, dict)]
    return [o.name for o in _name_objects(objects, "the run's scene")]


def _probe(entry, n: int, where: str) -> Probe:
    probe = _section(entry, "probe", f"{where}: probe {n + 1}")
    given = [key for key in ("point", "points", "line") if probe[key] is not None]
    if len(given) != 1:
        raise SceneError(f"{where}: probe {n + 1} needs exactly one of 'point', 'points', 'line' "
                         f"({'it has ' + ', '.join(given) if given else 'it has none'})")
    if probe["point"] is not None:
        points = [probe["point"]]
    elif probe["points"] is not None:
        points = probe["points"]
    else:
        line = probe["line"]
        points = np.linspace(line["start"], line["end"], line["count"]).tolist()
    return Probe(probe["name"] or f"probe{n + 1}", tuple(tuple(float(x) for x in p) for p in points), probe["rate"])


def _gauge(entry, n: int, where: str) -> Gauge:
    gauge = _section(entry, "gauge", f"{where}: gauge {n + 1}")
    if gauge["start"] == gauge["end"]:
        raise SceneError(f"{where}: gauge {n + 1}: start and end are the same point {gauge['start']}; a gauge is "
                         "a line from a point in the water towards the air above it")
    return Gauge(gauge["name"] or f"gauge{n + 1}", tuple(map(float, gauge["start"])), tuple(map(float, gauge["end"])),
                 gauge["rate"])
