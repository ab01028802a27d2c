"""Triangle meshes as files for the tools users have: PLY (Blender, MeshLab, trimesh), OBJ (every 3D program),
legacy VTK (ParaView, VisIt, meshio). Used by `simulate surface` (the fluid's surface, with normals and the
speed interpolated onto it) and `simulate export --obstacles` (the scene's meshes as placed).

Each writer is a header plus numpy bytes (OBJ: text), so none needs a library, as export.py's point files.
A mesh is (vertices (V, 3), triangles (T, 3) int, point fields {name: (V,) or (V, 3)}); a field named
"normals" is written as the format's normals, the others as scalars (PLY, VTK; OBJ has no scalars).
"""

from __future__ import annotations

import io

import numpy as np

FORMATS = ("ply", "obj", "vtk")


def _one_line(comment: str) -> str:
    # a header is ASCII, one item a line: a scene name with other characters or a newline must not break it
    return " ".join(comment.encode("ascii", "replace").decode().split())


def ply_bytes(vertices, triangles, fields: dict, comment: str = "") -> bytes:
    """Binary little-endian PLY: a vertex element (x y z, nx ny nz for normals, then the scalar fields) and a
    face element of vertex index lists."""
    n = len(vertices)
    columns = {"x y z": np.asarray(vertices, "<f4").reshape(n, 3)}
    if "normals" in fields:
        columns["nx ny nz"] = np.asarray(fields["normals"], "<f4").reshape(n, 3)
    columns.update({name: np.asarray(v, "<f4").reshape(n, 1) for name, v in fields.items() if name != "normals"})
    flat = [name for group in columns for name in group.split()]
    record = np.empty(n, dtype=[(name, "<f4") for name in flat])
    for group, values in columns.items():
        for k, name in enumerate(group.split()):
            record[name] = values[:, k]
    faces = np.empty(len(triangles), dtype=[("count", "u1"), ("index", "<i4", (3,))])
    faces["count"] = 3
    faces["index"] = np.asarray(triangles, "<i4").reshape(-1, 3)
    comment = _one_line(comment)
    header = ["ply", "format binary_little_endian 1.0"] + ([f"comment {comment}"] if comment else [])
    header += [f"element vertex {n}"] + [f"property float {name}" for name in flat]
    header += [f"element face {len(triangles)}", "property list uchar int vertex_indices", "end_header", ""]
    return "\n".join(header).encode("ascii") + record.tobytes() + faces.tobytes()


def obj_bytes(vertices, triangles, fields: dict, comment: str = "") -> bytes:
    """Wavefront OBJ: v lines, vn lines for normals, faces 1-based (v//vn where there are normals)."""
    out = io.StringIO()
    if comment:
        out.write(f"# {_one_line(comment)}\n")
    np.savetxt(out, np.asarray(vertices, float), fmt="v %.7g %.7g %.7g")
    faces = np.asarray(triangles, np.int64).reshape(-1, 3) + 1
    if "normals" in fields:
        np.savetxt(out, np.asarray(fields["normals"], float), fmt="vn %.5g %.5g %.5g")
        np.savetxt(out, np.repeat(faces, 2, axis=1), fmt="f %d//%d %d//%d %d//%d")
    else:
        np.savetxt(out, faces, fmt="f %d %d %d")
    return out.getvalue().encode("ascii")


def vtk_bytes(vertices, triangles, fields: dict, comment: str = "") -> bytes:
    """Legacy VTK (binary, big-endian as the format requires): an unstructured grid of triangle cells, normals
    as VECTORS and the other fields as SCALARS (an unstructured grid rather than POLYDATA, and VECTORS rather
    than NORMALS: meshio reads those; ParaView reads either)."""
    n, t = len(vertices), len(triangles)
    cells = np.column_stack([np.full(t, 3), np.asarray(triangles).reshape(-1, 3)]).astype(">i4")
    title = (_one_line(comment) or "voxsph mesh")[:255]  # the title is one line of at most 256 characters
    parts = [f"# vtk DataFile Version 3.0\n{title}\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS {n} float\n".encode(),
             np.asarray(vertices, ">f4").tobytes(), f"\nCELLS {t} {4 * t}\n".encode(), cells.tobytes(),
             f"\nCELL_TYPES {t}\n".encode(), np.full(t, 5, ">i4").tobytes()]  # 5: VTK_TRIANGLE
    if fields:
        parts.append(f"\nPOINT_DATA {n}".encode())
    for name, values in fields.items():
        if name == "normals":
            parts += [b"\nVECTORS normals float\n", np.asarray(values, ">f4").tobytes()]
        else:
            parts += [f"\nSCALARS {name} float 1\nLOOKUP_TABLE default\n".encode(), np.asarray(values, ">f4").tobytes()]
    return b"".join(parts) + b"\n"


ENCODERS = {"ply": ply_bytes, "obj": obj_bytes, "vtk": vtk_bytes}
