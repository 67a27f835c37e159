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
            values=None, policy=None, stationary: bool = False) -> list[Trajectory]:
    """Roll out from `starts`, re-optimising at the true state with the kept V(·, t) for every t
    (`values`, the rollout's plan derived from the solve's `plan`), else following the nearest
    node's input of the kept `policy`; `stationary`: one V and one policy serve every t (a
    converged solve), for `problem.horizon` steps."""
    from .kernels.rollout import build_policy_rollout_kernel, build_rollout_kernel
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
    starts_arg = wp.array(starts.astype(np.float32), dtype=state_type(n), device=device)
    states_out = wp.zeros((count, T + 1), dtype=state_type(n), device=device)
    inputs_out = wp.full((count, max(T, 1)), -1, dtype=wp.int32, device=device)
    length_out = wp.zeros(count, dtype=wp.int32, device=device)
    status_out = wp.zeros(count, dtype=wp.int32, device=device)
    stop = 1 if problem.objective.stops_at_target else 0
    outputs = [states_out, inputs_out, length_out, status_out]
    stride = 0 if stationary else problem.grid.size
    if values is not None and (T + 1) * stride <= MAX_INDEX:
        stage, _, _ = problem.objective.funcs(n, m)
        kernel = build_rollout_kernel(n, m, problem.dynamics.func, stage, plan.for_rollout().kernel_key)
        inputs = [values, starts_arg, args.inputs, T, stride, stop, args.scene,
                  axis_tables_args(problem, None, device), *outputs]
    elif policy is not None and T * stride <= MAX_INDEX:
        kernel = build_policy_rollout_kernel(n, m, problem.dynamics.func, policy.dtype)
        inputs = [policy, starts_arg, args.inputs, T, stride, stop, args.scene, *outputs]
    else:
        raise ProblemError("rollouts", "the kept history is too large to index for rollouts")
    wp.launch(kernel, dim=count, inputs=inputs, device=device)
    states = states_out.numpy().reshape(count, T + 1, n).astype(np.float64)
    indices = inputs_out.numpy()
    lengths = length_out.numpy()
    status = status_out.numpy()
    out = []
    for s in range(count):
        L = int(lengths[s])
        idx = indices[s, :L].astype(np.int64)
        out.append(Trajectory(states[s, : L + 1].copy(), problem.inputs[idx].copy(), idx, int(status[s])))
    return out
