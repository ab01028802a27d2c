"""Measurements on trajectory files, against experiments and hydrostatics (validation tests and benchmarks)."""

from __future__ import annotations

import json

import h5py
import numpy as np

GRAVITY = 9.81


def read_run(path):
    """(times (F,), positions (F, N, 3), densities (F, N), parameters dict) of a trajectory file."""
    with h5py.File(path, "r") as f:
        return (f["particles/fluid/position/time"][:], f["particles/fluid/position/value"][:],
                f["particles/fluid/density/value"][:], json.loads(f["parameters"].attrs["parameters"]))


def read_frames(path) -> dict:
    """A trajectory file's frames as arrays: times t (F,), positions x (F, N, 3), velocities v (F, N, 3),
    densities rho (F, N), the run's parameters (dict) and the scene's text ("" if the file has none)."""
    with h5py.File(path, "r") as f:
        return {"t": f["particles/fluid/position/time"][:], "x": f["particles/fluid/position/value"][:],
                "v": f["particles/fluid/velocity/value"][:], "rho": f["particles/fluid/density/value"][:],
                "parameters": json.loads(f["parameters"].attrs["parameters"]),
                "scene_text": f["parameters"].attrs.get("scene_text", "")}


def surge_front(positions: np.ndarray, axis: int = 0, quantile: float = 99.9) -> np.ndarray:
    """Leading edge of the fluid along `axis` per frame [m]: a high quantile, so a lone splashed particle does not
    move the front."""
    return np.percentile(positions[:, :, axis], quantile, axis=1)


def martin_moyce_time(times, column_width: float) -> np.ndarray:
    """Martin & Moyce's dimensionless time T = t √(2g/a), a the column's width [m]."""
    return np.asarray(times) * np.sqrt(2.0 * GRAVITY / column_width)


def martin_moyce_error(times, fronts, column_width: float, reference_csv, t_max: float = 3.0) -> dict:
    """RMS relative error of the surge front against Martin & Moyce's Z = x/a at T = t √(2g/a) ≤ t_max.

    The reference points are compared with the simulated front interpolated at their times; points before the
    first simulated motion or after the last frame are left out.
    """
    ref = np.loadtxt(reference_csv, delimiter=",", skiprows=1)
    T = martin_moyce_time(times, column_width)
    Z = np.asarray(fronts) / column_width
    use = (ref[:, 0] <= t_max) & (ref[:, 0] <= T[-1])
    simulated = np.interp(ref[use, 0], T, Z)
    relative = (simulated - ref[use, 1]) / ref[use, 1]
    return {"points": int(use.sum()), "rms_relative_error": float(np.sqrt(np.mean(relative**2))),
            "max_relative_error": float(np.abs(relative).max()), "mean_relative_error": float(relative.mean()),
            "T": ref[use, 0].tolist(), "Z_reference": ref[use, 1].tolist(), "Z_simulated": simulated.tolist()}


def hydrostatic_profile(positions: np.ndarray, densities: np.ndarray, params: dict, lower, upper,
                        vertical: int = 1) -> dict:
    """Pressure p = k (ρ − ρ0) against ρ0 g depth for one frame: mean ratios in depth bands, apart for the
    interior and for particles within two smoothing lengths of a wall; and the free surface height."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    k, rho0, h, s = params["stiffness"], params["rest_density"], params["h"], params["spacing"]
    pressure = np.maximum(k * (densities - rho0), 0.0)
    surface = float(np.percentile(positions[:, vertical], 99.5) + 0.5 * s)
    depth = surface - positions[:, vertical]
    sides = [a for a in range(3) if a != vertical]
    wall_distance = np.minimum(positions - lower, upper - positions)
    near_wall = (wall_distance[:, sides].min(axis=1) < 2 * h) | (wall_distance[:, vertical] < 2 * h)
    bands = np.arange(2 * h, surface - lower[vertical] - 2 * h + 1e-12, 2 * h)
    rows = []
    for top, bottom in zip(bands[:-1], bands[1:]):
        band = (depth >= top) & (depth < bottom)
        row = {"depth": float(0.5 * (top + bottom))}
        for name, mask in (("interior", band & ~near_wall), ("near_wall", band & near_wall)):
            if mask.any():
                row[name] = float(pressure[mask].mean() / (rho0 * GRAVITY * depth[mask].mean()))
        rows.append(row)
    return {"surface": surface, "bands": rows,
            "worst_interior": max((abs(r["interior"] - 1) for r in rows if "interior" in r), default=float("nan")),
            "worst_near_wall": max((abs(r["near_wall"] - 1) for r in rows if "near_wall" in r), default=float("nan"))}



def full_support_count(spacing: float, h: float) -> int:
    """Neighbours within h (itself included) of a point of the cubic lattice of pitch `spacing`."""
    reach = int(np.ceil(h / spacing))
    i = np.arange(-reach, reach + 1)
    r2 = (i[:, None, None] ** 2 + i[None, :, None] ** 2 + i[None, None, :] ** 2) * spacing**2
    return int(np.count_nonzero(r2 < h * h))


def interior_hydrostatic(positions: np.ndarray, densities: np.ndarray, params: dict, up: int = 1) -> dict:
    """Pressure p = k (ρ − ρ0) against ρ0 g depth in still water of any tank shape (a mesh tank's walls are not a
    box): the interior is the particles whose support holds at least 95% of a full lattice's neighbours (so more
    than about h from every wall and the surface) and more than 2h deep; the surface is the 99.5% height plus
    half a spacing, as hydrostatic_profile's. Mean ratios in depth bands of 2h and the worst band's error, as
    tank_at_rest is scored."""
    from scipy.spatial import cKDTree

    k, rho0, h, s = params["stiffness"], params["rest_density"], params["h"], params["spacing"]
    live = np.isfinite(positions).all(axis=1)
    x, rho = positions[live], densities[live]
    counts = cKDTree(x).query_ball_point(x, r=h * (1 - 1e-6), return_length=True)
    surface = float(np.percentile(x[:, up], 99.5) + 0.5 * s)
    depth = surface - x[:, up]
    interior = (counts >= 0.95 * full_support_count(s, h)) & (depth > 2 * h)
    pressure = np.maximum(k * (rho - rho0), 0.0)
    bands = []
    for top in np.arange(2 * h, depth.max() + 1e-12, 2 * h):
        band = interior & (depth >= top) & (depth < top + 2 * h)
        if band.sum() >= 10:  # a band of a few particles is a corner of the tank, not a mean
            bands.append({"depth": float(depth[band].mean()), "particles": int(band.sum()),
                          "ratio": float(pressure[band].mean() / (rho0 * GRAVITY * depth[band].mean()))})
    return {"surface": surface, "interior_particles": int(interior.sum()), "bands": bands,
            "worst_interior": max((abs(b["ratio"] - 1) for b in bands), default=float("nan"))}


def density_noise(positions: np.ndarray, densities: np.ndarray, h: float, rest_density: float,
                  min_neighbours: int = 20) -> float:
    """RMS over interior particles (`min_neighbours` or more within h) of (ρ_i − their neighbours' mean ρ) / ρ0: the
    part of one frame's density that no smooth field explains (issue 15's density noise)."""
    from scipy.spatial import cKDTree

    near = cKDTree(positions).query_ball_point(positions, h)
    jumps = [(densities[i] - densities[j].mean()) / rest_density for i, j in enumerate(near) if len(j) >= min_neighbours]
    return float(np.sqrt(np.mean(np.square(jumps)))) if jumps else 0.0


def risen(positions: np.ndarray, spacing: float, up: int = 1, top: float | None = None) -> int:
    """Particles that rise more than a spacing above the highest start (`top`, default the first frame's) at some
    frame (issue 15's spray count). Absent particles' NaN rows (runs with emitters or sinks) never count."""
    top = np.nanmax(positions[0][:, up]) if top is None else top
    with np.errstate(invalid="ignore"):
        return int((positions[:, :, up] > top + spacing).any(axis=0).sum())


def emitted_starts(scene_text: str, spacing: float, support: float, up: int = 1) -> tuple:
    """(highest point, fastest speed) of the nozzles a run's scene declares, (-inf, 0) without emitters: an emitted
    particle starts on its nozzle's lattice (an inlet's: its buffer's back) with its speed, so both count as a start
    (spray_scores). support: the run's h [m], an inlet's buffer depth."""
    import tomllib

    from ..config import emitters_from
    from ..sph.emitters import resolve

    # as the run resolved them (a rate becomes a speed over the nozzle's lattice); the end only clips stop times
    nozzles = [resolve(e, spacing, float("inf"), support=support)
               for e in emitters_from(tomllib.loads(scene_text), "the run's scene")]
    return (max((float(n.points[:, up].max()) for n in nozzles), default=-np.inf),
            max((float(np.linalg.norm(n.velocity)) for n in nozzles), default=0.0))


def spray_scores(path, up: int = 1) -> dict:
    """Issue 15's scores of a run file (gravity along −axis `up`): the fastest particle against the free-fall speed
    from the highest start to the lowest point reached (with the fastest start's speed), the particles risen over
    a spacing above the highest start, the max speed from 0.1 s on against still water's 0.05 √(gH), and the
    energy budget's largest gain, final change and the start's elastic energy over its potential."""
    with h5py.File(path, "r") as f:
        x = f["particles/fluid/position/value"][:]
        v = f["particles/fluid/velocity/value"][:]
        rho = f["particles/fluid/density/value"][:]
        t = f["particles/fluid/position/time"][:]
        parameters = json.loads(f["parameters"].attrs["parameters"])
        spacing = parameters["spacing"]
        energy = {k: f[f"observables/energy_{k}/value"][:] for k in ("potential", "elastic", "change")}
        nozzle_top, nozzle_speed = emitted_starts(f["parameters"].attrs.get("scene_text", ""), spacing,
                                                  parameters["h"], up)
    with np.errstate(invalid="ignore"):  # absent particles' NaN rows (writer.py) are left out by the nan-reductions
        seeded = np.isfinite(x[0]).all(axis=1)
        first_top = float(x[0][seeded, up].max()) if seeded.any() else -np.inf
        top, low = max(first_top, nozzle_top), float(np.nanmin(x[:, :, up]))
        start_speed = max(float(np.linalg.norm(v[0][seeded], axis=1).max(initial=0.0)), nozzle_speed)
        speed = np.nan_to_num(np.linalg.norm(v, axis=2), nan=0.0).max(axis=1)  # an empty frame's is 0
    free_fall = float(np.sqrt(2 * GRAVITY * (top - low) + start_speed**2))
    # the highest a particle could rise on its own start's energy: its height plus v² / 2g (a jet's splash may climb
    # above its nozzle; a block dropped from rest has head = top)
    head = max(float((x[0][seeded, up] + np.sum(v[0][seeded] ** 2, axis=1) / (2 * GRAVITY)).max(initial=-np.inf)),
               nozzle_top + nozzle_speed**2 / (2 * GRAVITY))
    late = speed[t >= 0.1]
    # still water's bound needs the depth of the first frame's water; a run that starts empty has none
    depth = top - float(x[0][seeded, up].min()) + spacing if seeded.any() else None
    potential0 = energy["potential"][0]
    still = seeded.any() and start_speed == 0.0 and nozzle_speed == 0.0
    # still water's pressure, the mean over the last 0.1 s of frames (the acoustic noise averaged out)
    last = t >= t[-1] - 0.1 - 1e-9
    hydrostatic = interior_hydrostatic(x[last].mean(axis=0), rho[last].mean(axis=0), parameters, up) \
        if still and t[-1] >= 0.1 else None
    last_frame = interior_hydrostatic(x[-1], rho[-1], parameters, up) if hydrostatic else None
    return {"max_speed": float(speed.max()), "free_fall_speed": free_fall,
            "speed_over_free_fall": float(speed.max() / free_fall), "risen": risen(x, spacing, up, top),
            "risen_over_head": risen(x, spacing, up, head),
            "energy_gain": float(energy["change"].max()), "energy_change_final": float(energy["change"][-1]),
            "elastic_at_start_over_potential": float(energy["elastic"][0] / potential0) if potential0 else 0.0,
            "max_speed_after_0.1s": float(late.max()) if len(late) else None,
            "still_bound_0.05_sqrt_gH": 0.05 * float(np.sqrt(GRAVITY * depth)) if depth is not None else None,
            "still_pressure_worst_interior": hydrostatic["worst_interior"] if hydrostatic else None,
            "still_pressure_worst_interior_last_frame": last_frame["worst_interior"] if last_frame else None,
            "still_pressure_bands": hydrostatic["bands"] if hydrostatic else None}
