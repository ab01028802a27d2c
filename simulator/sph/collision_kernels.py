"""The paper's collision detection (section 4.3) against the voxel file's solid bits, in Warp kernels.

Particles go to voxel space (eq. 8). Each step marches every particle from its previous to its new position through
every voxel the segment passes (an exact voxel traversal, Amanatides & Woo 1987) and stops at the first solid voxel;
the normal is the gradient of the smoothed solid field there (eq. 9); the velocity loses its normal part (eq. 10);
the new position follows from the projected velocity (eq. 11) and is itself marched. Voxels outside the grid count
as solid: the grid's bounds are the domain's walls.
"""

import warp as wp

NORMAL_RADIUS = wp.constant(2)  # voxels around the hit voxel summed in eq. 9
BACKOFF = wp.constant(1.0e-3)  # voxels kept between a stopped particle and the solid face it reached
RESCUE_RADIUS = wp.constant(2)  # voxels searched around a particle found in a solid voxel for a free one


@wp.struct
class VoxelField:
    """The .vox solid plane (boundary ∪ interior), bits packed along z as in the file, on the device.

    bits: nx·ny·ceil(nz/8) bytes. dims: (nx, ny, nz). origin [m]; inv_size = 1 / voxel size [1/m]; size [m].
    The *_d copies are float64: voxel space is computed in double precision, so that a particle on a voxel face
    is on the same side of it for this code as for exact arithmetic."""

    bits: wp.array(dtype=wp.uint8)
    dims: wp.vec3i
    bytes_z: int
    origin: wp.vec3
    inv_size: float
    size: float
    origin_d: wp.vec3d
    inv_size_d: wp.float64
    size_d: wp.float64


@wp.func
def is_solid(f: VoxelField, i: int, j: int, k: int) -> bool:
    if i < 0 or j < 0 or k < 0 or i >= f.dims[0] or j >= f.dims[1] or k >= f.dims[2]:
        return True
    byte = f.bits[(i * f.dims[1] + j) * f.bytes_z + k / 8]
    return (int(byte) >> (k % 8)) & 1 == 1


@wp.func
def to_voxel_space(x: wp.vec3, f: VoxelField) -> wp.vec3d:
    """Eq. 8: world [m] to continuous voxel coordinates (voxel i spans [i, i+1)), in float64."""
    return wp.cw_mul(wp.vec3d(x) - f.origin_d, wp.vec3d(f.inv_size_d, f.inv_size_d, f.inv_size_d))


@wp.func
def solid_at(x: wp.vec3, f: VoxelField) -> bool:
    p = to_voxel_space(x, f)
    return is_solid(f, int(wp.floor(p[0])), int(wp.floor(p[1])), int(wp.floor(p[2])))


@wp.func
def first_solid_along(p0: wp.vec3d, p1: wp.vec3d, f: VoxelField) -> wp.vec4d:
    """March p0 → p1 (voxel space) through every voxel the segment passes; (t, hit voxel i, j, k) of the first solid
    one, t ∈ [0, 1] the fraction where the segment enters it, or t = 2 when the whole segment is free."""
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    big = wp.float64(1.0e30)
    cell = wp.vec3i(int(wp.floor(p0[0])), int(wp.floor(p0[1])), int(wp.floor(p0[2])))
    if is_solid(f, cell[0], cell[1], cell[2]):
        return wp.vec4d(zero, wp.float64(cell[0]), wp.float64(cell[1]), wp.float64(cell[2]))
    if int(wp.floor(p1[0])) == cell[0] and int(wp.floor(p1[1])) == cell[1] and int(wp.floor(p1[2])) == cell[2]:
        # the segment stays in its (free, convex) voxel, as a step does far more often than not: no faces to
        # cross, and none of the march's three float64 divisions (most of the collision pass's time on a GPU)
        return wp.vec4d(wp.float64(2.0), zero, zero, zero)
    d = p1 - p0
    step = wp.vec3i(0, 0, 0)
    t_max = wp.vec3d(big, big, big)
    t_delta = wp.vec3d(big, big, big)
    for a in range(3):
        if d[a] > zero:
            step[a] = 1
            t_max[a] = (wp.float64(cell[a] + 1) - p0[a]) / d[a]
            t_delta[a] = one / d[a]
        elif d[a] < zero:
            step[a] = -1
            t_max[a] = (wp.float64(cell[a]) - p0[a]) / d[a]
            t_delta[a] = -one / d[a]
    # the segment crosses at most |d|₁ + 3 voxel faces
    budget = int(wp.abs(d[0]) + wp.abs(d[1]) + wp.abs(d[2])) + 4
    for _ in range(budget):
        a = int(0)
        if t_max[1] < t_max[a]:
            a = 1
        if t_max[2] < t_max[a]:
            a = 2
        t = t_max[a]
        if t > one:
            break
        cell[a] = cell[a] + step[a]
        t_max[a] = t_max[a] + t_delta[a]
        if is_solid(f, cell[0], cell[1], cell[2]):
            return wp.vec4d(t, wp.float64(cell[0]), wp.float64(cell[1]), wp.float64(cell[2]))
    return wp.vec4d(wp.float64(2.0), zero, zero, zero)


@wp.func
def solid_gradient(p: wp.vec3d, hit: wp.vec3i, f: VoxelField) -> wp.vec3:
    """Eq. 9: n = Σ_j voxel_j ∇W(|p − x_j|) over the solid voxels around the hit voxel (voxel space, support
    NORMAL_RADIUS + ½); points into the solid."""
    radius = float(NORMAL_RADIUS) + 0.5
    n = wp.vec3(0.0)
    for di in range(-NORMAL_RADIUS, NORMAL_RADIUS + 1):
        for dj in range(-NORMAL_RADIUS, NORMAL_RADIUS + 1):
            for dk in range(-NORMAL_RADIUS, NORMAL_RADIUS + 1):
                i = hit[0] + di
                j = hit[1] + dj
                k = hit[2] + dk
                if is_solid(f, i, j, k):
                    d = wp.vec3(p - wp.vec3d(wp.float64(i) + wp.float64(0.5), wp.float64(j) + wp.float64(0.5),
                                             wp.float64(k) + wp.float64(0.5)))
                    r = wp.length(d)
                    if r < radius and r > 1.0e-6:
                        q = radius - r
                        n -= d * (q * q / r)  # spiky-shaped ∇W: -(h - r)² d / r
    return n


@wp.func
def nearest_free_centre(p: wp.vec3d, f: VoxelField) -> wp.vec4d:
    """The free voxel centre nearest to p (voxel space) among the voxels within RESCUE_RADIUS of p's voxel:
    (centre, 1), or (p, 0) when all of them are solid."""
    cell = wp.vec3i(int(wp.floor(p[0])), int(wp.floor(p[1])), int(wp.floor(p[2])))
    best = wp.float64(1.0e30)
    found = wp.vec4d(p[0], p[1], p[2], wp.float64(0.0))
    for di in range(-RESCUE_RADIUS, RESCUE_RADIUS + 1):
        for dj in range(-RESCUE_RADIUS, RESCUE_RADIUS + 1):
            for dk in range(-RESCUE_RADIUS, RESCUE_RADIUS + 1):
                if not is_solid(f, cell[0] + di, cell[1] + dj, cell[2] + dk):
                    c = wp.vec3d(wp.float64(cell[0] + di) + wp.float64(0.5), wp.float64(cell[1] + dj) + wp.float64(0.5),
                                 wp.float64(cell[2] + dk) + wp.float64(0.5))
                    d = wp.length_sq(c - p)
                    if d < best:
                        best = d
                        found = wp.vec4d(c[0], c[1], c[2], wp.float64(1.0))
    return found


@wp.func
def swept_collision(x_prev: wp.vec3, x: wp.vec3, v: wp.vec3, dt: float, f: VoxelField,
                    counters: wp.array(dtype=wp.int32)):
    """Swept collision of a particle that stepped from x_prev to x with velocity v: stop at the first solid voxel
    between the two, slide along the wall (eqs. 9-11). Returns its position and velocity after it, never inside a
    solid voxel. counters: [wall contacts, particles rescued from a solid voxel].

    The rescue: a particle that starts the step in a solid voxel is moved to the nearest free voxel centre, at rest,
    and counted. No path of this function should put it there (each ends in a voxel the march or `solid_at` found
    free), yet the GPU runs of dragon_box at voxel sizes of ½ and ¼ spacing left one particle on a solid voxel's
    face for the rest of the run (issue 4; the cause is not found): stuck there, a particle would stay for good, so
    it is counted and put back instead. The nearest free centre is not checked for a path to it: inside a wall one
    voxel thick it may lie on the far side."""
    p0 = to_voxel_space(x_prev, f)
    p1 = to_voxel_space(x, f)
    hit = first_solid_along(p0, p1, f)
    start = wp.vec3i(int(wp.floor(p0[0])), int(wp.floor(p0[1])), int(wp.floor(p0[2])))
    if hit[0] == wp.float64(0.0) and wp.vec3i(int(hit[1]), int(hit[2]), int(hit[3])) == start:
        # the march's first look, at the start voxel, found it solid: the rescue
        wp.atomic_add(counters, 1, 1)
        free = nearest_free_centre(p0, f)
        if free[3] > wp.float64(0.0):
            return wp.vec3(f.origin_d + wp.vec3d(free[0], free[1], free[2]) * f.size_d), wp.vec3(0.0)
        return x_prev, wp.vec3(0.0)  # buried deeper than the search: left where it is, and counted every step
    if hit[0] > wp.float64(1.0):
        if is_solid(f, int(wp.floor(p1[0])), int(wp.floor(p1[1])), int(wp.floor(p1[2]))):
            # the march found the segment free but its end is solid: cannot happen in exact arithmetic; counted
            # with the rescues and undone (the start is free)
            wp.atomic_add(counters, 1, 1)
            return x_prev, wp.vec3(0.0)
        return x, v
    wp.atomic_add(counters, 0, 1)
    cell = wp.vec3i(int(hit[1]), int(hit[2]), int(hit[3]))
    entry = p0 + (p1 - p0) * hit[0]
    n = solid_gradient(entry, cell, f)
    if wp.length_sq(n) < 1.0e-12:
        # a symmetric neighbourhood: fall back to the direction of the step
        n = wp.vec3(p1 - p0)
    n_hat = wp.normalize(n)
    v_slide = v - n_hat * wp.dot(v, n_hat)  # eq. 10
    q1 = p0 + wp.vec3d(v_slide) * (wp.float64(dt) * f.inv_size_d)  # eq. 11, in voxel space
    again = first_solid_along(p0, q1, f)
    if again[0] <= wp.float64(1.0):
        # the slide enters a solid too (a corner): stop just before it; the velocity becomes what was travelled,
        # so a particle pinned in a corner cannot store up speed it never moves with
        length = wp.length(q1 - p0)
        keep = wp.max(again[0] - wp.float64(BACKOFF) / wp.max(length, wp.float64(1.0e-9)), wp.float64(0.0))
        q1 = p0 + (q1 - p0) * keep
        v_slide = wp.vec3((q1 - p0) * (f.size_d / wp.float64(dt)))
    final = wp.vec3(f.origin_d + q1 * f.size_d)
    if solid_at(final, f):
        return x_prev, wp.vec3(0.0)  # rounding to float32 put it on a solid face: the previous position is free
    return final, v_slide


@wp.kernel
def collide(x_prev: wp.array(dtype=wp.vec3), x: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3), dt: float,
            f: VoxelField, counters: wp.array(dtype=wp.int32)):
    """`swept_collision` of particle tid, in place (the acceleration pass does it itself when nothing comes between
    them: sph_kernels.acceleration_kernel)."""
    i = wp.tid()
    x_out, v_out = swept_collision(x_prev[i], x[i], v[i], dt, f, counters)
    x[i] = x_out
    v[i] = v_out


@wp.kernel
def point_sample_collide(x: wp.array(dtype=wp.vec3), x_prev: wp.array(dtype=wp.vec3), v: wp.array(dtype=wp.vec3),
                         f: VoxelField, contacts: wp.array(dtype=wp.int32)):
    """The failure the paper describes, kept for comparison: test only the new position; a particle that jumped a
    thin wall in one step lands in free space behind it and is never stopped."""
    i = wp.tid()
    if solid_at(x[i], f):
        wp.atomic_add(contacts, 0, 1)
        x[i] = x_prev[i]
        v[i] = wp.vec3(0.0)
