"""Batched closed-loop rollouts on the device (kernel in kernels/rollout.py)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np
import warp as wp

from .errors import ProblemError

if TYPE_CHECKING:
    from .solution import Solution, Trajectory


def rollout(solution: "Solution", starts: Sequence[Sequence[float]]) -> list["Trajectory"]:
    from .kernels import build_policy_rollout_kernel, build_rollout_kernel
    from .kernels.types import state_type
    from .solver import axis_tables_args, kernel_flags
    from .solution import Trajectory

    problem = solution.problem
    n, m, T = problem.state_dim, problem.input_dim, problem.horizon
    starts = np.asarray(starts, dtype=np.float64)
    if starts.size == 0:
        return []
    if starts.ndim == 1:
        starts = starts[None, :]
    if starts.ndim != 2 or starts.shape[1] != n:
        raise ProblemError("rollouts.start", f"each start needs {n} coordinates, got shape {starts.shape}")
    if not (solution.keeps_values or solution.keeps_policy):
        raise ProblemError(
            "rollouts", "rollouts need V(·, t) or the policy for every t; neither fitted the memory budget"
        )
    device = solution.device
    args = solution._args
    count = starts.shape[0]
    vec = state_type(n)
    starts_arg = wp.array(starts.astype(np.float32), dtype=vec, device=device)
    states_out = wp.zeros((count, T + 1), dtype=vec, device=device)
    inputs_out = wp.full((count, max(T, 1)), -1, dtype=wp.int32, device=device)
    length_out = wp.zeros(count, dtype=wp.int32, device=device)
    status_out = wp.zeros(count, dtype=wp.int32, device=device)
    stop = 1 if problem.objective.stops_at_target else 0
    outputs = [states_out, inputs_out, length_out, status_out]
    if solution.keeps_values and (T + 1) * problem.grid.size <= 2**31 - 1:
        stage, _, _ = problem.objective.funcs(n, m)
        flags = kernel_flags(problem, feasible_mask=False)
        flags.pop("table_axes")  # tables and masks describe grid nodes; rollout states are off the grid
        flags.pop("feasible_mask")
        flags.pop("axis_passes")
        flags.pop("input_runs")  # runs are tabulated per grid node, like the axis tables
        kernel = build_rollout_kernel(n, m, problem.dynamics.func, stage, **flags)
        inputs = [solution._values, starts_arg, args.inputs, T, stop, args.scene, axis_tables_args(0, 0, device),
                  *outputs]
    elif solution.keeps_policy and T * problem.grid.size <= 2**31 - 1:
        policy = solution._policy
        kernel = build_policy_rollout_kernel(n, m, problem.dynamics.func, policy.dtype)
        inputs = [policy, starts_arg, args.inputs, T, stop, args.scene, *outputs]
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
