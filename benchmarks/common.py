"""What every benchmark script does first: make the repository importable and keep Warp's banner off stdout."""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import warp as wp  # noqa: E402

wp.config.quiet = True
if hasattr(wp, "LOG_WARNING"):
    wp.config.log_level = wp.LOG_WARNING


def benchmark_arguments(doc: str, size: float | None = None, sizes: str | None = None):
    """The argument parser a benchmark of scaled dragon_box scenes starts from: --device, --out, and the size as
    a multiple of dragon_box's 65,536 particles (--size X, or --sizes A,B,...). Add the script's own, then parse."""
    import argparse

    parser = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None)
    parser.add_argument("--out", type=Path, default=None)
    if size is not None:
        parser.add_argument("--size", type=float, default=size, help="multiple of dragon_box's 65,536 particles")
    if sizes is not None:
        parser.add_argument("--sizes", default=sizes, help="multiples of dragon_box's 65,536 particles")
    return parser
