"""A scene file's geometry: the static objects, the fluid blocks, the domain and the spacing ([scene],
[[object]], [[fluid]]); the voxelizer needs nothing more.

docs/scene-format.md lists every key. The simulator's sections ([physics], [numerics], [time], [output], the
emitters, sinks, probes and forces) and the loading of a whole scene file are simulator/config/; `voxelize scene`
validates a file with them, so both commands judge a scene file alike (`voxelize show --mesh` reads the geometry
alone: it draws the objects and runs nothing).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from foundation.errors import SceneError
from foundation.tables import BOX, NAME, POSITIVE, STRING, VEC3, one_of, read_toml, section

FLUID_SIDES = ("outside", "inside")
#: the name of the domain's walls among the objects that feel forces (simulator/sph/observe.py)
DOMAIN_NAME = "domain"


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
class Scene:
    """A scene file's geometry, validated. Units SI: m.

    text: the file's TOML (what identifies the scene in a run). particle_spacing: lattice spacing of the fluid
    particles [m]; also sets the default voxel size. voxel_size: voxel edge [m], or None to derive it from the
    particle spacing. domain: (lower, upper) [m] walls of the simulation, or None to fit the objects and fluid
    with a margin. objects: SceneObject; fluid: FluidBlock.
    """

    path: Path
    text: str
    name: str
    particle_spacing: float
    voxel_size: float | None
    domain: tuple | None
    objects: tuple
    fluid: tuple

    def default_voxel_size(self) -> float:
        """One voxel per particle spacing: finer grids cost memory without stopping more particles."""
        return self.voxel_size if self.voxel_size is not None else self.particle_spacing

    def grid_includes(self) -> tuple:
        """(lower, upper) boxes [m] a grid fitted to the scene must hold besides its objects: the fluid blocks
        (the simulator's scene adds its nozzles)."""
        return tuple((b.lower, b.upper) for b in self.fluid)


_SCALE = (lambda v: POSITIVE[0](v) or (VEC3[0](v) and all(x > 0 for x in v)),
          "a positive number or a list of 3 positive numbers")
#: a scene's name names its default output file (<name>.h5 here): no folders, no control characters
_SCENE_NAME = (lambda v: isinstance(v, str) and 0 < len(v) <= 200 and v not in (".", "..")
               and not any(c in v for c in "/\\") and all(c.isprintable() for c in v),
               "a name of 1-200 printable characters without / or \\ (it names the default output file)")

SCHEMA = {
    "scene": {"name": (_SCENE_NAME, None), "description": ((lambda v: isinstance(v, str), "a string"), ""),
              "particle_spacing": (POSITIVE, None), "voxel_size": (POSITIVE, None), "domain": (BOX, None)},
    "object": {"name": (NAME, None), "mesh": (STRING, None), "scale": (_SCALE, 1.0), "rotate_deg": (VEC3, [0.0, 0.0, 0.0]),
               "translate": (VEC3, [0.0, 0.0, 0.0]), "fluid": (one_of(*FLUID_SIDES), "outside")},
    "fluid": {"min": (VEC3, None), "max": (VEC3, None), "velocity": (VEC3, [0.0, 0.0, 0.0])},
}
REQUIRED = {"scene": ("particle_spacing",), "object": ("mesh",), "fluid": ("min", "max")}
ARRAYS = ("object", "fluid")  # written [[object]], [[fluid]]: arrays of tables


def geometry_from_dict(raw: dict, path) -> dict:
    """The geometry's fields of a `Scene` from parsed scene TOML (its other sections are not looked at).
    path: the scene file (mesh paths are relative to its folder; its stem is the default name). Raises SceneError."""
    path = Path(path)
    where = str(path)
    if "scene" not in raw:
        raise SceneError(f"{where}: needs a [scene] table with particle_spacing")
    for name in ARRAYS:
        if name in raw and not (isinstance(raw[name], list) and raw[name]):
            raise SceneError(f"{where}: '{name}' must be an array of tables, written [[{name}]]")
    scene = section(raw["scene"], "scene", SCHEMA["scene"], REQUIRED["scene"], where)
    objects = []
    for n, entry in enumerate(raw.get("object", [])):
        obj = section(entry, "object", SCHEMA["object"], REQUIRED["object"], f"{where}: object {n + 1}")
        mesh = (path.parent / obj["mesh"]).resolve()
        if not mesh.is_file():
            raise SceneError(f"{where}: object {n + 1}: mesh '{obj['mesh']}' not found (looked for {mesh})")
        matrix = transform_matrix(obj["scale"], obj["rotate_deg"], obj["translate"])
        objects.append(SceneObject(mesh, tuple(map(tuple, matrix)), obj["fluid"], obj["name"] or ""))
    objects = _name_objects(objects, where)
    blocks = []
    for n, entry in enumerate(raw.get("fluid", [])):
        block = section(entry, "fluid", SCHEMA["fluid"], REQUIRED["fluid"], f"{where}: fluid {n + 1}")
        if not all(a < b for a, b in zip(block["min"], block["max"])):
            raise SceneError(f"{where}: fluid {n + 1}: min {block['min']} must be below max {block['max']} on every axis")
        blocks.append(FluidBlock(tuple(block["min"]), tuple(block["max"]), tuple(block["velocity"])))
    domain = scene["domain"]
    return {"path": path, "name": scene["name"] or path.stem, "particle_spacing": float(scene["particle_spacing"]),
            "voxel_size": scene["voxel_size"], "domain": (tuple(domain["min"]), tuple(domain["max"])) if domain else None,
            "objects": tuple(objects), "fluid": tuple(blocks)}


def load_geometry(path) -> Scene:
    """A scene file's geometry alone, for a caller that voxelizes and simulates nothing: the other sections are
    not looked at (simulator.config.load_scene validates the whole file). Raises InputFileError or SceneError."""
    text, raw = read_toml(Path(path), "scene")
    return Scene(text=text, **geometry_from_dict(raw, path))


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


def object_names(raw: dict) -> list:
    """The names a parsed scene's [[object]]s get (`_name_objects`), without reading their meshes."""
    objects = [SceneObject(Path(str(o.get("mesh", "object"))), (), name=str(o.get("name") or ""))
               for o in raw.get("object", []) if isinstance(o, dict)]
    return [o.name for o in _name_objects(objects, "the run's scene")]
