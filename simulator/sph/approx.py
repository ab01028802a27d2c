"""The square roots the pair interactions take, approximate on the GPU and exact on the CPU (as Warp's
wp.div_approx for their divisions).

Why: the acceleration pass is bound by its instructions, not by memory (Nsight Compute on an H100 at 1M
particles: 69% of the SM's issue slots, 11% of memory's throughput), and IEEE division and square root are
sequences of a dozen instructions each where PTX's div.approx and sqrt.approx are one or two (relative error
~2⁻²², far below what a step's truncation moves). On the CPU the fallbacks are the exact operations the kernels
always took, so CPU results (the tests, benchmarks/same_results.py) stay the same to the bit.
"""

import warp as wp

_SQRT = """
#if defined(__CUDA_ARCH__)
    float r;
    asm("sqrt.approx.f32 %0, %1;" : "=f"(r) : "f"(x));
    return r;
#else
    return wp::sqrt(x);
#endif
"""

_LENGTH = """
#if defined(__CUDA_ARCH__)
    float r;
    float s = d.c[0] * d.c[0] + d.c[1] * d.c[1] + d.c[2] * d.c[2];
    asm("sqrt.approx.f32 %0, %1;" : "=f"(r) : "f"(s));
    return r;
#else
    return wp::length(d);
#endif
"""


@wp.func_native(_SQRT)
def sqrt_approx(x: float) -> float:
    """√x: sqrt.approx.f32 on the GPU, wp.sqrt on the CPU."""
    ...


@wp.func_native(_LENGTH)
def length_approx(d: wp.vec3) -> float:
    """|d|: sqrt.approx.f32 on the GPU, wp.length on the CPU."""
    ...
