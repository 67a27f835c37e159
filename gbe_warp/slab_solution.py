"""`SlabSolution`: what each rank keeps of a distributed solve whose result is not gathered on
one rank (too large for it, or asked so: `solve(..., comm=comm, gather="slabs")`). Every rank
holds V (and the policy) on its slab's window; rollouts are handed from slab to slab, step by
step, to the rank whose slab holds the state; the result is written as one part file per rank
plus an index (results.py) that `read_result` and the viewer read as one result.

Its methods `rollout` and `save` are collective: every rank calls them, in the same order, as
every rank called `solve`."""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .args import DeviceArgs
from .errors import ProblemError
from .kernels.plan import StepPlan
from .kernels.status import RAN_HORIZON
from .memory import MemoryPlan
from .problem import Problem
from .ranks import Ranks
from .rollout import Rollouts, checked_rollouts
from .slabs import Window
from .solution import Solution
from .trajectory import Trajectory

__all__ = ["SlabSolution"]


@dataclass
class SlabSolution:
    """One rank's slab of a distributed solve: `values` holds V on the rank's `window` (every t
    when `memory.keep_values`, else V(·, 0) first), `policy_indices` the inputs of its own nodes
    (every t when `memory.keep_policy`, else t = 0); `slabs` are every rank's [begin, end) layers
    of axis 0, `plan` the one-process plan (the kernels ran its slab form), `timings` the job's
    (the slowest rank's compile, sweep and exchange)."""

    problem: Problem
    device: str
    plan: StepPlan
    memory: MemoryPlan
    window: Window
    slabs: list
    ranks: Ranks
    values: Any
    policy_indices: Any
    args: DeviceArgs
    timings: dict = field(default_factory=dict)
    converged: dict | None = None

    @property
    def layers(self) -> tuple[int, int]:
        """[begin, end) of the axis-0 layers this rank owns."""
        return tuple(self.slabs[self.ranks.rank])

    def _owned(self, array, t: int) -> np.ndarray:
        first, count = self.window.owned_nodes
        base = t * self.window.nodes + first
        begin, end = self.layers
        return array[base:base + count].numpy().reshape((end - begin, *self.problem.grid.points[1:]))

    def value(self, t: int = 0) -> np.ndarray:
        """V(·, t) on this rank's layers, as `Solution.value` reports it (shape: the slab's
        layers × the other axes' points)."""
        T = self.problem.horizon
        if isinstance(t, bool) or not isinstance(t, numbers.Integral) or not 0 <= t <= T:
            raise ProblemError("t", f"must be a whole number in 0..{T}, got {t!r}")
        if not self.memory.keep_values and t != 0:
            raise ProblemError("t", "only V(·, 0) was kept (the history did not fit the memory budget)")
        v = self._owned(self.values, t if self.memory.keep_values else 0)
        return v.copy() if self.converged is not None else self.problem.objective.reported(v, T)

    def policy(self, t: int = 0) -> np.ndarray:
        """The minimising input's index at this rank's nodes at time t (see `Solution.policy`)."""
        T = self.problem.horizon
        if isinstance(t, bool) or not isinstance(t, numbers.Integral) or not 0 <= t < T:
            raise ProblemError("t", f"must be a whole number in 0..{T - 1}, got {t!r}")
        if not self.memory.keep_policy and t != 0:
            raise ProblemError("t", "the policy was not kept for every t (solve with keep='policy')")
        return self._owned(self.policy_indices, t if self.memory.keep_policy else 0)

    def rollout(self, starts: Sequence[Sequence[float]] | None = None, disturbance="auto",
                seed: int = 0) -> list[Trajectory]:
        """Collective: the closed-loop trajectories of `Solution.rollout`, bit-identical to one
        process's, on every rank. Each step of a trajectory runs on the rank whose slab holds the
        node nearest its state (its window holds every V the step reads); the new states are
        then sent to every rank."""
        problem, ranks = self.problem, self.ranks
        starts = problem.starts if starts is None else starts
        stationary = self.converged is not None
        values = self.values if (self.memory.keep_values or stationary) else None
        policy = self.policy_indices if self.memory.keep_policy and not stationary else None
        # Checked on every rank first (the same error everywhere), then built rank 0 first.
        checked_rollouts(problem, starts, values, policy, stationary, disturbance, seed, self.window.nodes)
        batch = ranks.root_first(lambda: Rollouts(problem, self.plan.for_slab(), self.args, self.device, starts, values,
                                                  policy, stationary, disturbance, seed, nodes=self.window.nodes),
                                 "rollout kernel")
        if not batch.count:
            return []
        owner = np.empty(problem.grid.points[0], dtype=np.int64)
        for r, (begin, end) in enumerate(self.slabs):
            owner[begin:end] = r
        batch.advance(np.arange(batch.count), 0, 0)  # every rank: the starts wrapped, checked, located
        for t in range(problem.horizon):
            status, length, layer = batch.status.numpy(), batch.length.numpy(), batch.layer.numpy()
            running = np.flatnonzero((status == RAN_HORIZON) & (length == t))
            if not running.size:
                break
            mine = running[owner[layer[running]] == ranks.rank]
            batch.advance(mine, t, t + 1)
            rows = _rows(batch, mine, t)
            for r, theirs in enumerate(ranks.allgather(rows, "rollout step")):
                if r != ranks.rank:
                    _set_rows(batch, theirs, t)
        return batch.trajectories()

    def input_values(self, states, t: int = 0) -> np.ndarray:
        """Collective: `Solution.input_values` on every rank, each state evaluated by the rank
        whose slab holds the node nearest it (its window holds every V the query reads)."""
        from .rollout import checked_states, input_values, input_values_kernel

        problem, ranks = self.problem, self.ranks
        T = problem.horizon
        if isinstance(t, bool) or not isinstance(t, numbers.Integral) or not 0 <= t < T:
            raise ProblemError("t", f"must be a whole number in 0..{T - 1}, got {t!r}")
        stationary = self.converged is not None
        if not (self.memory.keep_values or stationary):
            raise ProblemError("t", "input values need V(·, t + 1): solve with keep='values'")
        x, one = checked_states(states, problem.state_dim)
        plan = self.plan.for_slab()
        ranks.root_first(lambda: input_values_kernel(problem, plan, self.device), "input values kernel")
        g = problem.grid
        s = (x[:, 0].astype(np.float32).astype(np.float64) - g.lower[0]) / g.spacing[0]
        nearest = np.floor(s + 0.5).astype(np.int64)
        nearest = nearest % g.points[0] if g.periodic[0] else np.clip(nearest, 0, g.points[0] - 1)
        begin, end = self.layers
        mine = np.flatnonzero((nearest >= begin) & (nearest < end))
        base = 0 if stationary else (t + 1) * self.window.nodes
        q = input_values(problem, plan, self.args, self.device, x[mine], self.values, base, t) if mine.size else \
            np.zeros((0, problem.input_count), dtype=np.float32)
        out = np.empty((x.shape[0], problem.input_count), dtype=np.float32)
        for which, rows in ranks.allgather((mine, q), "input values"):
            out[which] = rows
        return out[0] if one else out

    safe_inputs = Solution.safe_inputs  # collective, through input_values

    def save(self, path, trajectories: Sequence[Trajectory] | None = None, meta: dict | None = None) -> None:
        """Collective: each rank writes its layers of V(·, 0) to a part file beside `path`, then
        rank 0 writes the index at `path` (results.write_result_parts); rolls out the problem's
        starts if not given."""
        from .results import write_result_parts

        if trajectories is None:
            trajectories = self.rollout() if self.problem.starts else []
        info = {"device": self.device, "timings": self.timings, "plan": self.plan.as_dict(),
                "ranks": self.ranks.size, **(meta or {})}
        if self.converged is not None:
            info["converged"] = self.converged
        write_result_parts(path, self.problem, self.value(0), self.layers, self.ranks, trajectories, info)


def _rows(batch: Rollouts, which: np.ndarray, t: int) -> dict:
    """What the step t launch wrote for trajectories `which`, to send to the other ranks."""
    return {"which": which, "state": batch.states.numpy()[which, t + 1].copy(),
            "input": batch.inputs.numpy()[which, t].copy(), "disturbance": batch.disturbances.numpy()[which, t].copy(),
            **{name: getattr(batch, name).numpy()[which].copy() for name in ("length", "status", "rng", "layer")}}


def _set_rows(batch: Rollouts, rows: dict, t: int) -> None:
    """Another rank's step t of its trajectories, into this rank's copy of the batch."""
    which = rows["which"]
    if not len(which):
        return
    updates = [(batch.states, (which, t + 1), rows["state"]), (batch.inputs, (which, t), rows["input"]),
               (batch.disturbances, (which, t), rows["disturbance"])]
    updates += [(getattr(batch, name), (which,), rows[name]) for name in ("length", "status", "rng", "layer")]
    for array, index, data in updates:
        host = array.numpy()
        host[index] = data
        if not array.device.is_cpu:  # a GPU array's numpy() is a copy
            array.assign(host)
