"""Batched closed-loop rollouts on the device (kernels/rollout.py), from a solve's arrays."""

from __future__ import annotations

from typing import Sequence

import numpy as np
import warp as wp

from .args import DeviceArgs, axis_tables_args
from .errors import ProblemError
from .kernels.plan import StepPlan
from .kernels.status import MAX_INDEX
from .problem import Problem
from .trajectory import Trajectory


def rollout(problem: Problem, plan: StepPlan, args: DeviceArgs, device: str, starts: Sequence[Sequence[float]],
            values=None, policy=None, stationary: bool = False, disturbance="auto", seed: int = 0
            ) -> list[Trajectory]:
    """Roll out from `starts`, re-optimising at the true state with the kept V(·, t) for every t
    (`values`, the rollout's plan derived from the solve's `plan`), else following the nearest
    node's input of the kept `policy`; `stationary`: one V and one policy serve every t (a
    converged solve), for `problem.horizon` steps. In a game, `disturbance` picks each step's d:
    'worst' (the maximiser for the chosen input), 'random' (by the probabilities, or uniformly in
    a worst-case game, reproducibly from `seed`), or indices into D, shape (T,) or (starts, T);
    'auto' is 'worst' in a worst-case game and 'random' in an expected one."""
    batch = Rollouts(problem, plan, args, device, starts, values, policy, stationary, disturbance, seed)
    if batch.count:
        batch.advance(np.arange(batch.count), 0, problem.horizon)
    return batch.trajectories()


def rollout_kernel(problem: Problem, plan: StepPlan, source: str, dtype=None):
    """The kernel that rolls out from a solve of `plan` that kept `source`: 'values' (V for every
    t: it re-optimises, with the rollout's plan) or 'policy' (it follows the stored indices, of
    `dtype`, default the plan's)."""
    from .kernels.rollout import build_policy_rollout_kernel, build_rollout_kernel
    from .kernels.step import policy_dtype

    n, m = problem.state_dim, problem.input_dim
    if source == "values":
        stage, _, _ = problem.objective.funcs(n, m, plan.disturbance_dim)
        return build_rollout_kernel(n, m, problem.dynamics.func, stage, plan.for_rollout().kernel_key)
    return build_policy_rollout_kernel(n, m, problem.dynamics.func, dtype or policy_dtype(plan.policy), plan.meshes)


class Rollouts:
    """A batch of closed-loop rollouts on the device: their arrays, and launches that advance
    some of them over some steps (all of them over every step in one launch on one process;
    step by step, each on the slab that holds its state, in a distributed solve — distributed.py).
    `nodes`: the nodes one V(·, t) or policy slice spans in `values`/`policy` (the grid's, or a
    slab's window)."""

    def __init__(self, problem: Problem, plan: StepPlan, args: DeviceArgs, device: str, starts, values=None,
                 policy=None, stationary: bool = False, disturbance="auto", seed: int = 0, nodes: int | None = None):
        from .kernels.rollout import GIVEN_DISTURBANCE, RANDOM_DISTURBANCE, WORST_DISTURBANCE
        from .kernels.types import state_type

        n, T = problem.state_dim, problem.horizon
        self.problem, self.device = problem, device
        starts, how, given, stride, source = checked_rollouts(problem, starts, values, policy, stationary, disturbance,
                                                              seed, nodes)
        self.count = count = starts.shape[0]
        if not count:
            return
        _check_fits(problem, count, device)
        how = {"worst": WORST_DISTURBANCE, "random": RANDOM_DISTURBANCE, "given": GIVEN_DISTURBANCE}[how]
        self.starts = wp.array(starts.astype(np.float32), dtype=state_type(n), device=device)
        self.states = wp.zeros((count, T + 1), dtype=state_type(n), device=device)
        self.inputs = wp.full((count, max(T, 1)), -1, dtype=wp.int32, device=device)
        self.disturbances = wp.full((count, max(T, 1)), -1, dtype=wp.int32, device=device)
        self.length = wp.zeros(count, dtype=wp.int32, device=device)
        self.status = wp.zeros(count, dtype=wp.int32, device=device)
        self.rng = wp.zeros(count, dtype=wp.uint32, device=device)
        self.layer = wp.zeros(count, dtype=wp.int32, device=device)
        stop = 1 if problem.objective.stops_at_target else 0
        self.kernel = rollout_kernel(problem, plan, source, None if policy is None else policy.dtype)
        if source == "values":
            self.head = [values, self.starts, args.inputs]
            self.tail = [T, stride, stop, args.scene, axis_tables_args(problem, None, device), how, int(seed),
                         wp.array(given, dtype=wp.int32, device=device), self.states, self.inputs, self.disturbances,
                         self.length, self.status, self.rng, self.layer]
        else:
            self.head = [policy, self.starts, args.inputs]
            self.tail = [T, stride, stop, args.scene, self.states, self.inputs, self.length, self.status, self.layer]
        wp.load_module(self.kernel.module, device=device)  # compiled now (in a distributed solve: rank 0 first)

    def advance(self, which: np.ndarray, t_begin: int, t_end: int) -> None:
        """Trajectories `which` over steps t_begin..t_end − 1 (t_begin 0 starts them)."""
        if len(which):
            wp.launch(self.kernel, dim=len(which), device=self.device,
                      inputs=[*self.head, wp.array(np.asarray(which, dtype=np.int32), dtype=wp.int32,
                                                   device=self.device), int(t_begin), int(t_end), *self.tail])

    def trajectories(self) -> list[Trajectory]:
        if not self.count:
            return []
        problem, count = self.problem, self.count
        states = self.states.numpy().reshape(count, problem.horizon + 1, problem.state_dim).astype(np.float64)
        indices, met = self.inputs.numpy(), self.disturbances.numpy()
        lengths, status = self.length.numpy(), self.status.numpy()
        out = []
        for s in range(count):
            L = int(lengths[s])
            idx = indices[s, :L].astype(np.int64)
            if problem.disturbance is None:
                out.append(Trajectory(states[s, : L + 1].copy(), problem.inputs[idx].copy(), idx, int(status[s])))
                continue
            jdx = met[s, :L].astype(np.int64)
            out.append(Trajectory(states[s, : L + 1].copy(), problem.inputs[idx].copy(), idx, int(status[s]),
                                  problem.disturbance.values[jdx].copy(), jdx))
        return out


def checked_rollouts(problem: Problem, starts, values, policy, stationary: bool, disturbance, seed,
                     nodes: int | None) -> tuple[np.ndarray, str, np.ndarray, int, str | None]:
    """What a batch of rollouts would run, checked without building anything: (the starts,
    the disturbance policy and its given indices, the stride of V or policy slices, whether
    they follow 'values' or the 'policy'; None without starts). Raises the batch's ProblemError."""
    T = problem.horizon
    starts = _checked_starts(starts, problem.state_dim)
    if not starts.shape[0]:
        return starts, "worst", np.zeros((1, 1), dtype=np.int32), 0, None
    if values is None and policy is None:
        raise ProblemError("rollouts", "rollouts need V(·, t) or the policy for every t, and this solve kept "
                                       "neither (keep='final', or keep='auto' where neither fitted the memory budget)")
    how, given = _disturbance_policy(problem, disturbance, seed, starts.shape[0], T)
    stride = 0 if stationary else (problem.grid.size if nodes is None else nodes)
    if values is not None and (T + 1) * stride <= MAX_INDEX:
        return starts, how, given, stride, "values"
    if problem.disturbance is not None:
        raise ProblemError("rollouts", "a game's rollouts need V(·, t) for every t (solve with keep='values')")
    if policy is not None and T * stride <= MAX_INDEX:
        return starts, how, given, stride, "policy"
    raise ProblemError("rollouts", "the kept history is too large to index for rollouts")


#: A returned Trajectory's host bytes besides its arrays (its object and the arrays' headers:
#: 1.3 kB measured for Dubins at T = 3).
TRAJECTORY_OVERHEAD_BYTES = 1024


def _check_fits(problem: Problem, count: int, device: str) -> None:
    """Refuse a batch whose buffers (on the device) or returned trajectories (on the host) would
    take more than half of what is free: one line, not an out-of-memory."""
    from .memory import available_bytes, host_available_bytes

    n, m, T = problem.state_dim, problem.input_dim, problem.horizon
    q = problem.disturbance.dim if problem.disturbance is not None else 0
    on_device = count * (4 * (T + 2) * n + 12 * max(T, 1) + 16)
    on_host = count * (TRAJECTORY_OVERHEAD_BYTES + 8 * ((T + 1) * n + T * (m + q + 2)))
    for where, need, free in (("the device", on_device, available_bytes(device)),
                              ("the host", on_host, host_available_bytes())):
        if need > free // 2:
            raise ProblemError("rollouts", f"{count:,} starts need about {need / 2**30:.1f} GiB on {where} for their "
                                           f"trajectories, more than half of the {free / 2**30:.1f} GiB free; roll "
                                           "them out in batches")


def _checked_starts(starts, n: int) -> np.ndarray:
    """Start states as (count, n) float64, each finite (one-line errors otherwise)."""
    try:
        starts = np.asarray(starts, dtype=np.float64)
    except (TypeError, ValueError):
        raise ProblemError("rollouts.start", "each start must be a list of numbers") from None
    if starts.size == 0:
        return np.zeros((0, n))
    if starts.ndim == 1:
        starts = starts[None, :]
    if starts.ndim != 2 or starts.shape[1] != n:
        raise ProblemError("rollouts.start", f"each start needs {n} coordinates, got shape {starts.shape}")
    if not np.all(np.isfinite(starts)):
        raise ProblemError("rollouts.start", f"start {int(np.argmin(np.isfinite(starts).all(axis=1)))} is not finite")
    return starts


def _disturbance_policy(problem: Problem, disturbance, seed, count: int, T: int) -> tuple[str, np.ndarray]:
    """('worst' | 'random' | 'given', the given indices (count, T), or one placeholder)."""
    placeholder = np.zeros((1, 1), dtype=np.int32)
    D = problem.disturbance
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**31:
        raise ProblemError("seed", f"must be a whole number in 0..2^31-1, got {seed!r}")
    if isinstance(disturbance, str):
        if disturbance == "auto":
            disturbance = "random" if D is not None and D.mode == "expected" else "worst"
        if disturbance not in ("worst", "random"):
            raise ProblemError("disturbance", f"expected 'worst', 'random' or disturbance indices, got {disturbance!r}")
        if D is None and disturbance != "worst":
            raise ProblemError("disturbance", "the problem has no disturbance set")
        return disturbance, placeholder
    if D is None:
        raise ProblemError("disturbance", "the problem has no disturbance set")
    try:
        given = np.asarray(disturbance)
    except (TypeError, ValueError):
        given = np.zeros(0)
    if given.dtype.kind not in "iu" or given.ndim not in (1, 2):
        raise ProblemError("disturbance", "expected 'worst', 'random' or whole-number indices into the disturbance "
                                          "set, shape (T,) or (starts, T)")
    if given.ndim == 1:
        given = np.broadcast_to(given, (count, given.size))
    if given.shape != (count, T):
        raise ProblemError("disturbance", f"indices of shape {given.shape}; expected ({T},) or ({count}, {T})")
    if given.size and (given.min() < 0 or given.max() >= D.count):
        raise ProblemError("disturbance", f"indices must be in 0..{D.count - 1}")
    return "given", np.ascontiguousarray(given, dtype=np.int32) if given.size else placeholder


def checked_states(states, n: int) -> tuple[np.ndarray, bool]:
    """States for input_values as (rows, n) float64, and whether one state (not rows) was given."""
    try:
        x = np.asarray(states, dtype=np.float64)
    except (TypeError, ValueError):
        raise ProblemError("states", "expected a state or rows of states (lists of numbers)") from None
    one = x.ndim == 1
    x = np.atleast_2d(x)
    if x.ndim != 2 or x.shape[1] != n or x.shape[0] == 0:
        raise ProblemError("states", f"each state needs {n} coordinates, got shape {np.shape(states)}")
    if not np.all(np.isfinite(x)):
        raise ProblemError("states", "must be finite numbers")
    return x, one


def input_values_kernel(problem: Problem, plan: StepPlan, device: str):
    """kernels/rollout.py's input-values kernel of the problem and plan, compiled for `device`."""
    from .kernels.rollout import build_input_values_kernel

    stage, _, _ = problem.objective.funcs(problem.state_dim, problem.input_dim, plan.disturbance_dim)
    kernel = build_input_values_kernel(problem.state_dim, problem.input_dim, problem.dynamics.func, stage,
                                       plan.for_rollout().kernel_key)
    wp.load_module(kernel.module, device=device)
    return kernel


def input_values(problem: Problem, plan: StepPlan, args: DeviceArgs, device: str, states, values, base: int,
                 t: int) -> np.ndarray:
    """Solution.input_values: one (state, input) pair per thread (kernels/rollout.py)."""
    from .kernels.types import state_type

    x, one = checked_states(states, problem.state_dim)
    kernel = input_values_kernel(problem, plan, device)
    out = wp.empty((x.shape[0], problem.input_count), dtype=wp.float32, device=device)
    wp.launch(kernel, dim=(x.shape[0], problem.input_count),
              inputs=[values, base, wp.array(x.astype(np.float32), dtype=state_type(problem.state_dim), device=device),
                      args.inputs, t, args.scene, axis_tables_args(problem, None, device), out], device=device)
    q = out.numpy()
    return q[0] if one else q
