"""`simulate render`: frames of a run as pictures: particles coloured by speed or density error over the scene's
boundary, one PNG or a movie (GIF, MP4) with one colour scale for every frame.

Drawn with matplotlib offscreen (Agg): a point splat per particle, sorted far to near, so nearer particles cover
farther ones. The boundary is the run's voxel file (the one it names, else the cache entry of its key): the solid
voxels' projection in views along an axis, the surface voxels as grey points in the iso view. Without the voxel
file only the domain box is drawn, and the picture says so.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize

from foundation import picture
from foundation.errors import OptionError

from ..sph.params import pressure
from .runfile import domain_box, find_voxel_file, live_rows, open_run, select_frames

DEFAULT_SIZE = (1000, 700)
VIEWS = ("x", "y", "z", "iso")
#: what colours the particles: (label, colour map); the density error is symmetric about 0, hence a diverging map
COLOURS = {"speed": ("speed |v| [m/s]", "viridis"), "density": ("density error (ρ − ρ0)/ρ0 [%]", "coolwarm"),
           "pressure": ("pressure p = k (ρ − ρ0), ≥ 0 [Pa]", "viridis")}
BOUNDARY_RGBA = (0.45, 0.45, 0.45, 0.35)
MAX_BOUNDARY_POINTS = 60_000  # iso view: more surface voxels than this are thinned (they only give the shape)


def colour_values(frame: dict, quantity: str, rest_density: float, stiffness: float = 0.0) -> np.ndarray:
    if quantity == "speed":
        return np.linalg.norm(frame["velocity"], axis=1)
    if quantity == "pressure":  # from the density, as the run stores it (writer.py): older runs have no field
        return pressure(frame["density"], stiffness, rest_density)
    return 100.0 * (frame["density"] / rest_density - 1.0)


class Camera:
    """Orthographic projection: world points → (screen u, v) [m] and depth (larger is nearer the viewer)."""

    def __init__(self, view: str, gravity):
        if view != "iso":
            u, v = picture.PLANE_AXES[picture.AXIS_NAMES.index(view)]
            self.right, self.up = np.eye(3)[u], np.eye(3)[v]
        else:
            g = np.asarray(gravity, float)
            up = -g / np.linalg.norm(g) if np.linalg.norm(g) > 0 else np.array([0.0, 1.0, 0.0])
            front = np.array([0.6, 0.0, 1.0])  # from the front-right (+z, +x), then lifted by 0.7 towards up
            front = front - front.dot(up) * up
            if np.linalg.norm(front) < 1e-6:
                front = np.array([1.0, 0.0, 0.0]) - up[0] * up
            toward_viewer = front / np.linalg.norm(front) + 0.7 * up
            toward_viewer /= np.linalg.norm(toward_viewer)
            self.right = np.cross(up, toward_viewer)
            self.right /= np.linalg.norm(self.right)
            self.up = np.cross(toward_viewer, self.right)
        self.toward_viewer = np.cross(self.right, self.up)

    def project(self, points: np.ndarray):
        points = np.asarray(points, float)
        return np.stack([points @ self.right, points @ self.up], axis=1), points @ self.toward_viewer


def _box_edges(lower, upper) -> np.ndarray:
    """The 12 edges of a box, (12, 2, 3)."""
    corners = np.array([[(upper if (n >> a) & 1 else lower)[a] for a in range(3)] for n in range(8)])
    return np.array([[corners[n], corners[n | 1 << a]] for n in range(8) for a in range(3) if not n >> a & 1])


def _surface_voxels(grid) -> np.ndarray:
    """Centres [m] of solid voxels with a free face neighbour (what a viewer could see), (M, 3)."""
    solid = np.pad(grid.solid(), 1)
    inner = solid[1:-1, 1:-1, 1:-1]
    hidden = inner.copy()
    for a in range(3):
        for shift in (-1, 1):
            hidden &= np.roll(solid, shift, axis=a)[1:-1, 1:-1, 1:-1]
    index = np.argwhere(inner & ~hidden)
    index = index[:: max(len(index) // MAX_BOUNDARY_POINTS + 1, 1)]
    return np.asarray(grid.origin) + (index + 0.5) * grid.voxel_size


class FrameRenderer:
    """A figure with what stays the same from frame to frame (boundary, box, colour bar); `draw` adds particles."""

    def __init__(self, run, *, quantity, view, size, scale, grid, note, box, surface=False):
        self.run, self.quantity, self.view = run, quantity, view
        self.camera = Camera(view, run.attributes.get("parameters", {}).get("gravity", (0.0, -9.81, 0.0)))
        self.fig = picture.figure(size)
        self.ax = self.fig.add_subplot()
        self.norm = Normalize(*scale)
        label, cmap = COLOURS[quantity]
        self.mappable = ScalarMappable(self.norm, cmap)
        self.background = np.zeros((0, 2)), np.zeros(0)
        edges, _ = self.camera.project(_box_edges(*box).reshape(-1, 3))
        from matplotlib.collections import LineCollection

        self.ax.add_collection(LineCollection(edges.reshape(-1, 2, 2), colors="0.4", linewidths=0.8, zorder=1))
        lo, hi = edges.min(axis=0), edges.max(axis=0)
        pad = 0.03 * (hi - lo).max()
        self.ax.set_xlim(lo[0] - pad, hi[0] + pad)
        self.ax.set_ylim(lo[1] - pad, hi[1] + pad)
        self.ax.set_aspect("equal")
        if grid is not None and not surface:  # --surface draws the objects as meshes, in its own layer
            self._draw_boundary(grid)
        if view == "iso":
            self.ax.set_axis_off()
        else:
            u, v = picture.PLANE_AXES[picture.AXIS_NAMES.index(view)]
            self.ax.set_xlabel(f"{picture.AXIS_NAMES[u]} [m]")
            self.ax.set_ylabel(f"{picture.AXIS_NAMES[v]} [m]")
        self.fig.colorbar(self.mappable, ax=self.ax, shrink=0.9).set_label(label)
        self.note = note
        note_text = self.fig.supxlabel(note, fontsize=7, color="0.35")
        self.fig.suptitle(" ", fontsize=10)  # reserve the title's line: the layout must not move between frames
        self.fig.canvas.draw()  # lays the figure out once, then keeps it: a movie's frames must not jitter
        self.fig.set_layout_engine("none")
        origin, unit = self.ax.transData.transform([(0.0, 0.0), (1.0, 0.0)])
        spacing = run.attributes.get("parameters", {}).get("spacing") or 0.01
        diameter = max(spacing * (unit[0] - origin[0]), 1.0)  # pixels: a particle covers its lattice cell
        self.marker = (diameter * 72.0 / picture.DPI) ** 2
        self.voxel_marker = self.marker * (grid.voxel_size / spacing) ** 2 if grid is not None else self.marker
        self.particles = None
        self.most = 0  # the most particles a drawn frame held (a run with emitters varies)
        self.surface = None
        if surface:
            from .render_surface import SurfaceLayer

            self.surface = SurfaceLayer(run, self.camera, grid, pixel=1.0 / (unit[0] - origin[0]))
            self.note = f"{note}; {self.surface.note}"
            note_text.set_text(self.note)

    def _draw_boundary(self, grid) -> None:
        if self.view == "iso":
            self.background = self.camera.project(_surface_voxels(grid))
            return
        axis = picture.AXIS_NAMES.index(self.view)
        u, v = picture.PLANE_AXES[axis]
        depth = picture.to_plane(grid.solid(), axis).sum(axis=0)
        lo, d, n = grid.origin, grid.voxel_size, grid.shape
        self.ax.imshow(np.ma.masked_equal(depth, 0), origin="lower", cmap="Greys", vmin=0, vmax=2 * max(depth.max(), 1),
                       extent=(lo[u], lo[u] + n[u] * d, lo[v], lo[v] + n[v] * d), interpolation="nearest", zorder=0)

    def draw(self, frame: dict) -> np.ndarray:
        """Pixels of `frame` (runfile.Run.frame), uint8 (H, W, 3)."""
        values = colour_values(frame, self.quantity, self.run.rest_density(), stiffness(self.run))
        self.most = max(self.most, live_count(frame))
        if self.surface is not None:
            return self._draw_surface(frame, values)
        screen, depth = self.camera.project(frame["position"])
        colours = self.mappable.to_rgba(values)
        background_screen, background_depth = self.background
        screen = np.concatenate([background_screen, screen])
        depth = np.concatenate([background_depth, depth])
        colours = np.concatenate([np.tile(BOUNDARY_RGBA, (len(background_depth), 1)), colours])
        sizes = np.concatenate([np.full(len(background_depth), self.voxel_marker), np.full(len(values), self.marker)])
        order = np.argsort(depth, kind="stable")  # far first: the painter's algorithm
        if self.particles is not None:
            self.particles.remove()
        self.particles = self.ax.scatter(screen[order, 0], screen[order, 1], s=sizes[order], c=colours[order],
                                         linewidths=0, marker="o", zorder=2)
        self.fig.suptitle(f"{self.run.name}: frame {frame['index']} (of 0-{self.run.frames - 1}), "
                          f"t = {frame['time']:.3f} s, {live_count(frame):,} particles", fontsize=10)
        return picture.pixels(self.fig)


    def _draw_surface(self, frame: dict, values: np.ndarray) -> np.ndarray:
        from matplotlib.collections import PolyCollection

        polygons, rgb = self.surface.polygons(frame, values, self.mappable)
        if self.particles is not None:
            self.particles.remove()
        self.particles = self.ax.add_collection(PolyCollection(polygons, facecolors=rgb, edgecolors=rgb,
                                                               linewidths=0.2, zorder=2))
        self.fig.suptitle(f"{self.run.name}: frame {frame['index']} (of 0-{self.run.frames - 1}), "
                          f"t = {frame['time']:.3f} s, surface of {live_count(frame):,} particles", fontsize=10)
        return picture.pixels(self.fig)


def live_count(frame: dict) -> int:
    """Particles in the frame (a run with emitters stores a row per slot of its capacity, NaN where none is)."""
    return int(np.count_nonzero(live_rows(frame["position"])))


def stiffness(run) -> float:
    """k of the run's equation of state [m²/s²]."""
    return float(run.attributes.get("parameters", {}).get("stiffness", 0.0))


def colour_scale(run, indices, quantity) -> tuple[float, float]:
    """One scale for every frame drawn: speed and pressure from 0, density error symmetric about 0."""
    extreme = 0.0
    field = "velocity" if quantity == "speed" else "density"
    for index in indices:  # only the coloured field: a movie's positions are read once, when drawn
        values = colour_values(run.frame(index, (field,)), quantity, run.rest_density(), stiffness(run))
        finite = values[np.isfinite(values)]
        extreme = max(extreme, float(np.abs(finite).max()) if len(finite) else 0.0)
    extreme = extreme or 1.0  # a run at rest still gets a readable colour bar
    return (-extreme, extreme) if quantity == "density" else (0.0, extreme)


def render(path, output=None, *, frame=None, frames=None, quantity="speed", view="z", size=DEFAULT_SIZE, fps=10.0,
           cache_directory=None, surface=False) -> dict:
    """Draw frames of the run at `path` into a PNG (one frame) or a GIF / MP4 (several). Returns a summary.

    Default frames: the last for a PNG, all for a movie; default output: <run stem>.png, or .gif for several
    frames. Raises InputFileError (the run), OptionError (frames, colour, view, size, fps, output type).
    """
    started = time.perf_counter()
    if quantity not in COLOURS:
        raise OptionError(f"colour {quantity!r}: expected one of {', '.join(COLOURS)}")
    if view not in VIEWS:
        raise OptionError(f"view {view!r}: expected one of {', '.join(VIEWS)}")
    if not fps > 0:
        raise OptionError(f"--fps {fps}: must be a positive number")
    run = open_run(path)
    movie = output is not None and Path(output).suffix.lower() in (".gif", ".mp4")
    indices = select_frames(frame, frames, run.frames, default="all" if movie else "last")
    output = Path(output) if output else Path(f"{Path(path).stem}{'.png' if len(indices) == 1 else '.gif'}")
    if output.suffix.lower() == ".mp4" and any(side % 2 for side in size):  # before drawing a movie, not after
        raise OptionError(f"{output}: MP4 (H.264) needs an even width and height, not {size[0]}x{size[1]}")
    if picture.check_image_output(output) == ".png" and len(indices) > 1:
        raise OptionError(f"{output}: a PNG holds one frame, {len(indices)} were asked; write .gif or .mp4")
    grid, voxel_file, note = find_voxel_file(run, cache_directory)
    first = run.frame(indices[0])
    box = domain_box(run, grid, first["position"])
    if box[2] == "particles":
        note += " (the scene names no domain: box of the first frame's particles)"
    scale = colour_scale(run, indices, quantity)
    renderer = FrameRenderer(run, quantity=quantity, view=view, size=size, scale=scale, grid=grid, note=note,
                             box=box[:2], surface=surface)
    drawn = time.perf_counter()
    images = (renderer.draw(first if i == indices[0] else run.frame(i)) for i in indices)  # drawn as written
    file_bytes = picture.write_images(output, images, fps=fps)
    per_frame = (time.perf_counter() - drawn) / len(indices)  # drawing and encoding
    return {
        "run": str(path), "output": str(output), "frames": indices, "times": [float(run.times[i]) for i in indices],
        "particles": renderer.most, "size": list(size), "view": view, "color": quantity,
        "color_range": list(scale), "color_label": COLOURS[quantity][0], "boundary": grid is not None,
        "voxel_file": str(voxel_file) if voxel_file else None,
        "note": renderer.note, "fps": fps if len(indices) > 1 else None, "file_bytes": file_bytes, "surface": surface,
        "seconds_per_frame": round(per_frame, 4), "wall_s": round(time.perf_counter() - started, 4),
    }
