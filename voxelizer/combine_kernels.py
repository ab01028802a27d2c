"""The voxelizer's last stage on the device: the three axes' classifications and the surface combined into one
boundary (the conservative method's vote, the paper's depth maps' intersection; the state bits are
column_kernels.py's), the boundary packed into bits along z for the file, and the shell's gaps counted.
Orchestration is in methods.py.

All geometry is in voxel index space (float64): voxel (i, j, k) is the box [i, i+1] × [j, j+1] × [k, k+1], its
centre (i + ½, j + ½, k + ½). A column along axis a is the line through the centres of the voxels that share the
other two indices (b, c) = ((a + 1) % 3, (a + 2) % 3); (b, c, a) is right-handed, so a triangle wound
counter-clockwise in the (b, c) plane faces +a.

Voxels are stored flat, C order over (i, j, k): index (i · ny + j) · nz + k.
"""

import warp as wp

#: counters written by `combine_conservative`
COUNTER_UNDECIDED = 0
COUNTER_DISAGREE = 1
COUNTER_SHELL_GAPS = 2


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
