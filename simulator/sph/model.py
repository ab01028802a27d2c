"""What a run never changes (Newton's Model), and one buffer of what it does (State): the kernels' constants
made from the parameters, the voxel field, the fluid's cells and the wall samples. solver.py steps them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import warp as wp

from . import collision_kernels as ck
from . import sph_kernels as sk
from .cells import CellGrid
from .neighbors import make_cell_grid
from .params import SimParams, poly6_norm, spiky_gradient_norm, viscosity_laplacian_norm
from .wall import WallSamples

#: ∇·r below which particle shifting treats a particle as at a free surface (3 in a full neighbourhood; a flat
#: surface's top layer reads about half its kernel sum: DualSPHysics uses 2.75 in 3-D, Lind et al. 1.5 in 2-D)
SURFACE_DIVERGENCE = 2.75


def make_constants(p: SimParams, voxel_size: float) -> sk.Constants:
    """The kernels' constants of a run: the one place the parameters become the device's numbers."""
    c = sk.Constants()
    c.h = p.h
    c.h2 = p.h * p.h
    c.mass = p.mass
    c.rest_density = p.rest_density
    c.stiffness = p.stiffness
    c.viscosity = p.viscosity
    c.gravity = wp.vec3(*p.gravity)
    c.poly6 = poly6_norm(p.h)
    c.spiky = spiky_gradient_norm(p.h)
    c.visc = viscosity_laplacian_norm(p.h)
    c.boundary_mass = p.mass * (voxel_size / p.spacing) ** 3
    c.av_alpha_c0 = p.artificial_viscosity * p.sound_speed
    c.av_wall_alpha_c0 = (p.artificial_viscosity if p.wall_friction is None else p.wall_friction) * p.sound_speed
    c.av_h = 0.5 * p.h  # the smoothing length of the usual kernels is half of Müller's support radius
    c.muller = 1 if p.formulation == "muller" else 0
    c.shifting = p.shifting
    c.surface_divergence = SURFACE_DIVERGENCE
    # diffusion acts on the integrated (continuity) density only: the summation recomputes it every step
    # (δ (h/2) c0 times the pair's 2 V, V = m / ρ0: sph_kernels.density_diffusion_pair)
    c.diffusion = 0.0
    if p.density == "continuity":
        c.diffusion = p.density_diffusion * c.av_h * p.sound_speed * 2.0 * p.mass / p.rest_density
    c.hydrostatic = p.rest_density / p.stiffness
    return c


def make_voxel_field(solid_packed: np.ndarray, shape, origin, voxel_size: float, device) -> ck.VoxelField:
    """The voxel field the collision and the wall samples read: the .vox solid plane packed along z, as stored,
    with its grid in float32 and float64 (the swept test's)."""
    f = ck.VoxelField()
    f.bits = wp.array(np.ascontiguousarray(solid_packed, dtype=np.uint8).reshape(-1), dtype=wp.uint8, device=device)
    f.dims = wp.vec3i(*shape)
    f.bytes_z = (shape[2] + 7) // 8
    f.origin = wp.vec3(*origin)
    f.inv_size = 1.0 / voxel_size
    f.size = voxel_size
    f.origin_d = wp.vec3d(*origin)
    f.inv_size_d = 1.0 / voxel_size
    f.size_d = voxel_size
    return f


@dataclasses.dataclass
class State:
    """One buffer of the fluid on the device, slot by slot: positions x [m], velocities v [m/s], ids (the original
    index of the particle in each slot) and densities rho [kg/m³]: the continuity's, carried with the state; the
    summation's, one array both buffers share, recomputed each step."""

    x: wp.array
    v: wp.array
    ids: wp.array
    rho: wp.array


@dataclasses.dataclass(frozen=True)
class Model:
    """What a run never changes (Newton's model): the parameters, the kernels' constants, the voxel field, the
    fluid's cells over the domain, and the wall samples (their positions and cell ranges are static; their
    densities `wall.rho` are the one array in it a step rewrites, from the state it starts from)."""

    params: SimParams
    constants: sk.Constants
    field: ck.VoxelField
    cells: CellGrid
    wall: WallSamples
    device: wp.context.Device

    @staticmethod
    def build(params: SimParams, solid_packed, grid_shape, grid_origin, voxel_size, domain, device=None) -> "Model":
        """The model of a run: solid_packed the .vox solid plane packed along z, grid_shape/grid_origin [m]/
        voxel_size [m] its grid, domain (lower, upper) [m] the fluid's box (its walls)."""
        dev = wp.get_device(device)
        constants = make_constants(params, voxel_size)
        field = make_voxel_field(solid_packed, grid_shape, grid_origin, voxel_size, dev)
        cells = make_cell_grid(domain[0], domain[1], params.h)
        return Model(params, constants, field, cells, WallSamples(field, cells, constants, params.h, dev), dev)
