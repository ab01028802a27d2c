"""Every numerical choice the simulator offers, in the one place the scene schema, the command line, the sweep
files and the kernels' dispatch read them; and the rules that derive one setting from another or refuse a
contradiction. The neighbour search and the collision are a scene's [numerics] (a sweep varies them as
numerics.neighbors, numerics.collision; `simulate scene --neighbors/--collision` overrides them for one run);
the formulation and the density models stay in [physics], with the constants they go with.
"""

from __future__ import annotations

from foundation.errors import SceneError

#: the neighbour search: cells sorted by a counting sort (the default), or the paper's linked list
NEIGHBORS = ("sorted", "linked")
#: the collision against the voxels: the paper's swept test (the default), the end point's only, none
COLLISIONS = ("swept", "point", "none")
#: the pair forces: kernel-consistent (the default) or Müller 2003's poly6 / spiky / viscosity kernels
FORMULATIONS = ("consistent", "muller")
#: the density: integrated from the continuity equation, or summed over the neighbours each step
DENSITIES = ("summation", "continuity")
#: each seeded particle's density: from its depth (hydrostatic) or ρ0
INITIAL_DENSITIES = ("hydrostatic", "uniform")

#: δ-SPH's δ with the continuity density (Antuono et al. 2010 and DualSPHysics use 0.1): issue 15's numbers,
#: benchmarks/README.md "Density diffusion"
DEFAULT_DENSITY_DIFFUSION = 0.1


def settle_physics(physics: dict, where: str) -> dict:
    """The validated [physics] table with the derived defaults filled in; contradicting settings raise
    SceneError naming both and what is allowed."""
    if physics["stiffness"] is not None and physics["sound_speed"] is not None:
        raise SceneError(f"{where}: [physics] sets both stiffness = {physics['stiffness']} and sound_speed = "
                         f"{physics['sound_speed']}, which name one constant (stiffness = sound_speed²); set one")
    if physics["density"] is None:
        # the continuity equation holds a tank at rest within 0.2% of hydrostatic where the summation's free surface
        # packs denser (+2.8%, surface −1.3%: benchmarks/README.md); the paper's formulation keeps the paper's density
        physics["density"] = "summation" if physics["formulation"] == "muller" else "continuity"
    if physics["density"] == "continuity" and physics["formulation"] == "muller":
        raise SceneError(f"{where}: [physics] density = \"continuity\" needs formulation = \"consistent\" (the "
                         "paper's poly6 density has no matching rate); allowed with \"muller\": \"summation\"")
    if physics["density_diffusion"] is None:
        physics["density_diffusion"] = DEFAULT_DENSITY_DIFFUSION if physics["density"] == "continuity" else 0.0
    elif physics["density_diffusion"] > 0 and physics["density"] != "continuity":
        raise SceneError(f"{where}: [physics] density_diffusion = {physics['density_diffusion']} needs density = "
                         "\"continuity\" (it diffuses the integrated density); allowed with \"summation\": 0")
    if physics["initial_density"] is None:
        physics["initial_density"] = "hydrostatic" if physics["density"] == "continuity" else "uniform"
    elif physics["initial_density"] == "hydrostatic" and physics["density"] != "continuity":
        raise SceneError(f"{where}: [physics] initial_density = \"hydrostatic\" needs density = \"continuity\" (the "
                         "summation recomputes the density from the positions); allowed with \"summation\": \"uniform\"")
    return physics


def run_options(scene, neighbors: str | None, collision: str | None) -> tuple[str, str]:
    """(neighbors, collision) of a run: the scene's [numerics] unless the caller names one (the command line's
    --neighbors / --collision, a benchmark's variant)."""
    return neighbors or scene.numerics["neighbors"], collision or scene.numerics["collision"]
