"""Offline check (issue 15 edge jet): voxsph's discrete pressure-gradient operator applied to the *theory's*
pressure impulse P = ρ V φ (impact_theory.solve_impulse), on the particle lattice at contact. If SPH's operator
alone, fed the exact impulse, already gives ~2 V at the edge, the excess is the operator at the free edge; if it
gives ~1.15 V, the excess is in the pressure field WCSPH makes.

    python benchmarks/impact_operator.py [--cells 8]
"""
import argparse
import math

import numpy as np
from scipy.spatial import cKDTree

import impact_theory as it
from simulator.sph.params import gradient_scale, lattice_mass

ap = argparse.ArgumentParser()
ap.add_argument("--cells", type=int, default=8)
args, _ = ap.parse_known_args()
sol = it.solve_impulse(args.cells)
phi, hc = sol["phi"], sol["h"]
nx, ny = phi.shape[0], phi.shape[1]
floor_phi = phi[:, 0, :] + 0.5 * hc  # φ on the floor face (ghost), cell-centred in x, z

for s in it.SPACINGS:
    k = round(s / hc)
    n, m = round(2 * it.HALF / s), round(it.HEIGHT / s)
    # each particle's P: the mean of φ over its lattice cube (the same average the theory's velocities use)
    P = phi.reshape(n, k, m, k, n, k).mean(axis=(1, 3, 5))
    Pf = floor_phi.reshape(n, k, n, k).mean(axis=(1, 3))  # floor φ under each column
    ix, iy, iz = np.meshgrid(np.arange(n), np.arange(m), np.arange(n), indexing="ij")
    x = np.stack([-it.HALF + (ix + .5) * s, (iy + .5) * s, -it.HALF + (iz + .5) * s], -1).reshape(-1, 3)
    Pi = P.reshape(-1)
    # wall samples: voxel centres of the floor's top solid layers, over the whole domain (±0.06)
    g = np.arange(-0.06 + s / 2, 0.06, s)
    wx, wz = np.meshgrid(g, g, indexing="ij")
    wall = np.concatenate([np.stack([wx.ravel(), np.full(wx.size, -(l + .5) * s), wz.ravel()], -1) for l in range(3)])
    inside = (np.abs(wall[:, 0]) < it.HALF) & (np.abs(wall[:, 2]) < it.HALF)
    col = np.clip(((wall[:, [0, 2]] + it.HALF) / s).astype(int), 0, n - 1)
    Pb_theory = np.where(inside, Pf[col[:, 0], col[:, 1]], 0.0)
    h = 2 * s
    rho0 = 1000.0
    mass = lattice_mass(s, h, rho0)
    scale = gradient_scale(s, h, mass, rho0)
    spiky = 45.0 / (math.pi * h**6)

    def grad(d):
        r = np.linalg.norm(d, axis=-1, keepdims=True)
        return np.where((r < h) & (r > 1e-12), -spiky * (h - r) ** 2 * d / np.maximum(r, 1e-12), 0.0)

    tree, wtree = cKDTree(x), cKDTree(wall)

    def du(i, form, wall_p):
        """Δu_i / V = −scale Σ m (P_i + P_j)/ρ0² ∇W (symmetric) or (P_j − P_i) (difference), P = ρ0 V φ: in φ units
        Δu/V = −scale (m/ρ0) Σ (φ_i ± φ_j) ∇W; plus the wall samples (boundary mass = m here, voxel = spacing)."""
        j = np.array([q for q in tree.query_ball_point(x[i], h) if q != i])
        G = grad(x[i] - x[j])
        w = Pi[i] + Pi[j] if form == "symmetric" else Pi[j] - Pi[i]
        a = -scale * mass / rho0 * (w[:, None] * G).sum(0)
        b = np.array(wtree.query_ball_point(x[i], h))
        Gb = grad(x[i] - wall[b])
        if wall_p is not None:
            pb = {"zero": 0.0 * Pb_theory[b], "theory floor": Pb_theory[b], "mirror": Pi[i] + 0 * b}[wall_p]
            wb = Pi[i] + pb if form == "symmetric" else pb - Pi[i]
            a += -scale * mass / rho0 * (wb[:, None] * Gb).sum(0)
        return a

    ex = np.flatnonzero((ix.ravel() == n - 1) & (iy.ravel() == 0) & (iz.ravel() == n // 2 - (0 if n % 2 else 1) + (0 if n % 2 else 0)))[0]
    ex = np.flatnonzero((ix.ravel() == n - 1) & (iy.ravel() == 0) & (iz.ravel() == n // 2))[0]
    co = np.flatnonzero((ix.ravel() == n - 1) & (iy.ravel() == 0) & (iz.ravel() == n - 1))[0]
    ce = np.flatnonzero((ix.ravel() == n // 2) & (iy.ravel() == 0) & (iz.ravel() == n // 2))[0]
    th_e = it.cube_velocity(sol, s, False)["horizontal"]
    th_c = it.cube_velocity(sol, s, True)["horizontal"]
    print(f"\nspacing {s}: theory's cube means edge {th_e:.2f} V, corner {th_c:.2f} V; φ/s edge {Pi[ex] / s:.3f}, "
          f"corner {Pi[co] / s:.3f}, bottom centre {Pi[ce] / s:.3f}")
    print("        form      wall p_b   edge corner")
    for form in ("symmetric", "difference"):
        for wp_ in (None, "zero", "theory floor", "mirror"):
            e, c, z = du(ex, form, wp_), du(co, form, wp_), du(ce, form, wp_)
            print(f"  {form:>10} {str(wp_):>13} {math.hypot(e[0], e[2]):6.2f} {math.hypot(c[0], c[2]):6.2f}  "
                  f"Δu_y at centre {z[1]:+.2f}")

# --sim RESULT.json: the same symmetric fluid operator (no wall term) applied to the simulation's own impulse
# ∫ p dt / (ρ0 V) until the fastest edge particle's peak, on the start lattice (a particle's Δu from it, if the
# positions and densities had stayed put): does the run's own impulse field explain its jet?
import json
import sys
for path in [a for a in sys.argv[1:] if a.endswith(".json")]:
    d = json.load(open(path))["simulation"]
    pp = d["diagnostic"]["per_particle"]
    x0 = np.array(pp["start"]); I = np.array(pp["impulse_until_peak"]); s = d["spacing"]; h = 2 * s
    mass = lattice_mass(s, h, 1000.0); scale = gradient_scale(s, h, mass, 1000.0); spiky = 45.0 / (math.pi * h**6)
    tree = cKDTree(x0)

    def du_sim(i):
        j = np.array([q for q in tree.query_ball_point(x0[i], h) if q != i])
        dd = x0[i] - x0[j]; r = np.linalg.norm(dd, axis=1, keepdims=True)
        G = -spiky * (h - r) ** 2 * dd / r
        return -scale * mass / 1000.0 * ((I[i] + I[j])[:, None] * G).sum(0)

    e = du_sim(pp["fastest_edge"]); c = max(math.hypot(*du_sim(k)[[0, 2]]) for k in pp["corner_ids"])
    print(f"{path}: operator on the run's impulse: fastest edge {math.hypot(e[0], e[2]):.2f} V (run "
          f"{d['peak_horizontal_over_V_by_start']['bottom edge']:.2f}), corner {c:.2f} V (run "
          f"{d['peak_horizontal_over_V_by_start']['bottom corner']:.2f}); I/s edge {I[pp['fastest_edge']] / s:.3f}, "
          f"centre {I[pp['centre']] / s:.3f}")
