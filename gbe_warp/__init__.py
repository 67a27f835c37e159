"""gbe-warp: the Generalized Bellman Equation (Jones & Peet) on grids, with NVIDIA Warp kernels.

    import gbe_warp as gbe
    problem = gbe.load_scene("scenes/dubins.toml")
    solution = gbe.solve(problem, device="cuda")
    v0 = solution.value(0)
    paths = solution.rollout(problem.starts)
"""

import importlib as _importlib
import os as _os
from typing import TYPE_CHECKING

# Running from a source checkout (not installed): the top-level kernels/ folder is
# `gbe_warp.kernels`, as the installed package maps it.
_here = _os.path.dirname(_os.path.abspath(__file__))
if not _os.path.isdir(_os.path.join(_here, "kernels")) and _os.path.isfile(
    _os.path.join(_here, _os.pardir, "kernels", "__init__.py")
):
    __path__.append(_os.path.join(_here, _os.pardir))  # noqa: F821

from ._version import __version__  # noqa: E402

# Each public name is imported on first use (PEP 562): `import gbe_warp` itself imports neither
# Warp nor NumPy, so the command line can start Warp's native initialisation in a thread while
# the rest imports (cli.py), and `gbe-warp --help` answers at once.
_EXPORTS = {
    "dynamics": "gbe_warp.dynamics",
    "objectives": "gbe_warp.objectives",
    "Disturbance": "gbe_warp.disturbance",
    "disturbance_grid": "gbe_warp.disturbance",
    "Dynamics": "gbe_warp.dynamics",
    "GbeError": "gbe_warp.errors",
    "MemoryBudgetError": "gbe_warp.errors",
    "ProblemError": "gbe_warp.errors",
    "ResultError": "gbe_warp.errors",
    "SceneError": "gbe_warp.errors",
    "Grid": "gbe_warp.grid",
    "region_mask": "gbe_warp.masks",
    "StepPlan": "gbe_warp.plan",
    "all_plans": "gbe_warp.plan",
    "plan_step": "gbe_warp.plan",
    "Objective": "gbe_warp.objectives",
    "Convergence": "gbe_warp.problem",
    "Problem": "gbe_warp.problem",
    "input_grid": "gbe_warp.problem",
    "Box": "gbe_warp.regions",
    "Mesh": "gbe_warp.regions",
    "Polygon": "gbe_warp.regions",
    "Region": "gbe_warp.regions",
    "Sphere": "gbe_warp.regions",
    "read_result": "gbe_warp.results",
    "SlabSolution": "gbe_warp.slab_solution",
    "Solution": "gbe_warp.solution",
    "Trajectory": "gbe_warp.trajectory",
    "solve": "gbe_warp.solver",
}

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from . import dynamics, objectives
    from .disturbance import Disturbance, disturbance_grid
    from .dynamics import Dynamics
    from .errors import GbeError, MemoryBudgetError, ProblemError, ResultError, SceneError
    from .grid import Grid
    from .masks import region_mask
    from .objectives import Objective
    from .plan import StepPlan, all_plans, plan_step
    from .problem import Convergence, Problem, input_grid
    from .regions import Box, Mesh, Polygon, Region, Sphere
    from .results import read_result
    from .slab_solution import SlabSolution
    from .solution import Solution
    from .solver import solve
    from .trajectory import Trajectory


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'gbe_warp' has no attribute {name!r}")
    value = _importlib.import_module(module)
    if module.rpartition(".")[2] != name:
        value = getattr(value, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


def load_scene(path, **overrides) -> "Problem":
    """Read and validate a TOML scene file into a `Problem` (see docs/scenes.md)."""
    from .scene import load_scene as _load

    return _load(path, **overrides)


__all__ = [
    "Box",
    "Convergence",
    "Disturbance",
    "Dynamics",
    "GbeError",
    "Grid",
    "MemoryBudgetError",
    "Mesh",
    "Objective",
    "Polygon",
    "Problem",
    "ProblemError",
    "Region",
    "ResultError",
    "SceneError",
    "SlabSolution",
    "Solution",
    "Sphere",
    "StepPlan",
    "Trajectory",
    "__version__",
    "all_plans",
    "disturbance_grid",
    "dynamics",
    "input_grid",
    "load_scene",
    "objectives",
    "plan_step",
    "read_result",
    "region_mask",
    "solve",
]
