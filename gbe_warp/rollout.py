"""Batched closed-loop rollouts on the device (kernel in kernels/rollout.py)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np
import warp as wp

from .errors import ProblemError

if TYPE_CHECKING:
    from .solution import Solution, Trajectory


def rollout(solution: "Solution", starts: Sequence[Sequence[float]]) -> list["Trajectory"]:
    from .kernels import build_rollout_kernel
    from .kernels.types import state_type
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
    if not solution.keeps_values:
        raise ProblemError(
            "rollouts", "rollouts re-optimise with V(·, t) for every t, which did not fit the memory budget"
        )
    if (T + 1) * problem.grid.size > 2**31 - 1:
        raise ProblemError("rollouts", "the value history is too large to index for rollouts")
    device = solution.device
    stage, _, _ = problem.objective.funcs(n, m)
    kernel = build_rollout_kernel(n, m, problem.dynamics.func, stage)
    args = solution._args
    count = starts.shape[0]
    vec = state_type(n)
    states_out = wp.zeros((count, T + 1), dtype=vec, device=device)
    inputs_out = wp.full((count, max(T, 1)), -1, dtype=wp.int32, device=device)
    length_out = wp.zeros(count, dtype=wp.int32, device=device)
    status_out = wp.zeros(count, dtype=wp.int32, device=device)
    wp.launch(
        kernel,
        dim=count,
        inputs=[solution._values, problem.grid.size, wp.array(starts.astype(np.float32), dtype=vec, device=device),
                args.inputs, T, 1 if problem.objective.stops_at_target else 0, args.grid, args.obstacles,
                args.target, args.keep_in, args.dynamics_params, args.objective_params,
                states_out, inputs_out, length_out, status_out],
        device=device,
    )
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
