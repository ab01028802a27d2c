"""The emitters' device side (issue 19): how near the fluid comes to each point of a layer about to enter, so that
no particle is emitted into another (a nozzle under water, or water backed up to it)."""

from __future__ import annotations

import functools

import warp as wp

from . import sph_kernels as sk
from .cells import CellGrid
from .walks import Points, generated_kernel, points_of, stencil_walk


@wp.func
def nearest_pair(best: float, xi: wp.vec3, j: int, points: Points, c: sk.Constants) -> float:
    return wp.min(best, wp.length_sq(xi - points.x[j]))


@functools.cache
def nearest_fluid_kernel(method: str):
    """out[i] = the squared distance [m²] from new point i to the nearest live particle, c.h2 when none is within h."""
    walk = stencil_walk(nearest_pair, method)

    @generated_kernel
    def nearest_fluid(entering: wp.array(dtype=wp.vec3), x: wp.array(dtype=wp.vec3), first: wp.array(dtype=wp.int32),
                      second: wp.array(dtype=wp.int32), g: CellGrid, c: sk.Constants, out: wp.array(dtype=float)):
        i = wp.tid()
        out[i] = walk(c.h2, entering[i], points_of(x), first, second, g, c)

    return nearest_fluid
