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
    from .kernels.rollout import (
        GIVEN_DISTURBANCE,
        RANDOM_DISTURBANCE,
        WORST_DISTURBANCE,
        build_policy_rollout_kernel,
        build_rollout_kernel,
    )
    from .kernels.types import state_type

    n, m, T = problem.state_dim, problem.input_dim, problem.horizon
    try:
        starts = np.asarray(starts, dtype=np.float64)
    except (TypeError, ValueError):
        raise ProblemError("rollouts.start", "each start must be a list of numbers") from None
    if starts.size == 0:
        return []
    if starts.ndim == 1:
        starts = starts[None, :]
    if starts.ndim != 2 or starts.shape[1] != n:
        raise ProblemError("rollouts.start", f"each start needs {n} coordinates, got shape {starts.shape}")
    if not np.all(np.isfinite(starts)):
        raise ProblemError("rollouts.start", f"start {int(np.argmin(np.isfinite(starts).all(axis=1)))} is not finite")
    if values is None and policy is None:
        raise ProblemError("rollouts", "rollouts need V(·, t) or the policy for every t; neither fitted the memory budget")
    count = starts.shape[0]
    how, given = _disturbance_policy(problem, disturbance, seed, count, T)
    how = {"worst": WORST_DISTURBANCE, "random": RANDOM_DISTURBANCE, "given": GIVEN_DISTURBANCE}[how]
    starts_arg = wp.array(starts.astype(np.float32), dtype=state_type(n), device=device)
    states_out = wp.zeros((count, T + 1), dtype=state_type(n), device=device)
    inputs_out = wp.full((count, max(T, 1)), -1, dtype=wp.int32, device=device)
    disturbances_out = wp.full((count, max(T, 1)), -1, dtype=wp.int32, device=device)
    length_out = wp.zeros(count, dtype=wp.int32, device=device)
    status_out = wp.zeros(count, dtype=wp.int32, device=device)
    stop = 1 if problem.objective.stops_at_target else 0
    outputs = [states_out, inputs_out, length_out, status_out]
    stride = 0 if stationary else problem.grid.size
    if values is not None and (T + 1) * stride <= MAX_INDEX:
        stage, _, _ = problem.objective.funcs(n, m, plan.disturbance_dim)
        kernel = build_rollout_kernel(n, m, problem.dynamics.func, stage, plan.for_rollout().kernel_key)
        inputs = [values, starts_arg, args.inputs, T, stride, stop, args.scene,
                  axis_tables_args(problem, None, device), how, int(seed),
                  wp.array(given, dtype=wp.int32, device=device), states_out, inputs_out, disturbances_out,
                  length_out, status_out]
    elif problem.disturbance is not None:
        raise ProblemError("rollouts", "a game's rollouts need V(·, t) for every t (solve with keep='values')")
    elif policy is not None and T * stride <= MAX_INDEX:
        kernel = build_policy_rollout_kernel(n, m, problem.dynamics.func, policy.dtype, plan.meshes)
        inputs = [policy, starts_arg, args.inputs, T, stride, stop, args.scene, *outputs]
    else:
        raise ProblemError("rollouts", "the kept history is too large to index for rollouts")
    wp.launch(kernel, dim=count, inputs=inputs, device=device)
    states = states_out.numpy().reshape(count, T + 1, n).astype(np.float64)
    indices = inputs_out.numpy()
    met = disturbances_out.numpy()
    lengths = length_out.numpy()
    status = status_out.numpy()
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


def input_values(problem: Problem, plan: StepPlan, args: DeviceArgs, device: str, states, values, base: int,
                 t: int) -> np.ndarray:
    """Solution.input_values: one (state, input) pair per thread (kernels/rollout.py)."""
    from .kernels.rollout import build_input_values_kernel
    from .kernels.types import state_type

    n, m = problem.state_dim, problem.input_dim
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
    stage, _, _ = problem.objective.funcs(n, m, plan.disturbance_dim)
    kernel = build_input_values_kernel(n, m, problem.dynamics.func, stage, plan.for_rollout().kernel_key)
    out = wp.empty((x.shape[0], problem.input_count), dtype=wp.float32, device=device)
    wp.launch(kernel, dim=(x.shape[0], problem.input_count),
              inputs=[values, base, wp.array(x.astype(np.float32), dtype=state_type(n), device=device), args.inputs,
                      t, args.scene, axis_tables_args(problem, None, device), out], device=device)
    q = out.numpy()
    return q[0] if one else q
