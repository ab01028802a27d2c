"""Issue 15's floor drop against the pressure-impulse theory of a flat impact (Cooker & Peregrine 1995): is the
sideways jet of the bottom-edge particles (about 2.3× the impact speed V) physics or a numerical artefact?

Theory: at the instant a block falling at V meets the floor, the pressure impulse P solves Laplace's equation in
the block with P = 0 on the free faces and ∂P/∂y = −ρV on the floor face; just after impact u = (0, −V, 0) − ∇P/ρ.
With P = ρ V φ, φ [m] solves the same problem with ∂φ/∂y = −1, so u/V = (0, −1, 0) − ∇φ. The tangential
velocity has a logarithmic singularity where a free face meets the floor, so a particle's share of it (the mean
velocity over its spacing-sized cube) grows as the spacing shrinks. φ is solved by cell-centred finite differences
(scipy.sparse 1-D operators, the 3-D system solved exactly by diagonalising each axis, its residual checked against
the assembled 3-D matrix) at two resolutions, for the outermost bottom-edge cube (mid-edge) and the bottom corner
cube at spacings 0.0025, 0.005 and 0.01 m.

Simulation: the scene itself (benchmarks/scenes/tuning/floor_drop.toml) on CPU to 0.2 s at 2000 frames/s (impact at
t ≈ 0.175 s); the largest horizontal speed of any particle around the impact, and where those particles
started in the block (bottom edge, corner, ...): the 5 ms from when the floor first acts (a spacing before contact).

    python benchmarks/impact_theory.py                        # theory at 8 and 16 cells a spacing, then the run
    python benchmarks/impact_theory.py --no-run               # theory only (seconds)

Writes benchmarks/results/impact-theory-cpu.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.interpolate import RegularGridInterpolator
from scipy.spatial import cKDTree

from common import ROOT  # noqa: E402  (puts the repository on sys.path, quiets Warp)

import h5py  # noqa: E402
import warp as wp  # noqa: E402

from simulator.pipeline.run import run_scene  # noqa: E402
from simulator.config import load_scene  # noqa: E402

SCENE = ROOT / "benchmarks/scenes/tuning/floor_drop.toml"
G = 9.81
HALF, HEIGHT, DROP = 0.025, 0.07, 0.15  # block half-width, height, bottom's height at release [m]
V = float(np.sqrt(2 * G * DROP))
SPACINGS = (0.0025, 0.005, 0.01)


def operator_1d(n: int, h: float, neumann_low: bool) -> sp.csr_matrix:
    """d²/dx² on n cells of size h: φ = 0 on the faces (ghost −φ), or zero-gradient at the low face when
    neumann_low (its inhomogeneous part goes to the right-hand side)."""
    main = np.full(n, -2.0)
    main[-1] = -3.0
    main[0] = -1.0 if neumann_low else -3.0
    return (sp.diags([np.ones(n - 1), main, np.ones(n - 1)], [-1, 0, 1]) / h**2).tocsr()


def solve_impulse(cells: int) -> dict:
    """φ on the block with `cells` cells a 0.005 m spacing: cell centres and φ (nx, ny, nz), and the check."""
    h = 0.005 / cells
    nx, ny = round(2 * HALF / h), round(HEIGHT / h)
    ax, ay = operator_1d(nx, h, False), operator_1d(ny, h, True)
    b = np.zeros((nx, ny, nx))
    b[:, 0, :] = -1.0 / h  # ∂φ/∂y = −1 at the floor: ghost φ_0 + h, its share of the stencil moved here
    # Each 1-D operator is symmetric, so L = Ax⊕Ay⊕Az is diagonal in the product of their eigenvectors: an exact
    # solve of the FD system in O(n^4), where a sparse LU of 5.7M 3-D unknowns would not fit.
    lx, qx = np.linalg.eigh(ax.toarray())
    ly, qy = np.linalg.eigh(ay.toarray())
    bh = np.einsum("ia,jb,kc,ijk->abc", qx, qy, qx, b, optimize=True)
    phi = np.einsum("ia,jb,kc,abc->ijk", qx, qy, qx,
                    bh / (lx[:, None, None] + ly[None, :, None] + lx[None, None, :]), optimize=True)
    ix, iy = sp.identity(nx), sp.identity(ny)
    full = sp.kron(sp.kron(ax, iy), ix) + sp.kron(sp.kron(ix, ay), ix) + sp.kron(sp.kron(ix, iy), ax)
    residual = float(np.linalg.norm(full @ phi.ravel() - b.ravel()) / np.linalg.norm(b))
    return {"cells": cells, "h": h, "phi": phi, "residual": residual,
            "x": -HALF + (np.arange(nx) + 0.5) * h, "y": (np.arange(ny) + 0.5) * h}


def cube_velocity(sol: dict, s: float, corner: bool) -> dict:
    """Post-impact velocity / V averaged over the spacing-s cube at the bottom edge x ∈ [a − s, a] (mid-edge in z,
    where the lattice puts its particle) or at the corner (also z ∈ [a − s, a]), from φ on the cube's faces: the
    mean of ∂φ/∂x over a cube is the difference of φ's face means over s, and φ = 0 on the free face."""
    phi, h = sol["phi"], sol["h"]
    k, nx = round(s / h), phi.shape[0]
    assert abs(k * h - s) < 1e-12 * s and k >= 2, f"spacing {s} is not a whole number (≥ 2) of cells {h}"
    across = round(2 * HALF / s)
    z0 = nx - k if corner else nx // 2 - (k // 2 if across % 2 else 0)
    xs, ys, zs = slice(nx - k, nx), slice(0, k), slice(z0, z0 + k)

    def face_mean(axis, index):  # φ's mean over the cube's face at cell boundary `index` along `axis`
        if index == phi.shape[axis]:
            return 0.0  # a free face
        sl = [xs, ys, zs]
        sl[axis] = slice(index - 1, index + 1)
        return phi[tuple(sl)].mean()

    ux = face_mean(0, nx - k) / s  # u = −V ∂φ/∂x: mean ∂φ/∂x = (φ(a) − φ(a − s)) / s
    uz = (face_mean(2, z0) - face_mean(2, z0 + k)) / s
    floor = (phi[xs, 0, zs] + 0.5 * h).mean()  # φ on the floor face (ghost φ_0 + h)
    uy = -1.0 - (face_mean(1, k) - floor) / s
    centre = np.array([HALF - s / 2, s / 2, (HALF - s / 2) if corner else sol["x"][z0] - h / 2 + s / 2])
    grads = np.gradient(phi, h)  # the pointwise field at the particle's centre, for comparison
    point = [-float(RegularGridInterpolator((sol["x"], sol["y"], sol["x"]), g)(centre)[0]) for g in grads]
    phi_cube = float(phi[xs, ys, zs].mean())  # the impulse P / (ρ V) [m] averaged over the cube
    c = nx // 2 - (k // 2 if across % 2 else 0)
    phi_centre = float(phi[c:c + k, ys, c:c + k].mean())  # ... over the bottom layer's middle cube
    return {"phi_cube": phi_cube, "phi_bottom_centre_cube": phi_centre, "horizontal": float(np.hypot(ux, uz)),
            "vertical": float(uy), "speed": float(np.sqrt(ux**2 + uy**2 + uz**2)),
            "horizontal_at_centre": float(np.hypot(point[0], point[2]))}


def theory(resolutions) -> dict:
    rows, residuals = [], []
    for cells in resolutions:
        t0 = time.perf_counter()
        sol = solve_impulse(cells)
        for s in SPACINGS:
            for corner in (False, True):
                rows.append({"cells_per_0.005": cells, "spacing": s, "cube": "corner" if corner else "edge",
                             **cube_velocity(sol, s, corner)})
        residuals.append({"cells_per_0.005": cells, "grid": list(sol["phi"].shape), "residual": sol["residual"]})
        print(f"theory: {cells} cells a 0.005 m spacing, grid {sol['phi'].shape}, residual {sol['residual']:.1e}, "
              f"max P = {sol['phi'].max() / HEIGHT:.3f} ρ V H, {time.perf_counter() - t0:.1f} s", flush=True)
    return {"rows": rows, "solves": residuals}


def block_labels(x0: np.ndarray, s: float):
    """Where each particle started: its layer from the bottom and how many of the block's four sides it is on."""
    idx = np.round((x0 - x0.min(axis=0)) / s).astype(int)
    top = idx.max(axis=0)
    sides = sum((idx[:, a] == end).astype(int) for a in (0, 2) for end in (0, top[a]))
    bottom, above = ("bottom face", "bottom edge", "bottom corner"), ("interior", "side", "vertical edge")
    labels = [bottom[n] if i == 0 else f"layer {i} {above[n]}" for i, n in zip(idx[:, 1], sides)]
    return labels, idx[:, 1], sides


def simulate(end: float, rate: float, window: float, device: str, overrides: dict | None = None) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        scene = load_scene(SCENE, {"time.end": end, "time.output_rate": rate, **(overrides or {})})
        out = Path(tmp) / "floor_drop.h5"
        summary = run_scene(scene, output=out, end_time=end, device=device, cache_directory=Path(tmp) / "cache")
        with h5py.File(out) as f:
            x = f["particles/fluid/position/value"][:]
            v = f["particles/fluid/velocity/value"][:]
            t = f["particles/fluid/position/time"][:]
            rho = f["particles/fluid/density/value"][:]
            p = f["particles/fluid/pressure/value"][:]
            s = json.loads(f["parameters"].attrs["parameters"])["spacing"]
    labels, layer, sides = block_labels(x[0], s)
    bottom = layer == 0
    # Impact: the first frame where the bottom layer's mean vertical velocity leaves free fall by 0.01 V (either way:
    # the floor's kernel reaches the layer about a spacing before the block's face touches y = 0).
    lag = np.abs(v[:, bottom, 1].mean(axis=1) + G * t)
    hit = max(int(np.argmax(lag > 0.01 * V)) - 1, 0)
    t_hit = float(t[hit])
    use = (t >= t_hit) & (t <= t_hit + window)
    # the speed the bottom layer meets the floor with: its fastest mean fall in the window
    arrival = float(-v[use][:, bottom, 1].mean(axis=1).min())
    vh = np.hypot(v[use][:, :, 0], v[use][:, :, 2])  # (frames in window, N)
    per_particle = vh.max(axis=0)
    order = np.argsort(per_particle)[::-1]
    top = [{"particle": int(i), "start": x[0, i].tolist(), "where": labels[i],
            "max_horizontal_over_V": float(per_particle[i] / V),
            "at_ms_after_impact": float(1e3 * (t[use][vh[:, i].argmax()] - t_hit)),
            "vertical_then_over_V": float(v[use][vh[:, i].argmax(), i, 1] / V)} for i in order[:10]]
    by_class = {}
    for name in sorted(set(labels)):
        members = np.array([lab == name for lab in labels])
        by_class[name] = float(per_particle[members].max() / V)
    peak_frame = vh.max(axis=1)
    # Diagnostic: pressure in the bottom layers, and the state of the fastest edge particles when their jet is born
    # (the frame where the fastest bottom-edge particle is at half its peak horizontal speed, and its peak).
    pu, ru, xu, tu = p[use], rho[use], x[use], t[use]
    low2 = layer <= 1
    diag = {"peak_pressure_bottom_two_layers_Pa": float(pu[:, low2].max()),
            "peak_pressure_bottom_layer_Pa": float(pu[:, layer == 0].max()),
            "peak_pressure_bottom_layer_at_ms": float(1e3 * (tu[pu[:, layer == 0].max(axis=1).argmax()] - t_hit)),
            "rho_c0V_Pa": float(1000.0 * summary["sound_speed"] * V)}
    edge = np.flatnonzero(np.array([lab == "bottom edge" for lab in labels]))
    fe = edge[np.argmax(per_particle[edge])]
    kpeak = int(vh[:, fe].argmax())
    khalf = int(np.argmax(vh[:, fe] >= 0.5 * vh[kpeak, fe]))
    h = 2.0 * s
    interior = np.flatnonzero((layer == 0) & (sides == 0))
    mid = interior[np.argmin(np.hypot(x[0, interior, 0] - x[0, :, 0].mean(), x[0, interior, 2] - x[0, :, 2].mean()))]
    for name, k in (("half_peak", khalf), ("peak", kpeak), ("before_impact", 0)):
        tree = cKDTree(xu[k])
        row = {"ms_after_impact": float(1e3 * (tu[k] - t_hit))}
        for who, i in (("fastest_edge", fe), ("bottom_centre", mid)):
            nb = len(tree.query_ball_point(xu[k, i], h)) - 1
            row[who] = {"rho": float(ru[k, i]), "p_Pa": float(pu[k, i]), "neighbours_within_h": nb,
                        "vh_over_V": float(vh[k, i] / V), "y_over_s": float(xu[k, i, 1] / s)}
        # the edge row at this frame: all bottom-edge particles' mean p and rho
        row["bottom_edge_mean_p_Pa"] = float(pu[k, edge].mean())
        row["bottom_face_interior_mean_p_Pa"] = float(pu[k, interior].mean())
        row["bottom_edge_mean_rho"] = float(ru[k, edge].mean())
        row["bottom_face_interior_mean_rho"] = float(ru[k, interior].mean())
        diag[name] = row
    # the pressure impulse ∫ p dt over the window (frames' rectangle rule) / (ρ0 V) [m], to set against the theory's φ
    corner = np.flatnonzero(np.array([lab == "bottom corner" for lab in labels]))
    fdt = float(np.diff(tu).mean())
    imp = pu.sum(axis=0) * fdt / (1000.0 * V)
    diag["impulse_over_rhoV_m"] = {"fastest_edge": float(imp[fe]), "bottom_edge_mean": float(imp[edge].mean()),
                                   "bottom_corner_mean": float(imp[corner].mean()), "bottom_centre": float(imp[mid]),
                                   "frame_dt": fdt}
    # ... and until the fastest edge particle's peak, per particle with its start (impact_operator.py --sim reads it)
    upto = pu[:kpeak + 1].sum(axis=0) * fdt / (1000.0 * V)
    diag["impulse_until_peak_over_rhoV_m"] = {"fastest_edge": float(upto[fe]), "bottom_edge_mean": float(upto[edge].mean()),
                                              "bottom_corner_mean": float(upto[corner].mean()),
                                              "bottom_centre": float(upto[mid]), "until_ms": float(1e3 * (tu[kpeak] - t_hit))}
    diag["per_particle"] = {"start": x[0].tolist(), "impulse_until_peak": upto.tolist(), "fastest_edge": int(fe),
                            "corner_ids": corner.tolist(), "centre": int(mid)}
    speed_all = np.linalg.norm(v, axis=2).max(axis=1)
    return {"summary": {k: summary[k] for k in ("particles", "dt", "sound_speed", "stiffness", "wall_s", "steps")},
            "spacing": s, "impact_time": t_hit, "impact_time_free_fall": float(np.sqrt(2 * DROP / G)),
            "bottom_layer_arrival_speed_over_V": arrival / V,
            "peak_horizontal_over_V": float(per_particle.max() / V),
            "peak_speed_any_over_V_whole_run": float(speed_all.max() / V),
            "top10": top, "peak_horizontal_over_V_by_start": by_class,
            "window_ms": 1e3 * window, "diagnostic": diag,
            "peak_horizontal_per_frame_over_V": {f"{1e3 * (tt - t_hit):.1f} ms": float(p / V)
                                                 for tt, p in zip(t[use], peak_frame)}}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--resolutions", default="8,16", help="cells per 0.005 m spacing, comma-separated")
    parser.add_argument("--end", type=float, default=0.2, help="simulated end time [s]")
    parser.add_argument("--rate", type=float, default=2000.0, help="frames per second stored")
    parser.add_argument("--window", type=float, default=0.005, help="time searched after the floor first acts [s]")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--no-run", action="store_true", help="theory only")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a scene override (JSON value), e.g. scene.particle_spacing=0.01; repeatable")
    parser.add_argument("--sound-factor", type=float, default=None,
                        help="physics.sound_speed = F √(2 g H), H the block's top at release (0.22 m); default 20")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/impact-theory-cpu.json")
    args = parser.parse_args()
    report = {"V": V, "date": time.strftime("%Y-%m-%d"),
              "theory": theory([int(c) for c in args.resolutions.split(",")])}
    print(f"\nV = {V:.3f} m/s; theory's post-impact velocity / V averaged over a spacing cube (and at its centre)")
    print(f"{'cells/0.005':>11} {'spacing':>8} {'cube':>7} {'horizontal':>10} {'vertical':>9} {'at centre':>9}")
    for r in report["theory"]["rows"]:
        print(f"{r['cells_per_0.005']:>11} {r['spacing']:>8.4f} {r['cube']:>7} {r['horizontal']:>10.3f} "
              f"{r['vertical']:>9.3f} {r['horizontal_at_centre']:>9.3f}")
    if not args.no_run:
        wp.init()
        overrides = {k: json.loads(v) for k, v in (item.split("=", 1) for item in args.set)}
        if args.sound_factor is not None:
            overrides["physics.sound_speed"] = args.sound_factor * float(np.sqrt(2 * G * (DROP + HEIGHT)))
        report["overrides"] = overrides
        sim = simulate(args.end, args.rate, args.window, wp.get_device(args.device).alias, overrides)
        report["simulation"] = sim
        print(f"\nsimulation: {sim['summary']['particles']} particles, c0 = {sim['summary']['sound_speed']:.2f} m/s "
              f"({sim['summary']['sound_speed'] / V:.1f} V), dt {1e3 * sim['summary']['dt']:.3f} ms, "
              f"{sim['summary']['wall_s']:.0f} s; impact at {sim['impact_time']:.4f} s (free fall "
              f"{sim['impact_time_free_fall']:.4f} s), bottom layer arrives at {sim['bottom_layer_arrival_speed_over_V']:.2f} V")
        print(f"peak horizontal speed in {sim['window_ms']:.0f} ms from the floor's first touch: {sim['peak_horizontal_over_V']:.2f} V")
        for row in sim["top10"]:
            print(f"  {row['max_horizontal_over_V']:.2f} V (vertical {row['vertical_then_over_V']:+.2f} V) at "
                  f"+{row['at_ms_after_impact']:.1f} ms  {row['where']}")
        low = {k: v for k, v in sim["peak_horizontal_over_V_by_start"].items() if k.startswith(("bottom", "layer 1 "))}
        print("fastest by start: " + ", ".join(f"{k} {v:.2f}" for k, v in low.items()))
        def theory_row(cube):  # the finest resolution's row at the run's spacing
            return next(r for r in report["theory"]["rows"][::-1]
                        if abs(r["spacing"] - sim["spacing"]) < 1e-9 and r["cube"] == cube)

        edge, corner = theory_row("edge"), theory_row("corner")
        a = sim["bottom_layer_arrival_speed_over_V"]  # the theory is linear in the impact speed
        print(f"theory at this spacing: edge {edge['horizontal']:.2f} V, corner {corner['horizontal']:.2f} V "
              f"(at the arrival speed: {a * edge['horizontal']:.2f} V, {a * corner['horizontal']:.2f} V); simulated "
              f"{sim['peak_horizontal_over_V_by_start']['bottom edge']:.2f} V, "
              f"{sim['peak_horizontal_over_V_by_start']['bottom corner']:.2f} V")
        d = sim["diagnostic"]
        print(f"peak pressure: bottom layer {d['peak_pressure_bottom_layer_Pa'] / 1e3:.1f} kPa at "
              f"+{d['peak_pressure_bottom_layer_at_ms']:.1f} ms, bottom two layers "
              f"{d['peak_pressure_bottom_two_layers_Pa'] / 1e3:.1f} kPa (ρ c0 V = {d['rho_c0V_Pa'] / 1e3:.1f} kPa)")
        for name in ("before_impact", "half_peak", "peak"):
            r = d[name]
            print(f"  {name} (+{r['ms_after_impact']:.1f} ms): " + "; ".join(
                f"{who} ρ {r[who]['rho']:.1f} p {r[who]['p_Pa'] / 1e3:.1f} kPa n {r[who]['neighbours_within_h']} "
                f"vh {r[who]['vh_over_V']:.2f} V y {r[who]['y_over_s']:.2f} s" for who in ("fastest_edge", "bottom_centre"))
                  + f"; edge mean p {r['bottom_edge_mean_p_Pa'] / 1e3:.1f} kPa, interior-face mean p "
                  f"{r['bottom_face_interior_mean_p_Pa'] / 1e3:.1f} kPa")
        im = d["impulse_over_rhoV_m"]
        print(f"pressure impulse / (ρ V) [mm]: simulated edge {1e3 * im['bottom_edge_mean']:.2f} (fastest "
              f"{1e3 * im['fastest_edge']:.2f}), corner {1e3 * im['bottom_corner_mean']:.2f}, bottom centre "
              f"{1e3 * im['bottom_centre']:.2f}; theory's cube means edge {1e3 * edge['phi_cube']:.2f}, corner "
              f"{1e3 * corner['phi_cube']:.2f}, bottom centre {1e3 * edge['phi_bottom_centre_cube']:.2f}")
        iu = d["impulse_until_peak_over_rhoV_m"]
        print(f"  until the edge's peak (+{iu['until_ms']:.1f} ms): edge {1e3 * iu['bottom_edge_mean']:.2f} (fastest "
              f"{1e3 * iu['fastest_edge']:.2f}), corner {1e3 * iu['bottom_corner_mean']:.2f}, bottom centre "
              f"{1e3 * iu['bottom_centre']:.2f}")
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
