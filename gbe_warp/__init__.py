"""gbe-warp: the Generalized Bellman Equation (Jones & Peet) on grids, with NVIDIA Warp kernels.

    import gbe_warp as gbe
    problem = gbe.load_scene("scenes/dubins.toml")
    solution = gbe.solve(problem, device="cuda")
    v0 = solution.value(0)
    paths = solution.rollout(problem.starts)
"""

import os as _os

# Running from a source checkout (not installed): the top-level kernels/ folder is
# `gbe_warp.kernels`, as the installed package maps it.
_here = _os.path.dirname(_os.path.abspath(__file__))
if not _os.path.isdir(_os.path.join(_here, "kernels")) and _os.path.isfile(
    _os.path.join(_here, _os.pardir, "kernels", "__init__.py")
):
    __path__.append(_os.path.join(_here, _os.pardir))  # noqa: F821

from . import dynamics, objectives  # noqa: E402
from ._version import __version__  # noqa: E402
from .disturbance import Disturbance, disturbance_grid  # noqa: E402
from .dynamics import Dynamics  # noqa: E402
from .errors import GbeError, MemoryBudgetError, ProblemError, ResultError, SceneError  # noqa: E402
from .grid import Grid  # noqa: E402
from .masks import region_mask  # noqa: E402
from .plan import StepPlan, all_plans, plan_step  # noqa: E402
from .objectives import Objective  # noqa: E402
from .problem import Convergence, Problem, input_grid  # noqa: E402
from .regions import Box, Mesh, Polygon, Region, Sphere  # noqa: E402
from .results import read_result  # noqa: E402
from .slab_solution import SlabSolution  # noqa: E402
from .solution import Solution  # noqa: E402
from .trajectory import Trajectory  # noqa: E402
from .solver import solve  # noqa: E402


def load_scene(path, **overrides) -> Problem:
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
