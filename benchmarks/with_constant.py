"""Run a benchmark script with a module constant of the simulator set otherwise (a measurement of what the constant
costs, not a setting of runs):

    python benchmarks/with_constant.py simulator.sph.walks.WALL_REACH=2 benchmarks/step_breakdown.py --after 0.6
    python benchmarks/with_constant.py simulator.sph.sph_kernels.FUSED_MAX_REGISTERS=None benchmarks/step_breakdown.py

The value is read as a Python literal. It is set before the script imports anything else of the simulator: modules
that copy a constant when first imported (`from .walks import WALL_REACH`) then see the new value too.
"""

import ast
import importlib
import runpy
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402,F401  (the repository on sys.path)

name, value = sys.argv[1].split("=", 1)
module, constant = name.rsplit(".", 1)
setattr(importlib.import_module(module), constant, ast.literal_eval(value))
sys.argv = sys.argv[2:]
runpy.run_path(sys.argv[0], run_name="__main__")
