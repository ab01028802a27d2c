"""The voxelizer's second stage on the device: the surface voxels, every voxel a triangle touches (a separating-
axis test of the triangle against the voxel's box), found per triangle over its footprint's columns. This is
what the six depth maps cannot see: a thin wall or a cavity's far side. Orchestration is in methods.py.

All geometry is in voxel index space (float64): voxel (i, j, k) is the box [i, i+1] × [j, j+1] × [k, k+1], its
centre (i + ½, j + ½, k + ½). A column along axis a is the line through the centres of the voxels that share the
other two indices (b, c) = ((a + 1) % 3, (a + 2) % 3); (b, c, a) is right-handed, so a triangle wound
counter-clockwise in the (b, c) plane faces +a.

Voxels are stored flat, C order over (i, j, k): index (i · ny + j) · nz + k.
"""

import warp as wp

from .column_kernels import column_voxel


@wp.func
def axis_separation(v0: wp.vec3d, v1: wp.vec3d, v2: wp.vec3d, ax: wp.vec3d) -> wp.float64:
    """Gap between the triangle's and the unit box's projections on `ax` (< 0 overlap, 0 touch, > 0 apart)."""
    if ax[0] == wp.float64(0.0) and ax[1] == wp.float64(0.0) and ax[2] == wp.float64(0.0):
        return wp.float64(-1.0e300)  # parallel edges give no axis
    r = wp.float64(0.5) * (wp.abs(ax[0]) + wp.abs(ax[1]) + wp.abs(ax[2]))
    p0 = wp.dot(v0, ax)
    p1 = wp.dot(v1, ax)
    p2 = wp.dot(v2, ax)
    lo = wp.min(wp.min(p0, p1), p2)
    hi = wp.max(wp.max(p0, p1), p2)
    return wp.max(lo - r, -r - hi)


@wp.func
def box_triangle_separation(v0: wp.vec3d, v1: wp.vec3d, v2: wp.vec3d) -> wp.float64:
    """Separating-axis test of a triangle (relative to a voxel centre) against the voxel: the largest gap over
    the 13 axes. < 0: the triangle meets the voxel's open interior; 0: it touches only its faces; > 0: apart."""
    e0 = v1 - v0
    e1 = v2 - v1
    e2 = v0 - v2
    sep = axis_separation(v0, v1, v2, wp.cross(e0, e1))
    for a in range(3):
        unit = wp.vec3d(wp.float64(0.0), wp.float64(0.0), wp.float64(0.0))
        unit[a] = wp.float64(1.0)
        sep = wp.max(sep, axis_separation(v0, v1, v2, unit))
        sep = wp.max(sep, axis_separation(v0, v1, v2, wp.cross(unit, e0)))
        sep = wp.max(sep, axis_separation(v0, v1, v2, wp.cross(unit, e1)))
        sep = wp.max(sep, axis_separation(v0, v1, v2, wp.cross(unit, e2)))
    return sep


@wp.func
def dominant_axis(n: wp.vec3d) -> int:
    ax = wp.abs(n[0])
    ay = wp.abs(n[1])
    az = wp.abs(n[2])
    if ax >= ay and ax >= az:
        return 0
    if ay >= az:
        return 1
    return 2


@wp.func
def touch_range(lo: wp.float64, hi: wp.float64, n: int) -> wp.vec2i:
    """Voxels i whose closed box [i, i+1] meets [lo, hi], clipped to [0, n)."""
    return wp.vec2i(wp.max(int(wp.ceil(lo)) - 1, 0), wp.min(int(wp.floor(hi)), n - 1))


@wp.func
def surface_footprint(v0: wp.vec3d, v1: wp.vec3d, v2: wp.vec3d, shape: wp.vec3i) -> wp.vec4i:
    """The triangle's columns along its dominant normal axis: (first a, first b, count a, count b)."""
    c = dominant_axis(wp.cross(v1 - v0, v2 - v0))
    a = (c + 1) % 3
    b = (c + 2) % 3
    ra = touch_range(wp.min(wp.min(v0[a], v1[a]), v2[a]), wp.max(wp.max(v0[a], v1[a]), v2[a]), shape[a])
    rb = touch_range(wp.min(wp.min(v0[b], v1[b]), v2[b]), wp.max(wp.max(v0[b], v1[b]), v2[b]), shape[b])
    return wp.vec4i(ra[0], rb[0], wp.max(ra[1] - ra[0] + 1, 0), wp.max(rb[1] - rb[0] + 1, 0))


@wp.kernel
def count_surface_columns(verts: wp.array(dtype=wp.vec3d), tris: wp.array(dtype=wp.vec3i), shape: wp.vec3i,
                          counts: wp.array(dtype=wp.int32)):
    """Columns each triangle covers along its dominant axis: the work of `mark_surface`, one thread a column."""
    t = wp.tid()
    tri = tris[t]
    f = surface_footprint(verts[tri[0]], verts[tri[1]], verts[tri[2]], shape)
    counts[t] = f[2] * f[3]


@wp.func
def owner_of(offsets: wp.array(dtype=wp.int32), n: int, item: int) -> int:
    """The last t with offsets[t] <= item (binary search over the exclusive scan)."""
    lo = int(0)
    hi = n - 1
    while lo < hi:
        mid = (lo + hi + 1) / 2
        if offsets[mid] <= item:
            lo = mid
        else:
            hi = mid - 1
    return lo


@wp.kernel
def mark_surface(verts: wp.array(dtype=wp.vec3d), tris: wp.array(dtype=wp.vec3i), offsets: wp.array(dtype=wp.int32),
                 ntris: int, shape: wp.vec3i, touches_open: wp.array(dtype=wp.uint8),
                 touches_closed: wp.array(dtype=wp.uint8)):
    """The conservative shell, one thread per (triangle, column along its dominant axis): every voxel the
    triangle passes through (open interior) or touches (closed box). Along a dominant axis the plane spans at most
    a few voxels per column, so every thread does about the same small work whatever the triangle's size."""
    item = wp.tid()
    t = owner_of(offsets, ntris, item)
    tri = tris[t]
    v0 = verts[tri[0]]
    v1 = verts[tri[1]]
    v2 = verts[tri[2]]
    f = surface_footprint(v0, v1, v2, shape)
    q = item - offsets[t]
    n = wp.cross(v1 - v0, v2 - v0)
    c = dominant_axis(n)
    a = (c + 1) % 3
    b = (c + 2) % 3
    ia = f[0] + q / f[3]
    ib = f[1] + q - (q / f[3]) * f[3]
    # the plane's extent along c over the column's square, widened past rounding: the SAT test decides exactly
    lo_c = wp.float64(1.0e300)
    hi_c = wp.float64(-1.0e300)
    for corner in range(4):
        xa = wp.float64(ia + corner % 2)
        xb = wp.float64(ib + corner / 2)
        xc = v0[c] - (n[a] * (xa - v0[a]) + n[b] * (xb - v0[b])) / n[c]
        lo_c = wp.min(lo_c, xc)
        hi_c = wp.max(hi_c, xc)
    lo_c = wp.max(lo_c, wp.min(wp.min(v0[c], v1[c]), v2[c])) - wp.float64(1.0e-6)
    hi_c = wp.min(hi_c, wp.max(wp.max(v0[c], v1[c]), v2[c])) + wp.float64(1.0e-6)
    rc = touch_range(lo_c, hi_c, shape[c])
    half = wp.float64(0.5)
    for ic in range(rc[0], rc[1] + 1):
        v = column_voxel(c, ia, ib, ic)  # voxel ic of the column (ia, ib) along c
        i = v[0]
        j = v[1]
        k = v[2]
        centre = wp.vec3d(wp.float64(i) + half, wp.float64(j) + half, wp.float64(k) + half)
        sep = box_triangle_separation(v0 - centre, v1 - centre, v2 - centre)
        idx = (i * shape[1] + j) * shape[2] + k
        # every writer stores the same value, so concurrent stores need no atomics
        if sep < wp.float64(0.0):
            touches_open[idx] = wp.uint8(1)
        elif sep == wp.float64(0.0):
            touches_closed[idx] = wp.uint8(1)
