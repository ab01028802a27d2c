"""The pressure gradient's correction on the device: measured on the fluid's own arrangement once per call of
`measure` (the solver calls it once a frame), read by the acceleration kernels from `scale` (gradient_kernels.py
says why). Once a frame, not every step: the arrangement changes slowly, and a step then costs what it cost
before (the measurement walks the neighbours once more, about what the density pass costs)."""

from __future__ import annotations

import warp as wp

from . import gradient_kernels as gk


class GradientCalibration:
    """scale: (1,) the correction the acceleration kernels read, starting at params.gradient_scale; trace: (N,)
    each particle's measured trace (−1 where its support is not full) in the array the last `measure` was lent,
    for tests and diagnostics (valid until the solver's next step writes that array)."""

    def __init__(self, params, constants, n: int, device):
        self.enabled = params.formulation == "consistent"  # the paper's formulation is kept as written
        self.constants = constants
        self.n = n
        self.device = device
        self.lattice_scale = params.gradient_scale
        self.scale = wp.array([params.gradient_scale], dtype=float, device=device)
        self.trace = None
        self.totals = wp.zeros(2, dtype=float, device=device)

    def measure(self, x, neighbors, cells, wall, trace):
        """Measure on positions `x`, for which `neighbors`' lists are current; `wall`: the WallSamples; `trace`: an
        array of at least n floats that nothing reads until the next step, where the per-particle traces go (the
        solver lends its spare density buffer: 4 B a particle less than an array of their own)."""
        if not self.enabled or self.n == 0:
            return
        self.trace = trace
        kernel = gk.trace_kernel(neighbors.name, wall.method)
        wp.launch(kernel, dim=self.n, device=self.device,
                  inputs=[x, *neighbors.arrays(), cells, self.constants, *wall.ranges()], outputs=[self.trace])
        self.totals.zero_()
        wp.launch(gk.sum_full_support_trace, dim=(self.n + gk.TRACE_CHUNK - 1) // gk.TRACE_CHUNK,
                  device=self.device, inputs=[self.trace, self.n], outputs=[self.totals])
        wp.launch(gk.calibrate_gradient, dim=1, device=self.device, inputs=[self.totals, self.lattice_scale],
                  outputs=[self.scale])

    def value(self) -> float:
        return float(self.scale.numpy()[0])
