"""`Problem`: what to solve — plain, immutable, validated on construction."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .dynamics import Dynamics
from .errors import ProblemError
from .grid import Grid
from .objectives import Objective
from .regions import Region

MAX_INPUTS = 65535


def input_grid(lower: Sequence[float], upper: Sequence[float], points: Sequence[int]) -> np.ndarray:
    """All inputs of a Cartesian grid over a box, shape (count, m), last axis fastest.
    An axis with one point takes the middle of its interval."""
    lower = np.atleast_1d(np.asarray(lower, dtype=np.float64))
    upper = np.atleast_1d(np.asarray(upper, dtype=np.float64))
    points = np.atleast_1d(np.asarray(points))
    if not (lower.shape == upper.shape == points.shape) or lower.ndim != 1:
        raise ProblemError("inputs", "lower, upper and points need one entry per input axis")
    axes = []
    for k in range(lower.size):
        if int(points[k]) < 1:
            raise ProblemError("inputs.points", f"axis {k} needs at least 1 point, got {points[k]}")
        if lower[k] > upper[k]:
            raise ProblemError("inputs.upper", f"axis {k}: lower {lower[k]} is above upper {upper[k]}")
        if int(points[k]) == 1:
            axes.append(np.array([(lower[k] + upper[k]) / 2]))
        else:
            axes.append(np.linspace(lower[k], upper[k], int(points[k])))
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([a.reshape(-1) for a in mesh], axis=1)


@dataclass(frozen=True)
class Problem:
    """Grid, finite input set U (rows of `inputs`), dynamics, objective and horizon T, with the
    obstacles that carve X_t, the `target` S of min_time, the `keep_in` spheres of max, and the
    `starts` of the rollouts a user wants."""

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

    def __post_init__(self) -> None:
        n = self.grid.ndim
        inputs = np.array(self.inputs, dtype=np.float64)
        if inputs.ndim == 1:
            inputs = inputs[:, None]
        if inputs.ndim != 2 or inputs.shape[0] == 0:
            raise ProblemError("inputs", "need a non-empty list of inputs")
        if not np.all(np.isfinite(inputs)):
            raise ProblemError("inputs", "inputs must be finite numbers")
        if inputs.shape[0] > MAX_INPUTS:
            raise ProblemError("inputs", f"at most {MAX_INPUTS} inputs are supported, got {inputs.shape[0]}")
        inputs.setflags(write=False)
        object.__setattr__(self, "inputs", inputs)
        if self.dynamics.state_dim != n:
            raise ProblemError(
                "dynamics", f"model {self.dynamics.name!r} has {self.dynamics.state_dim} state axes but the grid has {n}"
            )
        if self.dynamics.input_dim != inputs.shape[1]:
            raise ProblemError(
                "inputs",
                f"model {self.dynamics.name!r} takes {self.dynamics.input_dim}-D inputs but inputs are {inputs.shape[1]}-D",
            )
        if isinstance(self.horizon, bool) or int(self.horizon) != self.horizon or int(self.horizon) < 1:
            raise ProblemError("horizon", f"must be a whole number of steps >= 1, got {self.horizon}")
        object.__setattr__(self, "horizon", int(self.horizon))
        self.obstacles.check_dim(n, "obstacles")
        self.target.check_dim(n, "target")
        self.keep_in.check_dim(n, "constraints")
        if self.objective.needs_target and not self.target:
            raise ProblemError("target", f"objective {self.objective.kind!r} needs a target (boxes or spheres)")
        if self.objective.needs_keep_in and not self.keep_in.spheres:
            raise ProblemError("constraints.spheres", f"objective {self.objective.kind!r} needs keep-in spheres")
        starts = []
        for i, s in enumerate(self.starts):
            s = tuple(float(v) for v in np.atleast_1d(np.asarray(s, dtype=np.float64)))
            if len(s) != n:
                raise ProblemError(f"rollouts[{i}].start", f"has {len(s)} coordinates but the state has {n}")
            if not all(np.isfinite(s)):
                raise ProblemError(f"rollouts[{i}].start", "must be finite")
            starts.append(s)
        object.__setattr__(self, "starts", tuple(starts))
        # Built-in objectives check their numbers now rather than at solve time.
        self.objective.kernel_params(n, inputs.shape[1], self.horizon)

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
