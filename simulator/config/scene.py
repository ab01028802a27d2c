"""A whole scene file: the voxelizer's geometry (voxelizer/scene.py) and the simulator's sections, [physics],
[numerics], [time], [output], the observations (observations.py) and the flows (flows.py), validated as one.

docs/scene-format.md lists every key. Unknown keys, wrong types and impossible values raise SceneError naming
the key and what is allowed; settings that contradict each other are refused the same way (numerics.py).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from foundation import tables
from foundation.errors import SceneError
from foundation.tables import NONNEG, POSITIVE, VEC3, one_of, read_toml
from voxelizer import scene as geometry

from . import flows, numerics, observations


@dataclasses.dataclass(frozen=True, kw_only=True)
class Scene(geometry.Scene):
    """A whole scene file, validated. Units SI: m, s, kg/m³, Pa·s.

    physics, time, output, numerics: the simulator's sections as validated dicts (keys in docs/scene-format.md),
    the derived defaults filled in (numerics.settle_physics). probes, gauges: the [[probe]] and [[gauge]] sections;
    forces: the [forces] section as a dict, or None when the scene asks for no forces. emitters, sinks:
    flows.Emitter and flows.Sink of [[emitter]] and [[sink]].
    """

    physics: dict
    time: dict
    output: dict
    numerics: dict
    probes: tuple = ()
    gauges: tuple = ()
    forces: dict | None = None
    emitters: tuple = ()
    sinks: tuple = ()

    def grid_includes(self) -> tuple:
        """The fluid blocks and the nozzles: a grid fitted to the scene must hold where water enters."""
        return super().grid_includes() + tuple(e.bounds() for e in self.emitters)


_RATIO = (lambda v: POSITIVE[0](v) and 1 < v <= 5,
          "a number above 1 and at most 5 (h = ratio × spacing must reach the nearest lattice neighbours)")

#: [time] settle: "auto" (pipeline/settle.py decides) or the seconds still water settles before t = 0 (0: none)
_SETTLE = (lambda v: v == "auto" or NONNEG[0](v), '"auto" or a number of seconds ≥ 0')

SIMULATOR_SCHEMA = {
    "physics": {"rest_density": (POSITIVE, 1000.0), "viscosity": (NONNEG, 1.0e-3), "gravity": (VEC3, [0.0, -9.81, 0.0]),
                "stiffness": (POSITIVE, None), "sound_speed": (POSITIVE, None),
                "smoothing_ratio": (_RATIO, 2.0), "artificial_viscosity": (NONNEG, 0.05),
                # Monaghan's α against the wall samples (None: artificial_viscosity's): the walls' friction
                "wall_friction": (NONNEG, None),
                "formulation": (one_of(*numerics.FORMULATIONS), "consistent"),
                # None: derived, "continuity" for "consistent" and the paper's "summation" for "muller"
                "density": (one_of(*numerics.DENSITIES), None),
                # δ-SPH's δ; None: derived, DEFAULT_DENSITY_DIFFUSION with "continuity", 0 with "summation"
                "density_diffusion": (NONNEG, None),
                # None: derived, "hydrostatic" with "continuity", "uniform" with "summation" (which recomputes it)
                "initial_density": (one_of(*numerics.INITIAL_DENSITIES), None),
                # particle shifting's A (DualSPHysics' default 2); 0: none
                "shifting": (NONNEG, 0.0)},
    # the neighbour search and the collision against the voxels (numerics.py; first = the default)
    "numerics": {"neighbors": (one_of(*numerics.NEIGHBORS), numerics.NEIGHBORS[0]),
                 "collision": (one_of(*numerics.COLLISIONS), numerics.COLLISIONS[0])},
    "time": {"end": (POSITIVE, 1.0), "output_rate": (POSITIVE, 30.0), "dt": (POSITIVE, None), "cfl": (POSITIVE, 0.8),
             "settle": (_SETTLE, "auto")},
    "output": {"path": (tables.STRING, None)},
}
#: every section of a scene file, in the order docs/scene-format.md gives them
SCHEMA = {**geometry.SCHEMA, **SIMULATOR_SCHEMA, **observations.SCHEMA, **flows.SCHEMA}
ARRAYS = geometry.ARRAYS + ("probe", "gauge", "emitter", "sink")
OBSERVATION_SECTIONS = tuple(observations.SCHEMA)


def scene_from_dict(raw: dict, path, text: str | None = None) -> Scene:
    """Validate parsed scene TOML. path: the scene file (mesh paths are relative to its folder; its stem is the
    default name). text: the scene's TOML text, or None to write it from `raw`. Raises SceneError."""
    where = str(path)
    unknown = sorted(set(raw) - set(SCHEMA))
    if unknown:
        raise SceneError(f"{where}: unknown section '{unknown[0]}'; allowed: {', '.join(SCHEMA)}")
    if "scene" in raw and "object" not in raw and "fluid" not in raw and "emitter" not in raw:
        raise SceneError(f"{where}: needs at least one [[object]], [[fluid]] or [[emitter]]")
    shape = geometry.geometry_from_dict(raw, path)
    for name in ("emitter", "sink"):
        if name in raw and not (isinstance(raw[name], list) and raw[name]):
            raise SceneError(f"{where}: '{name}' must be an array of tables, written [[{name}]]")
    physics = numerics.settle_physics(
        tables.section(raw.get("physics", {}), "physics", SIMULATOR_SCHEMA["physics"], (), where), where)
    time = tables.section(raw.get("time", {}), "time", SIMULATOR_SCHEMA["time"], (), where)
    moving = [n for n, block in enumerate(shape.get("fluid", ()), 1) if any(block.velocity)]
    if time["settle"] != "auto" and time["settle"] > 0 and moving:
        raise SceneError(f"{where}: [time] settle = {time['settle']} lets the water come to rest before t = 0, but "
                         f"[[fluid]] block {moving[0]} starts moving (velocity {list(shape['fluid'][moving[0] - 1].velocity)}"
                         "); allowed with a moving block: settle = 0 or \"auto\" (which settles only still water)")
    return Scene(
        **shape, text=text if text is not None else tables.to_toml(raw),
        emitters=flows.emitters_from(raw, where), sinks=flows.sinks_from(raw, where), physics=physics,
        time=time,
        output=tables.section(raw.get("output", {}), "output", SIMULATOR_SCHEMA["output"], (), where),
        numerics=tables.section(raw.get("numerics", {}), "numerics", SIMULATOR_SCHEMA["numerics"], (), where),
        **observations.observations_from_dict(raw, where),
    )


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
    scene = scene_from_dict(tables.apply_overrides(raw, overrides, SCHEMA, ARRAYS, str(path)), path)
    header = ", ".join(f"{key} = {json.dumps(value)}" for key, value in overrides.items())
    return dataclasses.replace(scene, text=f"# {path.name} with {header}\n{scene.text}")


def override_keys() -> list:
    """Every dotted key an override may set: "section.key", or "object.N.key" / "fluid.N.key" (N from 1)."""
    return tables.override_keys(SCHEMA, ARRAYS)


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
    return observations.observations_from_dict(raw, str(path))


