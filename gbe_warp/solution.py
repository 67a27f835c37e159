"""`Solution`: the value function of a solve, its policy, rollouts and result file."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .errors import ProblemError
from .memory import MemoryPlan
from .problem import Problem

STATUS_NAMES = {0: "ran the horizon", 1: "reached the target", 2: "no admissible input", 3: "start is infeasible"}


@dataclass(frozen=True)
class Trajectory:
    """A closed-loop rollout: `states` (L+1, n), `inputs` (L, m), their indices into U, and why it stopped."""

    states: np.ndarray
    inputs: np.ndarray
    input_indices: np.ndarray
    status: int

    @property
    def steps(self) -> int:
        return int(self.inputs.shape[0])

    @property
    def reached_target(self) -> bool:
        return self.status == 1

    @property
    def status_text(self) -> str:
        return STATUS_NAMES.get(self.status, f"status {self.status}")


class Solution:
    """What `solve` returns. V(·, 0) is always there; V(·, t) for every t when `keeps_values`,
    else the policy for every t when `keeps_policy`."""

    def __init__(self, problem: Problem, device: str, plan: MemoryPlan, values, policy, args, timings: dict):
        self.problem = problem
        self.device = device
        self.plan = plan
        self.timings = dict(timings)
        self._values = values
        self._policy = policy
        self._args = args
        self._value0: np.ndarray | None = None

    @property
    def keeps_values(self) -> bool:
        return self.plan.keep_values

    @property
    def keeps_policy(self) -> bool:
        return self.plan.keep_policy

    def _slice(self, array, t: int, per_step: int) -> np.ndarray:
        return array[t * per_step : (t + 1) * per_step].numpy().reshape(self.problem.grid.shape)

    def value(self, t: int = 0) -> np.ndarray:
        """V(·, t) as float32 shaped like the grid's points."""
        T, n_nodes = self.problem.horizon, self.problem.grid.size
        if not 0 <= t <= T:
            raise ProblemError("t", f"must be in 0..{T}, got {t}")
        if self.keeps_values:
            return self._slice(self._values, t, n_nodes)
        if t == 0:
            if self._value0 is None:
                self._value0 = self._slice(self._values, 0, n_nodes)
            return self._value0
        raise ProblemError("t", "only V(·, 0) was kept (the history did not fit the memory budget)")

    def policy(self, t: int = 0) -> np.ndarray:
        """Indices into `problem.inputs` of the minimising input at each node at time t
        (the dtype's maximum where no input is admissible)."""
        T, n_nodes = self.problem.horizon, self.problem.grid.size
        if not 0 <= t < T:
            raise ProblemError("t", f"must be in 0..{T - 1}, got {t}")
        if self.keeps_policy:
            return self._slice(self._policy, t, n_nodes)
        if t == 0:
            return self._policy.numpy().reshape(self.problem.grid.shape)
        raise ProblemError("t", "the policy was not kept for every t (solve with keep='policy')")

    def rollout(self, starts: Sequence[Sequence[float]] | None = None) -> list[Trajectory]:
        """Closed-loop trajectories from continuous start states (default: the problem's starts),
        all in one kernel launch; min_time rollouts stop on entering the target."""
        from .rollout import rollout

        starts = self.problem.starts if starts is None else starts
        return rollout(self, starts)

    def save(self, path, trajectories: Sequence[Trajectory] | None = None, meta: dict | None = None) -> None:
        """Write the result file (GUIDE §4) atomically; rolls out the problem's starts if not given."""
        from .results import write_result

        if trajectories is None:
            trajectories = self.rollout() if self.problem.starts else []
        write_result(path, self, trajectories, meta or {})
