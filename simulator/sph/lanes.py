"""Several threads a particle for the neighbour passes at small particle counts (walks.lane_walk): how many, and
the sum over a particle's lanes.

A particle's `lanes` threads are adjacent lanes of one warp, aligned (a kernel's thread t is lane t % lanes of
particle t // lanes, blocks of 256 threads), so their sums meet by warp shuffles: log2(lanes) exchanges a number,
no shared memory, no atomics. The CPU runs one thread at a time and has no shuffles: there a particle always has
one lane, and the sums are what they always were.
"""

import warp as wp

#: lanes a particle when set (benchmarks: step_breakdown.py --lanes); None: `lanes_for` chooses
LANES: int | None = None
ALLOWED = (1, 2, 4, 8, 16, 32)
#: below this many fluid particles the step's neighbour passes (the wall samples' density too) take `SMALL_LANES`
#: a particle: the GPU is not full. H100, one step (benchmarks/README.md): 2 lanes 0.093 against 0.099 ms at
#: 65,536 particles, 0.128 against 0.114 at 99,937 (and slower above); 4 and 8 lanes slower everywhere measured.
SMALL_COUNT = 80_000
SMALL_LANES = 2

_SUM = """
#if defined(__CUDA_ARCH__)
    const unsigned lane = threadIdx.x & 31u;
    const unsigned group = lanes >= 32 ? 0xffffffffu : ((1u << lanes) - 1u) << (lane & ~(unsigned)(lanes - 1));
    for (int offset = lanes / 2; offset > 0; offset /= 2)
        x += __shfl_xor_sync(group, x, offset, lanes);
#endif
    return x;
"""

_SUM_VEC3 = """
#if defined(__CUDA_ARCH__)
    const unsigned lane = threadIdx.x & 31u;
    const unsigned group = lanes >= 32 ? 0xffffffffu : ((1u << lanes) - 1u) << (lane & ~(unsigned)(lanes - 1));
    for (int offset = lanes / 2; offset > 0; offset /= 2)
        for (int k = 0; k < 3; ++k)
            x.c[k] += __shfl_xor_sync(group, x.c[k], offset, lanes);
#endif
    return x;
"""


@wp.func_native(_SUM)
def lane_sum(x: float, lanes: int) -> float:
    """x summed over the `lanes` lanes of this thread's particle (a power of two, ≤ 32); every lane gets it."""
    ...


@wp.func_native(_SUM_VEC3)
def lane_sum_vec3(x: wp.vec3, lanes: int) -> wp.vec3:
    """`lane_sum` of a vector."""
    ...


def lanes_for(count: int, device) -> int:
    """Lanes a particle for a step of `count` fluid particles on `device`: one on the CPU; on CUDA, LANES if set,
    else SMALL_LANES below SMALL_COUNT (benchmarks/README.md, issue 17, gives the measurements) and one above."""
    if not wp.get_device(device).is_cuda:
        return 1
    if LANES is not None:
        if LANES not in ALLOWED:  # a group must be adjacent lanes of one warp: a power of two up to 32
            raise ValueError(f"lanes.LANES = {LANES!r}: allowed {', '.join(map(str, ALLOWED))} or None")
        return LANES
    return SMALL_LANES if count < SMALL_COUNT else 1
