"""`voxelize show`: one picture of a .vox file: three projections, a slice, the enclosed free regions, counts.

The enclosed free regions are what only the refinement finds: free voxels that no path of free voxels joins to
the grid's border (sealed voids, a closed tank's inside). The six depth maps of the paper alone fill them.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.patches import Patch

from foundation import picture
from foundation.errors import OptionError

from . import fileformat
from .grid import VoxelGrid

DEFAULT_SIZE = (1500, 900)
#: slice categories and their colours: free, interior solid, boundary, enclosed free (cavity)
SLICE_COLOURS = ("#ffffff", "#9ecae1", "#08519c", "#fd8d3c")
OUTLINE_COLOUR = "#e31a1c"
#: 26-connectivity for free voxels: a particle may step diagonally, so a region is sealed only if no diagonal
#: step leaves it (the conservative shell leaves no such gap)
FREE_CONNECTIVITY = np.ones((3, 3, 3), bool)


def enclosed_free_regions(grid: VoxelGrid, solid: np.ndarray | None = None) -> tuple[np.ndarray, list[int]]:
    """Label free voxels not 26-connected to the grid's border.

    Returns labels, int32 (nx, ny, nz): 0 outside any enclosed region, 1..n per region, largest first; and the
    regions' voxel counts in the same order.
    """
    from scipy import ndimage

    free = ~(grid.solid() if solid is None else solid)
    labels, count = ndimage.label(free, structure=FREE_CONNECTIVITY)
    border = np.zeros(free.shape, bool)
    border[[0, -1], :, :] = border[:, [0, -1], :] = border[:, :, [0, -1]] = True
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    sizes[np.unique(labels[border])] = 0  # reaches the border
    sizes[0] = 0  # label 0 is the solid, whether or not it touches the border
    order = [int(n) for n in np.argsort(-sizes, kind="stable") if sizes[n] > 0]
    relabel = np.zeros(count + 1, np.int32)
    relabel[order] = np.arange(1, len(order) + 1, dtype=np.int32)
    return relabel[labels], [int(sizes[n]) for n in order]


def slice_index(text: str | None, n: int, axis: int) -> int:
    """--slice: an integer is a voxel index (0..n-1), a number with a point a fraction of the extent (0..1)."""
    name = picture.AXIS_NAMES[axis]
    if text is None:
        return n // 2
    try:
        index = int(text) if text.strip().lstrip("-").isdigit() else round(float(text) * (n - 1))
        fraction = "." in text or "e" in text.lower()
    except (ValueError, OverflowError):  # "abc", or "inf" (no voxel index)
        raise OptionError(f"--slice {text!r}: expected a voxel index 0-{n - 1} or a fraction 0.0-1.0") from None
    if fraction and not 0.0 <= float(text) <= 1.0:
        raise OptionError(f"--slice {text}: a fraction must lie in 0.0-1.0")
    if not 0 <= index < n:
        raise OptionError(f"--slice {text}: the grid has {n} voxels along {name} (index 0-{n - 1}, or a fraction 0.0-1.0)")
    return index


def outline_mesh(path):
    """The geometry to outline over the slice: a mesh file, or a scene's objects placed as the scene says."""
    import trimesh

    from .geometry import read_mesh
    from .scene import load_geometry

    path = Path(path)
    if path.suffix.lower() == ".toml":
        meshes = [read_mesh(o.mesh).apply_transform(np.asarray(o.transform)) for o in load_geometry(path).objects]
        if not meshes:
            raise OptionError(f"--mesh {path}: the scene has no [[object]] to outline; give a mesh file or a scene "
                              "with objects")
        return trimesh.util.concatenate(meshes)
    return read_mesh(path)


def mesh_section(mesh, grid: VoxelGrid, axis: int, index: int) -> np.ndarray:
    """Segments where the plane through slice `index`'s voxel centres cuts `mesh`, in the view's (u, v) world
    coordinates, (S, 2, 2)."""
    import trimesh

    normal = np.eye(3)[axis]
    origin = normal * (grid.origin[axis] + (index + 0.5) * grid.voxel_size)
    segments = trimesh.intersections.mesh_plane(mesh, normal, origin)
    return np.asarray(segments).reshape(-1, 2, 3)[:, :, list(picture.PLANE_AXES[axis])]


def _extent(grid: VoxelGrid, axis: int) -> list[float]:
    u, v = picture.PLANE_AXES[axis]
    lo, d, n = grid.origin, grid.voxel_size, grid.shape
    return [lo[u], lo[u] + n[u] * d, lo[v], lo[v] + n[v] * d]


def _label_axes(ax, axis: int, title: str) -> None:
    u, v = picture.PLANE_AXES[axis]
    ax.set_title(title, fontsize=9)
    ax.set_xlabel(f"{picture.AXIS_NAMES[u]} [m]", fontsize=8)
    ax.set_ylabel(f"{picture.AXIS_NAMES[v]} [m]", fontsize=8)
    ax.tick_params(labelsize=7)


def draw(grid: VoxelGrid, solid: np.ndarray, labels: np.ndarray, summary: dict, *, axis: int, index: int, size,
         segments=None):
    """The picture's pixels, uint8 (H, W, 3): projections along x, y, z; the slice; the enclosed regions; counts.
    solid: grid.solid(), computed once by the caller (a whole-volume pass)."""
    fig = picture.figure(size)
    panels = fig.subplots(2, 3)
    for a in range(3):
        ax = panels[0, a]
        image = ax.imshow(picture.to_plane(solid, a).sum(axis=0), origin="lower", extent=_extent(grid, a),
                          cmap="viridis", interpolation="nearest")
        fig.colorbar(image, ax=ax, shrink=0.8).ax.tick_params(labelsize=7)
        _label_axes(ax, a, f"solid voxels along {picture.AXIS_NAMES[a]}")

    ax = panels[1, 0]
    boundary, interior, enclosed = (picture.to_plane(a, axis)[index] for a in (grid.boundary, grid.interior, labels))
    plane = np.where(boundary, 2, np.where(interior, 1, np.where(enclosed > 0, 3, 0)))  # one slice, not the volume
    ax.imshow(plane, origin="lower", extent=_extent(grid, axis), cmap=ListedColormap(SLICE_COLOURS), vmin=0, vmax=3,
              interpolation="nearest")
    handles = [Patch(color=c, label=n) for c, n in zip(SLICE_COLOURS[1:], ("interior", "boundary", "enclosed free"))]
    if segments is not None and len(segments):
        from matplotlib.collections import LineCollection

        ax.add_collection(LineCollection(segments, colors=OUTLINE_COLOUR, linewidths=0.8))
        handles.append(Patch(color=OUTLINE_COLOUR, label="mesh section"))
    ax.legend(handles=handles, fontsize=6, loc="upper right", framealpha=0.8)
    _label_axes(ax, axis, f"slice {picture.AXIS_NAMES[axis]} = {index} ({summary['slice']['world']:.4g} m)")

    ax = panels[1, 1]
    ax.imshow(np.ma.masked_equal(picture.to_plane(grid.boundary, axis).any(axis=0), 0), origin="lower",
              extent=_extent(grid, axis), cmap=ListedColormap(["#bbbbbb"]), alpha=0.35, interpolation="nearest")
    regions = picture.to_plane(labels > 0, axis).sum(axis=0)
    if regions.any():
        image = ax.imshow(np.ma.masked_equal(regions, 0), origin="lower", extent=_extent(grid, axis), cmap="Oranges",
                          vmin=0, interpolation="nearest")
        fig.colorbar(image, ax=ax, shrink=0.8).ax.tick_params(labelsize=7)
    found = summary["enclosed_regions"]
    _label_axes(ax, axis, f"enclosed free regions along {picture.AXIS_NAMES[axis]}: {found}"
                if found else "enclosed free regions: none")

    ax = panels[1, 2]
    ax.axis("off")
    ax.text(0.0, 1.0, _describe(summary), va="top", ha="left", fontsize=8, family="monospace", transform=ax.transAxes)
    return picture.pixels(fig)


def _describe(s: dict) -> str:
    regions = s["enclosed_region_voxels"]
    listed = ", ".join(f"{n:,}" for n in regions[:6]) + (", ..." if len(regions) > 6 else "")
    return "\n".join([
        Path(s["path"]).name,
        f"grid {'×'.join(map(str, s['shape']))}, voxel {s['voxel_size']:.4g} m",
        f"voxels        {s['voxels']:>12,}",
        f"boundary      {s['boundary_voxels']:>12,}",
        f"solid         {s['solid_voxels']:>12,}",
        f"free          {s['free_voxels']:>12,}",
        f"enclosed free {s['enclosed_free_voxels']:>12,}",
        f"  in {s['enclosed_regions']} regions" + (f": {listed}" if regions else ""),
        f"method {s.get('method')}",
        f"mesh section: {s['mesh_section_segments']:,} segments" if s.get("mesh") else "mesh section: none (--mesh)",
    ])


def show(path, output, *, mesh=None, axis="z", slice_at=None, size=DEFAULT_SIZE) -> dict:
    """Draw the .vox file at `path` into the PNG `output`. Returns the summary (counts, regions, where).

    mesh: a mesh or scene file whose section is drawn over the slice. Raises InputFileError, VoxFileError,
    SceneError, GeometryError (the mesh), OptionError (axis, slice, size, output type).
    """
    started = time.perf_counter()
    output = Path(output)
    if picture.check_image_output(output) != ".png":
        raise OptionError(f"{output}: voxelize show writes a PNG (.png)")
    axis_index = picture.parse_axis(axis)
    grid = fileformat.load(path)
    index = slice_index(slice_at, grid.shape[axis_index], axis_index)
    solid_mask = grid.solid()
    labels, regions = enclosed_free_regions(grid, solid_mask)
    segments = mesh_section(outline_mesh(mesh), grid, axis_index, index) if mesh else None
    solid = int(np.count_nonzero(solid_mask))
    summary = {
        "path": str(path), "output": str(output), "size": list(size), "shape": list(grid.shape),
        "origin": list(grid.origin), "voxel_size": grid.voxel_size, "method": grid.meta.get("method"),
        "scene_key": grid.meta.get("scene_key"), "voxels": grid.spec.count,
        "boundary_voxels": int(np.count_nonzero(grid.boundary)), "solid_voxels": solid,
        "free_voxels": grid.spec.count - solid, "enclosed_regions": len(regions),
        "enclosed_free_voxels": int(sum(regions)), "enclosed_region_voxels": regions,
        "slice": {"axis": axis, "index": index,
                  "world": grid.origin[axis_index] + (index + 0.5) * grid.voxel_size},
        "mesh": str(mesh) if mesh else None,
        "mesh_section_segments": 0 if segments is None else int(len(segments)),
    }
    image = draw(grid, solid_mask, labels, summary, axis=axis_index, index=index, size=size, segments=segments)
    summary["file_bytes"] = picture.write_images(output, [image])
    summary["wall_s"] = round(time.perf_counter() - started, 4)
    return summary
