"""What every picture shares: an offscreen canvas of an exact pixel size, the plane each view axis shows, and
image files written under a temporary name and renamed (no partial picture ever carries the final name).

matplotlib draws through FigureCanvasAgg directly: pyplot is never imported, so no GUI backend is picked and
no display is needed.
"""

from __future__ import annotations

import importlib.util
import os
import re
import sys
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .errors import OptionError
from .files import default_file_mode

DPI = 100
MIN_SIDE, MAX_SIDE = 64, 8192  # below 64 px no panel is legible; above 8192 Agg needs gigabytes
AXIS_NAMES = "xyz"
#: the (horizontal, vertical) world axes a view along an axis shows: x → (z, y), y → (x, z), z → (x, y), so that
#: views along x and z keep y, the usual up, vertical
PLANE_AXES = {0: (2, 1), 1: (0, 2), 2: (0, 1)}
IMAGE_SUFFIXES = (".png", ".gif", ".mp4")


def parse_size(text: str) -> tuple[int, int]:
    """'WxH' → (W, H) pixels. Raises OptionError naming the allowed form and range."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text or "")
    if not match:
        raise OptionError(f"--size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 1200x800")
    width, height = int(match[1]), int(match[2])
    if not (MIN_SIDE <= width <= MAX_SIDE and MIN_SIDE <= height <= MAX_SIDE):
        raise OptionError(f"--size {text}: each side must be {MIN_SIDE}-{MAX_SIDE} pixels")
    return width, height


def parse_axis(text: str) -> int:
    if text not in AXIS_NAMES:
        raise OptionError(f"axis {text!r}: expected one of x, y, z")
    return AXIS_NAMES.index(text)


def figure(size: tuple[int, int]) -> Figure:
    """An empty figure of exactly `size` (W, H) pixels on an Agg canvas; constrained layout keeps labels, colour
    bars and titles inside it at any size."""
    fig = Figure(figsize=(size[0] / DPI, size[1] / DPI), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def pixels(fig: Figure) -> np.ndarray:
    """Draw `fig` and return its RGB pixels, uint8 (H, W, 3)."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def to_plane(volume: np.ndarray, axis: int) -> np.ndarray:
    """A (nx, ny, nz) array with `axis` first and the view's (vertical, horizontal) axes after: reduce axis 0 to get
    an image indexed [v, u] for imshow(origin="lower")."""
    u, v = PLANE_AXES[axis]
    return np.transpose(volume, (axis, v, u))


def check_image_output(path: Path) -> str:
    """The suffix of an image output, checked: .png, .gif, or .mp4 where imageio-ffmpeg is installed."""
    suffix = Path(path).suffix.lower()
    if suffix not in IMAGE_SUFFIXES:
        raise OptionError(f"{path}: unknown picture type {suffix or '(none)'!r}; allowed: "
                          + ", ".join(IMAGE_SUFFIXES))
    if suffix == ".mp4" and not mp4_available():
        raise OptionError(f"{path}: MP4 needs the imageio-ffmpeg package (pip install imageio-ffmpeg); "
                          ".gif works without it")
    return suffix


def mp4_available() -> bool:
    return importlib.util.find_spec("imageio_ffmpeg") is not None


def write_images(path: Path, images, fps: float = 10.0) -> int:
    """Write one PNG, or a GIF / MP4 of `images` (uint8 (H, W, 3) each; any iterable: a movie's frames are written
    as they come, never all held at once), atomically. Returns bytes written."""
    import imageio.v2 as imageio

    path = Path(path)
    suffix = check_image_output(path)
    images = iter(images)
    first = next(images)
    if suffix == ".mp4" and any(side % 2 for side in first.shape[:2]):
        raise OptionError(f"{path}: MP4 (H.264) needs an even width and height, not "
                          f"{first.shape[1]}x{first.shape[0]}")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        os.chmod(tmp, default_file_mode())
        if suffix == ".png":
            if next(images, None) is not None:
                raise OptionError(f"{path}: a PNG holds one frame; write .gif or .mp4 for several")
            imageio.imwrite(tmp, first, format="PNG")
        else:
            options = (  # GIF: loop forever, duration per frame in ms (Pillow); MP4: keep the asked size
                {"format": "GIF", "duration": 1000.0 / fps, "loop": 0} if suffix == ".gif" else
                {"format": "FFMPEG", "fps": fps, "macro_block_size": 2, "codec": "libx264", "pixelformat": "yuv420p"})
            with imageio.get_writer(tmp, mode="I", **options) as writer:
                writer.append_data(first)
                for image in images:
                    writer.append_data(image)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        if not isinstance(sys.unraisablehook, _QuietOSErrors):  # the writer's __del__ retries the close that failed
            sys.unraisablehook = _QuietOSErrors(sys.unraisablehook)  # and prints its traceback: noise after ours
        raise
    return path.stat().st_size


class _QuietOSErrors:
    """An unraisable-exception hook that drops OSErrors (a finalizer's retry of a failed write) and passes on the
    rest."""

    def __init__(self, previous):
        self.previous = previous

    def __call__(self, unraisable):
        if not issubclass(unraisable.exc_type, OSError):
            self.previous(unraisable)
