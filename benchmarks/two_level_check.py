"""Does the two-level cell table sort as the dense one on a GPU? (issue 17; `neighbors.scan_column_blocks` runs a
block of SCAN_LANES threads a column there, one thread on the CPU, where tests/test_sph.py checks it.)

    python benchmarks/two_level_check.py --device cuda

Random points, clumped so that columns hold from none to thousands of particles, in grids whose column lengths
(cells along z + 1) are odd and even, short and long against the lanes: both tables built from the same state;
each column's first slot and cells' offsets must give the dense table's starts, and each cell's slots the same
particles (their order within a cell follows the atomics, so it may differ on a GPU: `same_cells`). Exits 1 on any
difference. (The first GPU run, H200, 2026-12-25, found the starts the same in all four grids; its particle check
compared sort permutations and host-computed cells, which a GPU's order within cells and points on cell faces
break, so it flagged every grid: rewritten since as `same_cells`, to be run again.)
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from common import ROOT  # noqa: F401,E402  (puts the repository on sys.path, quiets Warp)

import warp as wp  # noqa: E402

from simulator.sph.neighbors import SortedCells, make_cell_grid  # noqa: E402


def same_cells(start: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two sorts hold the same particles in every cell's slots start[c] … start[c + 1] − 1, in any order
    within a cell (the GPU's atomics order them; a host-computed cell of a point on a cell face may differ from the
    kernel's, so the dense table's own ranges decide)."""
    slot_cell = np.repeat(np.arange(len(start) - 1), np.diff(start))
    return bool(np.array_equal(a[np.lexsort((a, slot_cell))], b[np.lexsort((b, slot_cell))]))


def check(device: str, n: int, upper, h: float, seed: int) -> list[str]:
    rng = np.random.default_rng(seed)
    upper = np.asarray(upper)
    centres = rng.random((8, 3)) * upper
    pts = np.clip(centres[rng.integers(0, 8, n)] + rng.normal(0, 0.08, (n, 3)) * upper, 0, upper * 0.999)
    grid = make_cell_grid(np.zeros(3), upper, h)
    x = wp.array(pts.astype(np.float32), dtype=wp.vec3, device=device)
    v = wp.zeros(n, dtype=wp.vec3, device=device)
    ids = wp.array(np.arange(n, dtype=np.int32), device=device)
    out = []
    for structure in (SortedCells(grid, n, device), SortedCells(grid, n, device, two_level=True)):
        # the ids are sorted in place through the spent velocities (neighbors.SortedCells.build): velocities of
        # -1.0, whose bits read as a negative id, so that a slot the sort misses shows as "unwritten"
        moved = wp.clone(ids)
        structure.build(wp.clone(x), wp.full(n, wp.vec3(-1.0), dtype=wp.vec3, device=device), moved,
                        wp.empty_like(x), wp.empty_like(v), wp.empty(n, dtype=float, device=device))
        out.append((structure, moved.numpy()))
    (dense, dense_ids), (two, two_ids) = out
    dims = np.array(grid.dims)
    problems = []
    if ((two_ids < 0) | (two_ids >= n)).any() or ((dense_ids < 0) | (dense_ids >= n)).any():
        print(f"{device}: {n:,} points: slots left unwritten")
        return ["slots left unwritten"]
    start = dense.cell_start.numpy()
    if not same_cells(start, dense_ids, two_ids):
        problems.append("a cell holds different particles")
    stride = (dims[2] + 2) // 2 * 2
    halves = two.halves.numpy().view(np.uint16).reshape(-1, stride)[:, :dims[2] + 1].astype(np.int64)
    first = two.column_start.numpy()[:-1, None] + halves
    dense_first = np.append(start[:-1].reshape(-1, dims[2]), start[1:].reshape(-1, dims[2])[:, -1:], axis=1)
    if not np.array_equal(first, dense_first):
        problems.append(f"{int((first != dense_first).sum())} cell starts differ from the dense table's")
    if two.overflowed():
        problems.append("the overflow flag is set")
    longest = np.diff(np.append(two.column_start.numpy()[:-1], n)).max()
    print(f"{device}: {n:,} points, grid {tuple(int(d) for d in dims)}, longest column {longest:,}: "
          + ("; ".join(problems) or "the same"))
    return problems


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default=None)
    args = parser.parse_args()
    wp.init()
    device = wp.get_device(args.device).alias
    problems = []
    for n, upper, h, seed in ((20_000, (1.0, 0.6, 0.45), 0.1, 1), (200_000, (2.0, 1.0, 3.1), 0.05, 2),
                              (1_000_000, (4.0, 2.0, 0.33), 0.02, 3), (50_000, (0.5, 0.5, 0.05), 0.1, 4)):
        problems += check(device, n, upper, h, seed)
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
