"""`Problem`: what to solve — plain, immutable, validated on construction."""

from __future__ import annotations

import dataclasses
import numbers
import re
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .cartesian import cartesian
from .disturbance import Disturbance
from .dynamics import Dynamics
from .errors import ProblemError
from .grid import Grid
from .objectives import Objective
from .regions import Region

MAX_INPUTS = 65535
#: Steps of one sweep: far beyond any convergence (a step is at least one launch).
MAX_HORIZON = 10**7
#: The most start states a problem lists: each is a rollout its result file holds.
MAX_STARTS = 10_000


def input_grid(lower: Sequence[float], upper: Sequence[float], points: Sequence[int]) -> np.ndarray:
    """All inputs of a Cartesian grid over a box, shape (count, m), last axis fastest.
    An axis with one point takes the middle of its interval."""
    return cartesian(lower, upper, points, "inputs", MAX_INPUTS)


def _input_rows(inputs) -> np.ndarray:
    """The inputs as a float64 array; ragged rows name the first row whose length differs."""
    try:
        return np.array(inputs, dtype=np.float64)
    except (TypeError, ValueError):
        pass
    try:
        widths = [len(row) for row in inputs]
    except TypeError:
        widths = []
    bad = next((i for i, w in enumerate(widths) if w != widths[0]), None)
    if bad is None:
        raise ProblemError("inputs", "expected a list of inputs, each a list of numbers")
    raise ProblemError(f"inputs[{bad}]", f"has {_entries(widths[bad])} but the first input has {widths[0]}")


def _entries(k: int, one: str = "entry", many: str = "entries") -> str:
    return f"{k} {one if k == 1 else many}"


@dataclass(frozen=True)
class Convergence:
    """Solve for the fixed point instead of a horizon (`horizon = "converge"`): iterate the step
    until V stops changing — exactly for min_time, ‖ΔV‖∞ ≤ `tol` otherwise — within `max_steps`
    (convergence.py; docs/semantics.md "Converged values")."""

    tol: float = 1e-6
    max_steps: int = 10_000

    def __post_init__(self) -> None:
        tol, steps = self.tol, self.max_steps
        if isinstance(tol, bool) or not isinstance(tol, numbers.Real) or not np.isfinite(tol) or tol < 0:
            raise ProblemError("convergence.tolerance", f"must be a finite number >= 0, got {tol!r}")
        if isinstance(steps, bool) or not isinstance(steps, numbers.Integral) or not 1 <= steps <= MAX_HORIZON:
            raise ProblemError("convergence.max_steps", f"must be a whole number of steps in 1..{MAX_HORIZON:,}, "
                                                       f"got {steps!r}")
        object.__setattr__(self, "tol", float(tol))
        object.__setattr__(self, "max_steps", int(steps))


@dataclass(frozen=True)
class Problem:
    """Grid, finite input set U (rows of `inputs`), dynamics, objective and horizon T, with the
    obstacles that carve X_t, the `target` S of min_time, the `keep_in` spheres of max, and the
    `starts` of the rollouts a user wants. With `convergence`, `solve` iterates to the fixed
    point instead (at most `convergence.max_steps` steps; `horizon` is then not used). With a
    `disturbance` set D the step is a game (worst case) or an expectation over it (disturbance.py).
    The level-set objectives (reach, avoid, reach_avoid) read the obstacles as the avoid set of
    their level function instead of removing them from X_t (`hard_obstacles` is then empty)."""

    grid: Grid
    inputs: np.ndarray
    dynamics: Dynamics
    objective: Objective
    horizon: int
    obstacles: Region = field(default_factory=Region)
    target: Region = field(default_factory=Region)
    keep_in: Region = field(default_factory=Region)
    starts: tuple[tuple[float, ...], ...] = ()
    name: str = ""
    description: str = ""
    convergence: Convergence | None = None
    disturbance: Disturbance | None = None

    def __post_init__(self) -> None:
        n = self.grid.ndim
        self._fold_expectation()
        self._check_disturbance()
        inputs = _input_rows(self.inputs)
        if inputs.ndim == 1:
            inputs = inputs[:, None]
        if inputs.ndim != 2 or inputs.shape[0] == 0:
            raise ProblemError("inputs", "need a non-empty list of inputs")
        finite = np.all(np.isfinite(inputs), axis=1)
        if not np.all(finite):
            raise ProblemError(f"inputs[{int(np.argmin(finite))}]", "must be finite numbers")
        if inputs.shape[0] > MAX_INPUTS:
            raise ProblemError("inputs", f"has {inputs.shape[0]} inputs; at most {MAX_INPUTS} are supported")
        inputs.setflags(write=False)
        object.__setattr__(self, "inputs", inputs)
        if self.dynamics.state_dim != n:
            raise ProblemError(
                "dynamics", f"model {self.dynamics.name!r} has {self.dynamics.state_dim} state axes but the grid has {n}"
            )
        self.dynamics.check_input_dim(inputs.shape[1], "inputs[0]")
        horizon = self.horizon
        if (isinstance(horizon, numbers.Integral) and not isinstance(horizon, bool) and horizon > MAX_HORIZON) or (
                isinstance(horizon, float) and np.isfinite(horizon) and horizon > MAX_HORIZON):
            raise ProblemError("horizon", f"must be at most {MAX_HORIZON:,} steps, got {horizon:.4g}")
        if isinstance(horizon, bool) or not isinstance(horizon, numbers.Real) or not float(horizon).is_integer() \
                or horizon < 1:
            raise ProblemError("horizon", f"must be a whole number of steps, at least 1, got {horizon!r}")
        object.__setattr__(self, "horizon", int(horizon))
        if self.convergence is not None and not isinstance(self.convergence, Convergence):
            raise ProblemError("convergence", f"expected a gbe.Convergence, got {type(self.convergence).__name__}")
        self.obstacles.check_dim(n, "obstacles")
        self.target.check_dim(n, "target")
        self.keep_in.check_dim(n, "constraints")
        if self.objective.needs_target and not self.target:
            raise ProblemError("target", f"objective {self.objective.kind!r} needs a target (boxes or spheres)")
        if self.objective.needs_obstacles and not self.obstacles:
            raise ProblemError("obstacles", f"objective {self.objective.kind!r} needs obstacles (the set to avoid)")
        if self.objective.needs_keep_in and not self.keep_in:
            raise ProblemError("constraints.spheres", f"objective {self.objective.kind!r} needs keep-in sets "
                                                      "(spheres, boxes, polygons or meshes)")
        if len(self.starts) > MAX_STARTS:  # each is a rollout its result file holds
            raise ProblemError("rollouts", f"{len(self.starts):,} starts; at most {MAX_STARTS:,} (roll out more "
                                           "with Solution.rollout, in batches)")
        starts = []
        for i, s in enumerate(self.starts):
            key = f"rollouts[{i}].start"
            try:
                s = tuple(float(v) for v in np.atleast_1d(np.asarray(s, dtype=np.float64)))
            except (TypeError, ValueError):
                raise ProblemError(key, "expected a list of numbers") from None
            if len(s) != n:
                raise ProblemError(key, f"has {_entries(len(s), 'coordinate', 'coordinates')} but the state has {n}")
            if not all(np.isfinite(s)):
                raise ProblemError(key, "must be finite numbers")
            starts.append(s)
        object.__setattr__(self, "starts", tuple(starts))
        if self.objective.kind == "custom":
            from ._user_funcs import check_wp_func, objective_signatures

            from .objectives import stage_takes_disturbance

            stage, terminal, returns = objective_signatures(n, inputs.shape[1])
            if stage_takes_disturbance(self.objective.stage) and self.disturbance is not None:
                from .kernels.types import disturbance_type

                stage = stage[:2] + [("d", disturbance_type(self.disturbance.dim))] + stage[2:]
            check_wp_func(self.objective.stage, "objective.stage", stage, returns)
            check_wp_func(self.objective.terminal, "objective.terminal", terminal, returns)
            if self.objective.empty is not None:
                check_wp_func(self.objective.empty, "objective.empty", terminal, returns)
        # Built-in objectives check their numbers now rather than at solve time.
        self.objective.kernel_params(n, inputs.shape[1], self.horizon)

    def _fold_expectation(self) -> None:
        """The `expectation` objective's disturbances (which enter its cost, not f) become the
        problem's expected disturbance set: one expected game for every disturbance."""
        o = self.objective
        given = "disturbances" in o.options or "probabilities" in o.options
        if o.kind != "expectation" or (self.disturbance is not None and not given):
            return
        if self.disturbance is not None:
            raise ProblemError("objective.disturbances", "give the disturbances once: in the problem's disturbance "
                                                         "set, not in the objective too")
        w = o.options.get("disturbances", [0.0])
        try:
            disturbance = Disturbance(w, "expected", o.options.get("probabilities"))
        except ProblemError as exc:
            key = re.sub(r"^disturbance\.values(\[\d+\])?", "objective.disturbances", exc.key)
            raise ProblemError(key.replace("disturbance.", "objective."), exc.reason) from None
        if disturbance.dim != 1:
            raise ProblemError("objective.disturbances", "expected a list of numbers")
        options = {k: v for k, v in o.options.items() if k not in ("disturbances", "probabilities")}
        object.__setattr__(self, "objective", dataclasses.replace(o, options=options))
        object.__setattr__(self, "disturbance", disturbance)

    def _check_disturbance(self) -> None:
        d, q = self.disturbance, self.dynamics.disturbance_dim
        if d is not None and not isinstance(d, Disturbance):
            raise ProblemError("disturbance", f"expected a gbe.Disturbance, got {type(d).__name__}")
        if d is None:
            if q:
                raise ProblemError("disturbance", f"model {self.dynamics.name!r} takes a disturbance of {q} "
                                                  "coordinate(s); give the set D (gbe.Disturbance, [disturbance])")
            if self.objective.reads_disturbance:
                raise ProblemError("disturbance", f"objective {self.objective.kind!r} reads a disturbance; give the "
                                                  "set D (gbe.Disturbance, [disturbance])")
            return
        if q and d.dim != q:
            raise ProblemError("disturbance.values", f"each disturbance has {d.dim} coordinate(s) but model "
                                                     f"{self.dynamics.name!r} takes {q}")
        if not q and not self.objective.reads_disturbance:
            raise ProblemError("disturbance", f"neither model {self.dynamics.name!r} nor objective "
                                              f"{self.objective.kind!r} reads a disturbance")

    @property
    def has_meshes(self) -> bool:
        """Whether a region holds a mesh shape (the kernels then link the mesh queries)."""
        return any(s.reads_meshes for r in (self.obstacles, self.target, self.keep_in) for s in r.shapes)

    @property
    def hard_obstacles(self) -> Region:
        """The obstacles that carve X_t: none for a level-set objective (they are its avoid set)."""
        return Region() if self.objective.obstacles_are_levels else self.obstacles

    @property
    def state_dim(self) -> int:
        return self.grid.ndim

    @property
    def input_dim(self) -> int:
        return int(self.inputs.shape[1])

    @property
    def input_count(self) -> int:
        return int(self.inputs.shape[0])

    def with_horizon(self, horizon: int) -> "Problem":
        return dataclasses.replace(self, horizon=horizon)

    def replace(self, **changes) -> "Problem":
        return dataclasses.replace(self, **changes)
