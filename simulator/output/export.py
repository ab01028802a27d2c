"""`simulate export`: frames of a run as point files for the tools users have: PLY (splashsurf, MeshLab,
trimesh, Blender) or legacy VTK (ParaView, VisIt, meshio). The HDF5 file with its XDMF sidecar stays the main
format; these are copies of single frames.

Both writers are a header plus numpy bytes, so they need no library: per point, position x, y, z [m], velocity
vx, vy, vz [m/s], density [kg/m³] and speed |v| [m/s], float32 as the run stores them.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from foundation.errors import OptionError
from foundation.files import write_atomic

from .runfile import live_rows, open_run, select_frames

FORMATS = ("ply", "vtk")
_PLY_FIELDS = ("x", "y", "z", "vx", "vy", "vz", "density", "speed")


def ply_bytes(frame: dict, comment: str = "") -> bytes:
    """Binary little-endian PLY: one vertex element with the fields above, no faces (a point cloud)."""
    n = len(frame["position"])
    record = np.empty(n, dtype=[(name, "<f4") for name in _PLY_FIELDS])
    for a, axis in enumerate("xyz"):
        record[axis] = frame["position"][:, a]
        record["v" + axis] = frame["velocity"][:, a]
    record["density"] = frame["density"]
    record["speed"] = np.linalg.norm(frame["velocity"], axis=1)
    # the header is ASCII, one item a line: a scene name with other characters or a newline must not break it
    comment = " ".join(comment.encode("ascii", "replace").decode().split())
    header = ["ply", "format binary_little_endian 1.0"] + ([f"comment {comment}"] if comment else [])
    header += [f"element vertex {n}"] + [f"property float {name}" for name in _PLY_FIELDS] + ["end_header", ""]
    return "\n".join(header).encode("ascii") + record.tobytes()


def vtk_bytes(frame: dict, comment: str = "") -> bytes:
    """Legacy VTK (binary, big-endian as the format requires): an unstructured grid of one vertex cell per point
    (rather than POLYDATA, which ParaView reads too but meshio does not)."""
    n = len(frame["position"])
    position = np.asarray(frame["position"], ">f4")
    velocity = np.asarray(frame["velocity"], ">f4")
    cells = np.column_stack([np.ones(n), np.arange(n)]).astype(">i4")  # "1 point, index i" per cell
    title = (comment or "voxsph frame").replace("\n", " ")[:255]  # the format's title is one line, ≤ 256 chars
    vertex = np.ones(n, ">i4")  # VTK_VERTEX
    parts = [f"# vtk DataFile Version 3.0\n{title}\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS {n} float\n".encode(),
             position.tobytes(), f"\nCELLS {n} {2 * n}\n".encode(), cells.tobytes(),
             f"\nCELL_TYPES {n}\n".encode(), vertex.tobytes(),
             f"\nPOINT_DATA {n}\nVECTORS velocity float\n".encode(), velocity.tobytes()]
    for name, values in (("density", frame["density"]), ("speed", np.linalg.norm(frame["velocity"], axis=1))):
        parts += [f"\nSCALARS {name} float 1\nLOOKUP_TABLE default\n".encode(), np.asarray(values, ">f4").tobytes()]
    return b"".join(parts) + b"\n"


def output_paths(output, run_path: Path, indices: list, fmt: str | None,
                 formats: tuple = FORMATS) -> tuple[list[Path], str]:
    """Where each frame goes, and the format (one of `formats`, the first the default). output: a folder (files
    <run stem>_<frame>.<format>) or a pattern with {frame} (or {}), e.g. out/dam_{frame:04d}.ply, whose suffix also
    names the format."""
    text = str(output)
    if "{" in text:
        suffix = Path(text).suffix.lower().lstrip(".")
        if fmt is None:
            fmt = suffix
        if suffix != fmt:
            raise OptionError(f"-o {text}: the pattern ends in .{suffix or '(nothing)'} but the format is {fmt}")
        try:
            paths = [Path(text.replace("{}", "{frame}").format(frame=i)) for i in indices]
        except (KeyError, IndexError, ValueError) as exc:
            raise OptionError(f"-o {text}: a pattern may use only {{frame}} or {{}} (e.g. out/f_{{frame:04d}}.ply)"
                              f": {exc}") from None
        if len(set(paths)) != len(paths):
            raise OptionError(f"-o {text}: the pattern gives every frame the same name; put {{frame}} in it")
    else:
        suffix = Path(text).suffix.lower().lstrip(".")
        if suffix in formats:
            if len(indices) > 1:
                raise OptionError(f"-o {text}: {len(indices)} frames need a folder or a pattern with {{frame}}")
            if fmt is not None and fmt != suffix:
                raise OptionError(f"-o {text}: the file ends in .{suffix} but the format is {fmt}")
            return [Path(text)], suffix
        fmt = fmt or formats[0]
        paths = [Path(text) / f"{Path(run_path).stem}_{i:04d}.{fmt}" for i in indices]
    if fmt not in formats:
        raise OptionError(f"format {fmt!r}: expected one of {', '.join(formats)}")
    return paths, fmt


def export(path, output, *, frame=None, frames=None, fmt=None) -> dict:
    """Write frames of the run at `path` as point files (all frames unless --frame/--frames). Returns a summary
    (points: each file's; particles: the most of them).

    Each file is written under a temporary name and renamed. Raises InputFileError (the run), OptionError
    (frames, format, output).
    """
    started = time.perf_counter()
    if fmt is not None and fmt not in FORMATS:
        raise OptionError(f"format {fmt!r}: expected one of {', '.join(FORMATS)}")
    run = open_run(path)
    indices = select_frames(frame, frames, run.frames, default="all")
    paths, fmt = output_paths(output, run.path, indices, fmt)
    encode = ply_bytes if fmt == "ply" else vtk_bytes
    written, done, points = 0, [], []
    try:
        for index, target in zip(indices, paths):
            frame = run.frame(index)
            live = live_rows(frame["position"])
            points.append(int(live.sum()))
            if not live.all():
                frame = {name: value[live] if isinstance(value, np.ndarray) else value for name, value in frame.items()}
            data = encode(frame, f"voxsph {run.name} frame {index} t = {run.times[index]:.6g} s")
            write_atomic(target, data)
            done.append(target)
            written += len(data)
    except BaseException:  # a damaged frame, a full disk, Ctrl-C: no half export left behind to be taken for whole
        for target in done:
            target.unlink(missing_ok=True)
        raise
    return {"run": str(path), "format": fmt, "frames": indices, "files": [str(p) for p in paths],
            "particles": max(points), "points": points, "bytes": written,
            "wall_s": round(time.perf_counter() - started, 4)}
