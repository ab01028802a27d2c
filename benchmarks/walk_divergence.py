"""What a warp of 32 threads does in the fluid's neighbour walk (walks.py, "sorted", one lane a particle), from a
saved state, on the host: a model, not a timing. Issue 17: the step at 1M particles takes 2.3× as long in the flow
as at the start while a particle tests only 8.6% more candidates (benchmarks/README.md); this counts what a SIMT
warp runs for its threads in each state.

Per warp (32 consecutive particles in the sort's order) and column of the stencil: the loop runs as often as its
longest thread's candidate run (`trips`), and the pair's body (r < h) runs at every iteration where any of the 32
threads has a neighbour within h (`bodies`); a thread's own work is its candidates and its neighbours within h.
A gathered walk (listing first, tried and removed after 66f4281) runs the same trips with a listing body, then the
pair for as many iterations as the warp's longest list. Two walks not written: every thread searching to its next
neighbour within h, then the warp running the pair once for all that found one (`searches` over the whole
stencil; `col searches` / `col bodies` column by column, so that fetching a column's run stays convergent).

    python benchmarks/walk_divergence.py STATE.npz [STATE.npz ...]
    python benchmarks/walk_divergence.py --scene scenes/dragon_box.toml --after 0.6 --save /tmp/flow-0.6.npz

A state is an .npz with x (N, 3) [m], h [m] and the fluid's cell grid (origin, inv_size, dims), as the solver
holds them (`--save` of this script's own run, as above: dragon_box to 0.6 s takes ~8 min on the 2-core CPU).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

REACH, MARGIN, WARP = 2, 1.0001, 32


def sorted_by_cell(x, origin, inv_size, dims):
    """Positions in the sort's order, their cells (clamped, as cell_of), and cell_start (cells + 1)."""
    q = (x - origin) * inv_size
    cell = np.clip(np.floor(q).astype(np.int64), 0, dims - 1)
    index = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    order = np.argsort(index, kind="stable")
    counts = np.bincount(index, minlength=int(np.prod(dims)))
    start = np.concatenate([[0], np.cumsum(counts)])
    return x[order], q[order], cell[order], start


def gap(q, cell, own):
    return np.where(cell > own, cell - q, np.where(cell < own, q - (cell + 1), 0.0))


def warp_counts(state: dict) -> dict:
    x, q, ci, start = sorted_by_cell(state["x"], state["origin"], float(state["inv_size"]), state["dims"])
    dims, h = state["dims"], float(state["h"])
    n = len(x)
    pad = (-n) % WARP
    warps = (n + pad) // WARP
    trips = np.zeros(warps)
    bodies = np.zeros(warps)
    candidates = np.zeros(n)
    within = np.zeros(n)
    column_searches = np.zeros(warps)
    column_bodies = np.zeros(warps)
    hits = [[] for _ in range(n)]  # each thread's hits, as positions in its stream of walk iterations
    stream = np.zeros(n, dtype=np.int64)  # iterations so far: one a column (its run fetched), one a candidate
    for dx in range(-REACH, REACH + 1):
        for dy in range(-REACH, REACH + 1):
            cx, cy = ci[:, 0] + dx, ci[:, 1] + dy
            inside = (cx >= 0) & (cx < dims[0]) & (cy >= 0) & (cy < dims[1])
            left = REACH * REACH * MARGIN - gap(q[:, 0], cx, ci[:, 0]) ** 2 - gap(q[:, 1], cy, ci[:, 1]) ** 2
            live = inside & (left > 0)
            half = np.sqrt(np.maximum(left, 0))
            low = np.maximum(np.maximum(np.floor(q[:, 2] - half).astype(np.int64), ci[:, 2] - REACH), 0)
            high = np.minimum(np.minimum(np.floor(q[:, 2] + half).astype(np.int64), ci[:, 2] + REACH), dims[2] - 1)
            live &= low <= high
            cxc, cyc = np.clip(cx, 0, dims[0] - 1), np.clip(cy, 0, dims[1] - 1)
            base = (cxc * dims[1] + cyc) * dims[2]
            a = np.where(live, start[base + np.clip(low, 0, dims[2] - 1)], 0)
            b = np.where(live, start[base + np.clip(high, 0, dims[2] - 1) + 1], 0)
            length = b - a
            longest = int(length.max()) if n else 0
            t = np.arange(longest)
            j = np.minimum(a[:, None] + t[None, :], n - 1)
            valid = t[None, :] < length[:, None]
            near = valid & (np.linalg.norm(x[:, None, :] - x[j], axis=2) < h)
            # per column, in rounds: every thread searches its run to its next neighbour within h, then the
            # warp runs the pair once for all that found one (the column's fetch stays convergent)
            found = np.pad(near, ((0, pad), (0, 0))).reshape(warps, WARP, longest)
            runs = np.pad(length, (0, pad)).reshape(warps, WARP)
            order = np.cumsum(found, axis=2)  # hits so far at each candidate
            count = found.sum(axis=2)
            for r in range(int(count.max()) + 1 if longest else 0):
                # the r-th search of a thread ends at its (r+1)-th hit, or at its run's end
                ends = np.where(count > r, np.argmax(order > r, axis=2) + 1, runs)
                begins = np.where(r == 0, 0, np.where(count >= r, np.argmax(order >= r, axis=2) + 1, runs))
                column_searches += np.where(count >= r, ends - begins, 0).max(axis=1)
                column_bodies += (count > r).any(axis=1)
            stream += 1
            rows, cols = np.nonzero(near)
            for row, position in zip(rows.tolist(), (stream[rows] + cols).tolist()):
                hits[row].append(position)
            stream += length
            candidates += length
            within += near.sum(axis=1)
            trips += np.pad(length, (0, pad)).reshape(warps, WARP).max(axis=1)
            bodies += np.pad(near, ((0, pad), (0, 0))).reshape(warps, WARP, longest).any(axis=1).sum(axis=1)
    lists = np.pad(within, (0, pad)).reshape(warps, WARP).max(axis=1)
    searches = np.zeros(warps)
    flat_trips = np.zeros(warps)
    flat_bodies = np.zeros(warps)
    for w in range(warps):
        members = range(w * WARP, min((w + 1) * WARP, n))
        # each thread's searches: to its first hit, between hits, and from its last to the stream's end
        gaps = [np.diff(np.concatenate([[-1], hits[i], [stream[i] - 1]])) for i in members]
        rounds = max(len(g) for g in gaps)
        searches[w] = sum(max(g[r] if r < len(g) else 0 for g in gaps) for r in range(rounds))
        # one flat loop over a thread's whole stream (a column's fetch one iteration, then its candidates):
        # the warp runs to its longest stream, and the body wherever any thread's iteration is a hit
        flat_trips[w] = max(stream[i] for i in members)
        flat_bodies[w] = len(set().union(*(hits[i] for i in members)))
    return {"particles": n, "candidates": float(candidates.mean()), "within_h": float(within.mean()),
            "warp_trips": float(trips.mean()), "warp_bodies": float(bodies.mean()),
            "gathered_longest_list": float(lists.mean()),
            "iterated_searches": float(searches.mean()),
            "column_rounds_searches": float(column_searches.mean()), "column_rounds_bodies": float(column_bodies.mean()), "iterated_rounds": float(lists.mean() + 1),
            "flat_trips": float(flat_trips.mean()), "flat_bodies": float(flat_bodies.mean()),
            "body_share_of_trips": float(bodies.mean() / trips.mean()),
            "bodies_over_within": float(bodies.mean() / within.mean())}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("states", nargs="*", type=Path)
    parser.add_argument("--scene", type=Path, help="run this scene on the CPU first and --save its state")
    parser.add_argument("--after", type=float, default=0.0)
    parser.add_argument("--save", type=Path)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/walk-divergence-cpu.json")
    args = parser.parse_args()
    if args.scene:
        from simulator.pipeline.run import prepare

        setup = prepare(args.scene, device="cpu")
        s = setup.solver
        s.advance(round(args.after / setup.dt), setup.dt)
        g = s.model.cells
        np.savez(args.save, x=s.fluid.x.numpy()[:s.n], h=setup.params.h, origin=np.array(g.origin),
                 inv_size=g.inv_size, dims=np.array(g.dims))
        args.states.append(args.save)
    rows = []
    print(f"{'state':<28} {'particles':>9} {'candidates':>10} {'within h':>8} {'warp trips':>10} "
          f"{'warp bodies':>11} {'bodies/within':>13} {'longest list':>12} {'searches':>8} {'col searches':>12} {'col bodies':>10} {'flat trips':>10} {'flat bodies':>11}")
    for path in args.states:
        row = dict(warp_counts(dict(np.load(path))), state=str(path))
        rows.append(row)
        print(f"{path.name:<28} {row['particles']:>9,} {row['candidates']:>10.1f} {row['within_h']:>8.1f} "
              f"{row['warp_trips']:>10.1f} {row['warp_bodies']:>11.1f} {row['bodies_over_within']:>13.2f} "
              f"{row['gathered_longest_list']:>12.1f} {row['iterated_searches']:>8.1f} {row['column_rounds_searches']:>12.1f} {row['column_rounds_bodies']:>10.1f} {row['flat_trips']:>10.1f} {row['flat_bodies']:>11.1f}")
    args.out.write_text(json.dumps({"rows": rows}, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
