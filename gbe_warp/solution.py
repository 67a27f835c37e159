"""`Solution`: what a solve produced — plain data with public fields, and the views on it."""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .args import DeviceArgs
from .errors import ProblemError
from .kernels.plan import StepPlan
from .memory import MemoryPlan
from .problem import Problem
from .rollout import rollout
from .trajectory import Trajectory

__all__ = ["Solution", "Trajectory"]


@dataclass
class Solution:
    """The arrays of a solve on `device`: `values` (V for every t when `memory.keep_values`,
    else the last slice written, V(·, 0); +inf where a node holds no value, which `value(t)`
    reports as the objective's `infeasible_value`, +inf for a converged solve), `policy_indices` (input indices for every t when
    `memory.keep_policy`, else those of t = 0), with the `plan` and `memory` plan that made
    them, the device `args` the rollout reuses, and `timings` in seconds."""

    problem: Problem
    device: str
    plan: StepPlan
    memory: MemoryPlan
    values: Any
    policy_indices: Any
    args: DeviceArgs
    timings: dict = field(default_factory=dict)
    #: A converged solve (convergence.py): {"steps", "largest_change", ...}; V and the policy
    #: are stationary and `problem.horizon` is the steps taken.
    converged: dict | None = None
    _value0: np.ndarray | None = field(default=None, repr=False)

    @property
    def keeps_values(self) -> bool:
        return self.memory.keep_values

    @property
    def keeps_policy(self) -> bool:
        return self.memory.keep_policy

    def _slice(self, array, t: int) -> np.ndarray:
        nodes = self.problem.grid.size
        return array[t * nodes : (t + 1) * nodes].numpy().reshape(self.problem.grid.shape)

    def value(self, t: int = 0) -> np.ndarray:
        """V(·, t) as float32 shaped like the grid's points, as reported (docs/semantics.md: a node
        with no value — inside an obstacle, or no admissible input — reports the cap T for
        min_time, +inf otherwise)."""
        T = self.problem.horizon
        if isinstance(t, bool) or not isinstance(t, numbers.Integral) or not 0 <= t <= T:
            raise ProblemError("t", f"must be a whole number in 0..{T}, got {t!r}")
        if self.keeps_values:
            return self.problem.objective.reported(self._slice(self.values, t), T)
        if t == 0 and self.converged is not None:
            if self._value0 is None:
                self._value0 = self._slice(self.values, 0)  # no horizon, no cap: +inf stays
            return self._value0
        if t == 0:
            if self._value0 is None:
                self._value0 = self.problem.objective.reported(self._slice(self.values, 0), T)
            return self._value0
        raise ProblemError("t", "only V(·, 0) was kept (the history did not fit the memory budget)")

    def policy(self, t: int = 0) -> np.ndarray:
        """Indices into `problem.inputs` of the minimising input at each node at time t
        (the policy type's maximum where no input is admissible)."""
        T = self.problem.horizon
        if isinstance(t, bool) or not isinstance(t, numbers.Integral) or not 0 <= t < T:
            raise ProblemError("t", f"must be a whole number in 0..{T - 1}, got {t!r}")
        if self.keeps_policy:
            return self._slice(self.policy_indices, t)
        if t == 0:
            return self.policy_indices.numpy().reshape(self.problem.grid.shape)
        raise ProblemError("t", "the policy was not kept for every t (solve with keep='policy')")

    def rollout(self, starts: Sequence[Sequence[float]] | None = None, disturbance="auto",
                seed: int = 0) -> list[Trajectory]:
        """Closed-loop trajectories from continuous start states (default: the problem's starts),
        all in one kernel launch; min_time rollouts stop on entering the target. In a game,
        `disturbance` is 'worst', 'random' (with `seed`) or indices into D per step (rollout.py)."""
        starts = self.problem.starts if starts is None else starts
        if self.converged is not None:
            return rollout(self.problem, self.plan, self.args, self.device, starts, values=self.values,
                           stationary=True, disturbance=disturbance, seed=seed)
        return rollout(self.problem, self.plan, self.args, self.device, starts,
                       values=self.values if self.keeps_values else None,
                       policy=self.policy_indices if self.keeps_policy else None, disturbance=disturbance, seed=seed)

    def input_values(self, states, t: int = 0) -> np.ndarray:
        """For each state (rows, or one state) and each input u_k, the minimand of the GBE at t:
        φ_t(x, u_k, V(f(x, u_k), t + 1)) — its max (worst) or mean (expected) over D in a game —
        and +inf where u_k is not admissible; shape (states, K), or (K,) for one state. Its
        minimum over k is V(x, t) at the grid's nodes. Needs V(·, t + 1) (keep='values')."""
        from .rollout import input_values

        T = self.problem.horizon
        if isinstance(t, bool) or not isinstance(t, numbers.Integral) or not 0 <= t < T:
            raise ProblemError("t", f"must be a whole number in 0..{T - 1}, got {t!r}")
        stationary = self.converged is not None
        if not (self.keeps_values or stationary):
            raise ProblemError("t", "input values need V(·, t + 1): solve with keep='values'")
        base = 0 if stationary else (t + 1) * self.problem.grid.size
        return input_values(self.problem, self.plan, self.args, self.device, states, self.values, base, t)

    def safe_inputs(self, state, t: int = 0, level: float = 0.0) -> np.ndarray:
        """The least-restrictive filter at one state: the indices k whose minimand is at most
        `level` (for avoid and reach_avoid, level 0: the inputs that keep the state in {V <= 0}
        against every disturbance); empty where none does."""
        level = float(level)
        if not np.isfinite(level):
            raise ProblemError("level", f"must be a finite number, got {level}")
        q = self.input_values(state, t)
        if q.ndim != 1:
            raise ProblemError("state", "safe_inputs takes one state; use input_values for many")
        return np.flatnonzero(q <= level)

    def save(self, path, trajectories: Sequence[Trajectory] | None = None, meta: dict | None = None) -> None:
        """Write the result file (GUIDE §4) atomically; rolls out the problem's starts if not given."""
        from .results import write_result

        if trajectories is None:
            trajectories = self.rollout() if self.problem.starts else []
        info = {"device": self.device, "timings": self.timings, "plan": self.plan.as_dict(), **(meta or {})}
        if self.converged is not None:
            info["converged"] = self.converged
        write_result(path, self.problem, self.value(0), trajectories, info)
