"""Warp kernels of the voxelizer; the same code runs on `cpu` and `cuda`. Orchestration is in methods.py.

All geometry is in voxel index space (float64): voxel (i, j, k) is the box [i, i+1] × [j, j+1] × [k, k+1], its
centre (i + ½, j + ½, k + ½). A column along axis a is the line through the centres of the voxels that share the
other two indices (b, c) = ((a + 1) % 3, (a + 2) % 3); (b, c, a) is right-handed, so a triangle wound
counter-clockwise in the (b, c) plane faces +a.

Voxels are stored flat, C order over (i, j, k): index (i · ny + j) · nz + k.
State bits per voxel: bit a (0..2) = inside by the winding along axis a (or inside the depth-map span, for the
paper's method); bit 3 + a = the column along axis a is unbalanced (it passed through a hole of an open mesh).
"""

import warp as wp

INSIDE_BIT = 1
UNBALANCED_BIT = 8
#: counters written by `combine_conservative`
COUNTER_UNDECIDED = 0
COUNTER_DISAGREE = 1
COUNTER_SHELL_GAPS = 2


@wp.func
def edge_side(ax: wp.float64, ay: wp.float64, bx: wp.float64, by: wp.float64,
              px: wp.float64, py: wp.float64) -> int:
    """+1 if p lies left of the directed edge a→b, -1 if right; never 0.

    Points on the edge are decided by simulation of simplicity (p moved by (ε, ε²)). The edge is evaluated in
    one canonical direction so that the two triangles sharing it get exactly opposite answers: a column through
    a shared edge or vertex then hits exactly one of the triangles around it (watertight crossings).
    """
    flip = 1
    if bx < ax or (bx == ax and by < ay):
        tx = ax
        ty = ay
        ax = bx
        ay = by
        bx = tx
        by = ty
        flip = -1
    e = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
    side = 1
    if e < wp.float64(0.0):
        side = -1
    elif e == wp.float64(0.0):
        # de/dε = -(by - ay), then de/dε² = (bx - ax) > 0 in canonical order
        if by > ay:
            side = -1
    return side * flip


@wp.func
def column_hit(x0: wp.float64, y0: wp.float64, x1: wp.float64, y1: wp.float64, x2: wp.float64, y2: wp.float64,
               px: wp.float64, py: wp.float64) -> int:
    """0 if the column through (px, py) misses the projected triangle, else its facing (+1 or -1)."""
    s0 = edge_side(x0, y0, x1, y1, px, py)
    s1 = edge_side(x1, y1, x2, y2, px, py)
    s2 = edge_side(x2, y2, x0, y0, px, py)
    if s0 == s1 and s1 == s2:
        return s0
    return 0


@wp.func
def column_range(lo: wp.float64, hi: wp.float64, n: int) -> wp.vec2i:
    """Columns whose centre (i + ½) lies in [lo, hi], clipped to [0, n)."""
    first = wp.max(int(wp.ceil(lo - wp.float64(0.5))), 0)
    last = wp.min(int(wp.floor(hi - wp.float64(0.5))), n - 1)
    return wp.vec2i(first, last)


@wp.kernel
def find_crossings(verts: wp.array(dtype=wp.vec3d), tris: wp.array(dtype=wp.vec3i), axis: int, nb: int, nc: int,
                   write: int, offsets: wp.array(dtype=wp.int32), cursor: wp.array(dtype=wp.int32),
                   depth: wp.array(dtype=wp.float64), delta: wp.array(dtype=wp.int32)):
    """Every crossing of every column along `axis` with triangle tid.

    write == 0: only count crossings per column into `cursor`. write == 1: store each crossing's depth along the
    axis and its winding change (+1 entering, -1 leaving) at offsets[column] + (running count in `cursor`).
    """
    t = wp.tid()
    tri = tris[t]
    v0 = verts[tri[0]]
    v1 = verts[tri[1]]
    v2 = verts[tri[2]]
    b = (axis + 1) % 3
    c = (axis + 2) % 3
    x0 = v0[b]
    y0 = v0[c]
    x1 = v1[b]
    y1 = v1[c]
    x2 = v2[b]
    y2 = v2[c]
    area2 = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
    if area2 == wp.float64(0.0):
        return  # edge-on to the columns: a column moved by (ε, ε²) misses it
    rb = column_range(wp.min(wp.min(x0, x1), x2), wp.max(wp.max(x0, x1), x2), nb)
    rc = column_range(wp.min(wp.min(y0, y1), y2), wp.max(wp.max(y0, y1), y2), nc)
    for ib in range(rb[0], rb[1] + 1):
        px = wp.float64(ib) + wp.float64(0.5)
        for ic in range(rc[0], rc[1] + 1):
            py = wp.float64(ic) + wp.float64(0.5)
            facing = column_hit(x0, y0, x1, y1, x2, y2, px, py)
            if facing != 0:
                column = ib * nc + ic
                slot = wp.atomic_add(cursor, column, 1)
                if write == 1:
                    l1 = ((px - x0) * (y2 - y0) - (py - y0) * (x2 - x0)) / area2
                    l2 = ((x1 - x0) * (py - y0) - (y1 - y0) * (px - x0)) / area2
                    depth[offsets[column] + slot] = v0[axis] + l1 * (v1[axis] - v0[axis]) + l2 * (v2[axis] - v0[axis])
                    delta[offsets[column] + slot] = -facing  # a face turned towards +axis is where the ray leaves


@wp.func
def voxel_index(axis: int, ib: int, ic: int, k: int, ny: int, nz: int) -> int:
    """Flat index of voxel k of column (ib, ic) along `axis`."""
    i = k
    j = ib
    l = ic
    if axis == 1:
        i = ic
        j = k
        l = ib
    elif axis == 2:
        i = ib
        j = ic
        l = k
    return (i * ny + j) * nz + l


@wp.func
def sort_column(depth: wp.array(dtype=wp.float64), delta: wp.array(dtype=wp.int32), start: int, n: int):
    """Insertion sort of one column's crossings by depth (columns hold a handful)."""
    for a in range(start + 1, start + n):
        d = depth[a]
        w = delta[a]
        b = a - 1
        while b >= start and depth[b] > d:
            depth[b + 1] = depth[b]
            delta[b + 1] = delta[b]
            b -= 1
        depth[b + 1] = d
        delta[b + 1] = w


@wp.kernel
def classify_by_winding(offsets: wp.array(dtype=wp.int32), counts: wp.array(dtype=wp.int32),
                        depth: wp.array(dtype=wp.float64), delta: wp.array(dtype=wp.int32), axis: int, nc: int,
                        nk: int, ny: int, nz: int, state: wp.array(dtype=wp.uint8)):
    """Peel every depth layer of one column: a voxel is inside where the winding number at its centre is non-zero."""
    column = wp.tid()
    start = offsets[column]
    n = counts[column]
    sort_column(depth, delta, start, n)
    total = int(0)
    for m in range(start, start + n):
        total += delta[m]
    unbalanced = wp.uint8(0)
    if total != 0:
        unbalanced = wp.uint8(UNBALANCED_BIT << axis)
    ib = column / nc
    ic = column - ib * nc
    winding = int(0)
    m = start
    for k in range(nk):
        centre = wp.float64(k) + wp.float64(0.5)
        while m < start + n and depth[m] < centre:
            winding += delta[m]
            m += 1
        bits = unbalanced
        if winding != 0:
            bits = bits | wp.uint8(INSIDE_BIT << axis)
        if bits != wp.uint8(0):
            idx = voxel_index(axis, ib, ic, k, ny, nz)
            state[idx] = state[idx] | bits


@wp.kernel
def classify_by_depth_maps(offsets: wp.array(dtype=wp.int32), counts: wp.array(dtype=wp.int32),
                           depth: wp.array(dtype=wp.float64), axis: int, nc: int, nk: int, ny: int, nz: int,
                           state: wp.array(dtype=wp.uint8), boundary: wp.array(dtype=wp.uint8)):
    """The paper's eq. 7 for the two faces normal to `axis`: the nearest crossing seen from each face is boundary,
    and what lies between the two is taken as inside this view."""
    column = wp.tid()
    start = offsets[column]
    n = counts[column]
    if n == 0:
        return
    near = depth[start]
    far = depth[start]
    for m in range(start, start + n):
        near = wp.min(near, depth[m])
        far = wp.max(far, depth[m])
    ib = column / nc
    ic = column - ib * nc
    k_near = wp.clamp(int(wp.floor(near)), 0, nk - 1)
    k_far = wp.clamp(int(wp.ceil(far)) - 1, 0, nk - 1)  # seen from the far face: the voxel below a plane hit
    boundary[voxel_index(axis, ib, ic, k_near, ny, nz)] = wp.uint8(1)
    boundary[voxel_index(axis, ib, ic, k_far, ny, nz)] = wp.uint8(1)
    for k in range(k_near, k_far + 1):
        centre = wp.float64(k) + wp.float64(0.5)
        if centre >= near and centre <= far:
            idx = voxel_index(axis, ib, ic, k, ny, nz)
            state[idx] = state[idx] | wp.uint8(INSIDE_BIT << axis)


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
        i = ia
        j = ib
        k = ic
        if c == 0:
            i = ic
            j = ia
            k = ib
        elif c == 1:
            i = ib
            j = ic
            k = ia
        centre = wp.vec3d(wp.float64(i) + half, wp.float64(j) + half, wp.float64(k) + half)
        sep = box_triangle_separation(v0 - centre, v1 - centre, v2 - centre)
        idx = (i * shape[1] + j) * shape[2] + k
        # every writer stores the same value, so concurrent stores need no atomics
        if sep < wp.float64(0.0):
            touches_open[idx] = wp.uint8(1)
        elif sep == wp.float64(0.0):
            touches_closed[idx] = wp.uint8(1)


@wp.kernel
def combine_conservative(state: wp.array(dtype=wp.uint8), touches_open: wp.array(dtype=wp.uint8),
                         touches_closed: wp.array(dtype=wp.uint8), counters: wp.array(dtype=wp.int32),
                         boundary: wp.array(dtype=wp.uint8), interior: wp.array(dtype=wp.uint8)):
    """Inside by majority of the axes whose column is balanced; boundary where the surface passes through the
    voxel, or touches it and the voxel is inside (so a face lying on a voxel plane marks one layer, not two)."""
    idx = wp.tid()
    s = int(state[idx])
    known = int(0)
    votes = int(0)
    for a in range(3):
        if (s >> (3 + a)) & 1 == 0:
            known += 1
            votes += (s >> a) & 1
    inside = 2 * votes > known
    if known == 0 or 2 * votes == known:
        wp.atomic_add(counters, COUNTER_UNDECIDED, 1)
    elif votes != 0 and votes != known:
        wp.atomic_add(counters, COUNTER_DISAGREE, 1)
    on_surface = touches_open[idx] != wp.uint8(0) or (inside and touches_closed[idx] != wp.uint8(0))
    boundary[idx] = wp.uint8(0)
    interior[idx] = wp.uint8(0)
    if on_surface:
        boundary[idx] = wp.uint8(1)
    elif inside:
        interior[idx] = wp.uint8(1)


@wp.kernel
def combine_depth_maps(state: wp.array(dtype=wp.uint8), boundary: wp.array(dtype=wp.uint8),
                       interior: wp.array(dtype=wp.uint8)):
    """The paper's inside: within the depth-map span of all three axes (a sealed cavity is filled)."""
    idx = wp.tid()
    interior[idx] = wp.uint8(0)
    if boundary[idx] == wp.uint8(0) and (int(state[idx]) & 7) == 7:
        interior[idx] = wp.uint8(1)


@wp.kernel
def pack_along_z(plane: wp.array(dtype=wp.uint8), nz: int, nbytes: int, packed: wp.array(dtype=wp.uint8)):
    """The paper's storage (section 4.2): 8 voxels of a column per byte, voxel k at bit k % 8 of byte k // 8."""
    tid = wp.tid()
    column = tid / nbytes
    byte = tid - column * nbytes
    value = int(0)
    for bit in range(8):
        k = byte * 8 + bit
        if k < nz:
            if plane[column * nz + k] != wp.uint8(0):
                value = value | (1 << bit)
    packed[tid] = wp.uint8(value)


@wp.kernel
def count_shell_gaps(boundary: wp.array(dtype=wp.uint8), interior: wp.array(dtype=wp.uint8), nx: int, ny: int,
                     nz: int, counters: wp.array(dtype=wp.int32)):
    """Interior voxels with a free 26-neighbour: places where the boundary shell does not separate material from
    free space, so a particle could step from one into the other. The conservative method leaves none (the segment
    between the two centres crosses the surface in one of the two voxels, which is then boundary)."""
    idx = wp.tid()
    if interior[idx] == wp.uint8(0):
        return
    k = idx % nz
    j = (idx / nz) % ny
    i = idx / (ny * nz)
    for di in range(-1, 2):
        for dj in range(-1, 2):
            for dk in range(-1, 2):
                a = i + di
                b = j + dj
                c = k + dk
                if a >= 0 and a < nx and b >= 0 and b < ny and c >= 0 and c < nz:
                    n = (a * ny + b) * nz + c
                    if boundary[n] == wp.uint8(0) and interior[n] == wp.uint8(0):
                        wp.atomic_add(counters, COUNTER_SHELL_GAPS, 1)
                        return
