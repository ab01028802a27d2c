"""A neighbour's values read straight from a contiguous array: `vec3_at(a, j)` and `float_at(a, j)` are a[j]
without Warp's general indexing.

Why: the pair passes are bound by their instruction issue, not by memory (benchmarks/README.md, Nsight Compute on
an H100: the integer pipe is the busiest), and each candidate reads a neighbour's position and then its velocity
and density. Warp's a[j] first maps a negative j to j + len(a) (Python's convention) and then multiplies j by the
array's stride in 64 bits: about eight integer instructions an access where a contiguous array needs one. Every
array these read is a 1-D array the solver allocated (contiguous, stride = the element's size) and every j comes
from a cell range, so neither step is needed. The same load on the CPU: results are unchanged to the bit.
"""

import warp as wp

if wp.config.mode == "debug":  # Warp's own indexing, with its bounds checks, when a run is debugged

    @wp.func
    def vec3_at(a: wp.array(dtype=wp.vec3), j: int) -> wp.vec3:
        return a[j]

    @wp.func
    def float_at(a: wp.array(dtype=float), j: int) -> float:
        return a[j]

    @wp.func
    def int_at(a: wp.array(dtype=wp.int32), j: int) -> int:
        return a[j]

    @wp.func
    def half_at(a: wp.array(dtype=wp.int32), k: int) -> int:
        return (a[k // 2] >> ((k % 2) * 16)) & 0xFFFF

else:

    @wp.func_native("return ((const wp::vec3*)a.data)[j];")
    def vec3_at(a: wp.array(dtype=wp.vec3), j: int) -> wp.vec3:
        """a[j] of a contiguous array, 0 ≤ j < len(a)."""
        ...

    @wp.func_native("return ((const float*)a.data)[j];")
    def float_at(a: wp.array(dtype=float), j: int) -> float:
        """a[j] of a contiguous array, 0 ≤ j < len(a)."""
        ...

    @wp.func_native("return ((const int*)a.data)[j];")
    def int_at(a: wp.array(dtype=wp.int32), j: int) -> int:
        """a[j] of a contiguous array, 0 ≤ j < len(a): a cell's range or list head, a list's next point."""
        ...

    @wp.func_native("return ((const unsigned short*)a.data)[k];")
    def half_at(a: wp.array(dtype=wp.int32), k: int) -> int:
        """The k-th 16-bit half of a contiguous int32 array, as an unsigned number (the low half of a[k / 2] for
        even k: little-endian, as x86, Arm and every CUDA device are): neighbors.py's two-level cell table."""
        ...
