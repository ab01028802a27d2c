"""Meshes in, one triangle soup out: load, transform, repair, and union the closed parts with manifold3d.

What could not be closed stays as an open surface (it still becomes boundary); the report says so.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import manifold3d
import numpy as np
import trimesh

from foundation.errors import GeometryError, InputFileError


@dataclasses.dataclass(frozen=True)
class Part:
    """One static object: a mesh file and where it sits in the scene.

    path: mesh file (anything trimesh reads: OBJ, PLY, STL, GLB, OFF, ...).
    transform: 4 × 4 homogeneous matrix from the file's coordinates to the scene's [m].
    fluid_inside: a tank: the mesh's inside is free space and everything around it (up to the container) solid.
    """

    path: Path
    transform: tuple = tuple(map(tuple, np.eye(4)))
    fluid_inside: bool = False


@dataclasses.dataclass(frozen=True)
class Soup:
    """Triangles ready to voxelize, world coordinates [m].

    vertices: float64 (V, 3). faces: int32 (F, 3), consistently wound where the part could be closed.
    report: per part and overall, what repair did and what stays open.
    """

    vertices: np.ndarray
    faces: np.ndarray
    report: dict

    @property
    def bounds(self) -> np.ndarray:
        return np.array([self.vertices.min(axis=0), self.vertices.max(axis=0)])


def read_mesh(path: Path) -> trimesh.Trimesh:
    """Load a mesh file into one Trimesh (a multi-object file is concatenated). Raises InputFileError."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: no such file")
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in trimesh.available_formats():
        raise InputFileError(f"{path}: unknown mesh format '.{suffix}'; readable: "
                             + ", ".join(sorted(trimesh.available_formats())))
    try:
        scene = trimesh.load(path, force="scene", process=False)
    except Exception as exc:  # trimesh raises many kinds; all mean "this file cannot be read"
        # a text format whose bytes are not UTF-8 sends trimesh to an optional encoding detector: its absence
        # ("No module named 'charset_normalizer'") is not the user's problem, the file's bytes are
        why = ("its bytes are not text trimesh can decode (a binary or damaged file?)" if isinstance(exc, ImportError)
               else str(exc))
        raise InputFileError(f"{path}: cannot read as .{suffix}: {why}") from None
    # Geometry only, placed by the file's own scene graph; materials and textures are not needed.
    pieces = []
    for node in scene.graph.nodes_geometry:
        matrix, name = scene.graph[node]
        geom = scene.geometry[name]
        if isinstance(geom, trimesh.Trimesh) and len(geom.faces):
            piece = trimesh.Trimesh(geom.vertices, geom.faces, process=False)
            piece.apply_transform(matrix)
            pieces.append(piece)
    if not pieces:
        raise GeometryError(f"{path}: the file holds no triangles")
    return pieces[0] if len(pieces) == 1 else trimesh.util.concatenate(pieces)


def _clean(mesh: trimesh.Trimesh, name: str) -> tuple[trimesh.Trimesh, dict]:
    """Merge duplicate vertices, drop degenerate faces, make the winding consistent."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    if not np.all(np.isfinite(vertices)):
        bad = int(np.count_nonzero(~np.isfinite(vertices).all(axis=1)))
        raise GeometryError(f"{name}: {bad} vertices have NaN or Inf coordinates")
    before = len(vertices)
    mesh = trimesh.Trimesh(vertices, mesh.faces, process=True)  # merges duplicate vertices
    faces_before = len(mesh.faces)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise GeometryError(f"{name}: every triangle has zero area")
    extent = mesh.bounds[1] - mesh.bounds[0]
    if np.any(extent <= 0.0):
        axis = "xyz"[int(np.argmin(extent))]
        raise GeometryError(f"{name}: the mesh is flat (zero extent along {axis}) and encloses no volume; "
                            "give walls a thickness")
    consistent = bool(mesh.is_winding_consistent)
    if not consistent:
        trimesh.repair.fix_winding(mesh)
    info = {
        "name": name,
        "triangles": int(len(mesh.faces)),
        "merged_vertices": int(before - len(mesh.vertices)),
        "dropped_degenerate_faces": int(faces_before - len(mesh.faces)),
        "watertight": bool(mesh.is_watertight),
        "fixed_winding": not consistent,
        **_edge_counts(mesh),
    }
    if mesh.is_watertight and mesh.volume < 0:
        mesh.invert()  # inside-out closed mesh: flip so normals point out
        info["inverted"] = True
    return mesh, info


def _edge_counts(mesh: trimesh.Trimesh) -> dict:
    """Edges used by one triangle (holes) and by more than two (non-manifold, e.g. pinched)."""
    _, counts = np.unique(mesh.edges_sorted, axis=0, return_counts=True)
    return {"open_edges": int(np.count_nonzero(counts == 1)), "nonmanifold_edges": int(np.count_nonzero(counts > 2))}


def _to_manifold(mesh: trimesh.Trimesh, info: dict):
    """A closed mesh as a manifold, its overlapping shells unioned (their buried faces are not boundary)."""
    solid = manifold3d.Manifold(manifold3d.Mesh64(vert_properties=np.asarray(mesh.vertices, np.float64),
                                                  tri_verts=np.asarray(mesh.faces, np.uint64)))
    if solid.status() != manifold3d.Error.NoError:
        return None
    shells = solid.decompose()
    info["shells"] = len(shells)
    # Outward shells may overlap: union them. Inner shells (sealed voids, negative volume) depend on what
    # encloses them, so a mesh with any is kept as it is; the winding number still decides its inside.
    if len(shells) > 1 and all(shell.volume() > 0 for shell in shells):
        solid = manifold3d.Manifold.batch_boolean(shells, manifold3d.OpType.Add)
        info["unioned_shells"] = True
    return solid


def load_parts(parts: list[Part]) -> list[tuple[Part, trimesh.Trimesh, dict]]:
    """Read, place and clean every part (world coordinates)."""
    loaded = []
    for part in parts:
        mesh = read_mesh(part.path)
        mesh.apply_transform(np.asarray(part.transform, dtype=np.float64))
        mesh, info = _clean(mesh, part.path.name)
        loaded.append((part, mesh, info))
    return loaded


def parts_bounds(loaded) -> np.ndarray:
    """(2, 3) box around all loaded parts [m]."""
    return np.array([np.min([m.bounds[0] for _, m, _ in loaded], axis=0),
                     np.max([m.bounds[1] for _, m, _ in loaded], axis=0)])


def build_soup(loaded, container=None) -> Soup:
    """Union the closed parts with manifold3d, keep the open ones as surfaces.

    container: (lower, upper) box [m] that bounds the solid around tanks (parts with fluid_inside); it should
    reach beyond the grid so that the voxels outside a tank are all solid.
    """
    closed, open_meshes, infos = [], [], []
    for part, mesh, info in loaded:
        solid = _to_manifold(mesh, info) if info["watertight"] else None
        info["closed_solid"] = solid is not None
        if part.fluid_inside:
            if solid is None:
                raise GeometryError(f"{info['name']}: a tank (fluid = \"inside\") must be a closed mesh; "
                                    f"it has {info['open_edges']} open edges")
            if container is None:
                raise ValueError("tanks need a container box")
            lower, upper = (np.asarray(c, dtype=np.float64) for c in container)
            box = manifold3d.Manifold.cube(tuple(upper - lower)).translate(tuple(lower))
            solid = box - solid
            info["tank"] = True
        (closed.append(solid) if solid is not None else open_meshes.append(mesh))
        infos.append(info)

    pieces = []
    if closed:
        union = manifold3d.Manifold.batch_boolean(closed, manifold3d.OpType.Add) if len(closed) > 1 else closed[0]
        out = union.to_mesh64()
        pieces.append((np.asarray(out.vert_properties, np.float64)[:, :3], np.asarray(out.tri_verts, np.int64)))
        if union.volume() <= 0.0:
            raise GeometryError("the closed parts enclose zero volume")
    pieces += [(np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64)) for m in open_meshes]

    vertices, faces, offset = [np.zeros((0, 3))], [np.zeros((0, 3), np.int64)], 0
    for v, f in pieces:
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    report = {
        "parts": infos,
        "closed_parts": len(closed),
        "open_parts": len(open_meshes),
        "open_note": ("open parts are voxelized as surfaces; voxels whose inside/outside the crossings "
                      "cannot decide are counted as 'undecided'") if open_meshes else "",
    }
    return Soup(np.concatenate(vertices), np.concatenate(faces).astype(np.int32), report)
