"""The voxelizer's first stage on the device: every triangle's crossings with the voxel columns along each axis,
then each column's voxels classified inside or out, by the winding of its crossings (the conservative method) or
by the span between the first and last crossing (the paper's six depth maps). The same code runs on `cpu` and
`cuda`; orchestration is in methods.py.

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
def column_voxel(axis: int, ib: int, ic: int, k: int) -> wp.vec3i:
    """(i, j, l) of voxel k of column (ib, ic) along `axis`: ib, ic index the axes (axis + 1) % 3, (axis + 2) % 3."""
    v = wp.vec3i(ib, ic, k)
    if axis == 0:
        v = wp.vec3i(k, ib, ic)
    elif axis == 1:
        v = wp.vec3i(ic, k, ib)
    return v


@wp.func
def voxel_index(axis: int, ib: int, ic: int, k: int, ny: int, nz: int) -> int:
    """Flat index of voxel k of column (ib, ic) along `axis`."""
    v = column_voxel(axis, ib, ic, k)
    return (v[0] * ny + v[1]) * nz + v[2]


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
