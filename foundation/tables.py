"""TOML files of tables checked against a schema: the scene files' and the sweep files' plumbing.

A schema is {section: {key: ((check, what is allowed), default)}}; a default of None makes the key optional.
The voxelizer's scene geometry (voxelizer/scene.py) and the simulator's sections (simulator/config/) each write
their schema with these checks; unknown keys, wrong types and impossible values raise SceneError naming the key
and what is allowed.
"""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from pathlib import Path

from .errors import InputFileError, SceneError

# (type check, description of what is allowed)
NUMBER = (lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v), "a number")
POSITIVE = (lambda v: NUMBER[0](v) and v > 0, "a positive number")
NONNEG = (lambda v: NUMBER[0](v) and v >= 0, "a number ≥ 0")
VEC3 = (lambda v: isinstance(v, list) and len(v) == 3 and all(NUMBER[0](x) for x in v), "a list of 3 numbers")
STRING = (lambda v: isinstance(v, str) and v != "", "a non-empty string")
#: an object's, an observation's or a nozzle's name: it names an HDF5 group
NAME = (lambda v: isinstance(v, str) and re.fullmatch(r"[A-Za-z0-9_.+-]{1,64}", v) is not None,
        "a name of 1-64 letters, digits and _ . + - (it names an HDF5 group)")
BOX = (lambda v: isinstance(v, dict) and set(v) == {"min", "max"} and VEC3[0](v["min"]) and VEC3[0](v["max"])
       and all(a < b for a, b in zip(v["min"], v["max"])), "a table {min = [x, y, z], max = [x, y, z]} with min < max")


def one_of(*choices: str) -> tuple:
    """The check of a key that takes one of `choices` (strings)."""
    return (lambda v: v in choices, "one of " + ", ".join(f'"{c}"' for c in choices))


def section(raw, name: str, schema: dict, required: tuple, where: str) -> dict:
    """The table `raw` of section `name` checked against `schema` (its keys), defaults filled in."""
    if not isinstance(raw, dict):
        raise SceneError(f"{where}: [{name}] must be a table")
    unknown = sorted(set(raw) - set(schema))
    if unknown:
        raise SceneError(f"{where}: unknown key '{unknown[0]}' in [{name}]; allowed: {', '.join(schema)}")
    out = {}
    for key, ((check, allowed), default) in schema.items():
        if key in raw:
            if not check(raw[key]):
                raise SceneError(f"{where}: [{name}] {key} = {raw[key]!r} is not {allowed}")
            out[key] = raw[key]
        elif key in required:
            raise SceneError(f"{where}: [{name}] needs '{key}' ({allowed})")
        else:
            out[key] = default
    return out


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


def override_keys(schema: dict, arrays: tuple) -> list:
    """Every dotted key an override may set: "section.key", or "array.N.key" for arrays of tables (N from 1)."""
    return [f"{name}.N.{key}" if name in arrays else f"{name}.{key}" for name, keys in schema.items() for key in keys]


def apply_overrides(raw: dict, overrides: dict, schema: dict, arrays: tuple, where: str) -> dict:
    """A copy of the parsed TOML `raw` with the dotted keys set. Values are checked later, with the file's.

    Raises SceneError for a key that names no schema key (the message lists the allowed ones) or an entry of an
    array of tables the file does not have.
    """
    raw = copy.deepcopy(raw)
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        name = parts[0]
        if name in arrays and len(parts) == 3 and parts[1].isdigit() and parts[2] in schema[name]:
            entries = raw.get(name)
            count = len(entries) if isinstance(entries, list) else 0
            if not 1 <= int(parts[1]) <= count:
                raise SceneError(f"{where}: '{dotted}' names [[{name}]] {parts[1]}, but the scene has "
                                 f"{count} (numbered from 1)")
            if isinstance(entries[int(parts[1]) - 1], dict):  # else validation names the broken table
                entries[int(parts[1]) - 1][parts[2]] = value
        elif name in schema and name not in arrays and len(parts) == 2 and parts[1] in schema[name]:
            table = raw.setdefault(name, {})
            if isinstance(table, dict):
                table[parts[1]] = value
        else:
            raise SceneError(f"{where}: unknown key '{dotted}'; allowed: {', '.join(override_keys(schema, arrays))}")
    return raw


def to_toml(raw: dict) -> str:
    """TOML text of parsed TOML (tables, arrays of tables, inline tables) that tomllib reads back equal."""
    lines = []
    for name, table in raw.items():
        array = isinstance(table, list) and all(isinstance(t, dict) for t in table)
        for entry in table if array else [table]:
            lines += [f"[[{name}]]" if array else f"[{name}]"]
            lines += [f"{key} = {_toml_value(value)}" for key, value in entry.items()] + [""]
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
