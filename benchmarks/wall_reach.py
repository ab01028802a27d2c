"""Run a benchmark script with the wall samples' cells of h / REACH instead of walks.WALL_REACH's (a measurement
of what their cell size costs, not a setting of runs):

    python benchmarks/wall_reach.py 2 benchmarks/step_breakdown.py --device cuda --after 0.6

Every module takes WALL_REACH from walks.py when first imported, so it is set there before any other is.
"""

import runpy
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common  # noqa: E402,F401  (the repository on sys.path)

from simulator.sph import walks  # noqa: E402

walks.WALL_REACH = int(sys.argv[1])
sys.argv = sys.argv[2:]
runpy.run_path(sys.argv[0], run_name="__main__")
