"""`solve`: the backward sweep of the GBE, one step plan and one fused kernel launch per time step.

Chooses the `StepPlan` (plan.py) and the memory plan (memory.py) before allocating anything,
packs the problem for the device once (args.py), launches the terminal kernel then T step
kernels; on CUDA the T launches are captured in CUDA graphs and replayed."""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np
import warp as wp

from . import _warp
from .args import DeviceArgs, axis_tables_args, mask_words
from .errors import MemoryBudgetError, ProblemError
from .kernels.plan import Interpolation, ObstacleTest, StepPlan
from .kernels.status import MAX_INDEX
from .memory import available_bytes, plan_memory
from .plan import check_plan, moving_axes, plan_step
from .problem import Problem
from .solution import Solution


def solve(
    problem: Problem,
    device: str = "cpu",
    keep: str = "auto",
    memory_budget: int | None = None,
    progress: Callable[[int], None] | None = None,
    plan: StepPlan | None = None,
    checkpoint=None,
    every: int = 10,
    resume: bool = False,
) -> Solution:
    """Solve the GBE backwards from t = T to 0 on `device` ('cpu', 'cuda', 'cuda:N').

    keep: 'auto' keeps V for every t when it fits `memory_budget` bytes (default half the free
    device memory), else the policy as compact input indices, else only V(·,0); 'values',
    'policy' and 'final' force a choice. `progress(k)` is called as k more steps finish.
    `plan`: the step's strategies (default: `plan_step(problem, device)`, the fastest exact
    ones; pass another `plan_step(...)` for an ablation). `checkpoint` (a folder): V(·, t) (and the
    kept history) is written there atomically every `every` steps; `resume` continues from it,
    with a result bit-identical to an uninterrupted solve (gbe_warp/checkpoint.py)."""
    from .kernels.step import build_step_kernels, build_terminal_kernel, policy_dtype
    from .kernels.tables import build_axis_table_kernel, build_feasible_mask_kernel, build_input_runs_kernel

    device = _warp.resolve_device(device)
    n_nodes = problem.grid.size
    if n_nodes > MAX_INDEX:
        raise ProblemError("states.points", f"the grid has {n_nodes} nodes; at most {MAX_INDEX} are supported")
    free_bytes = available_bytes(device)
    if plan is None:
        plan = plan_step(problem, device)
        memory = plan_memory(problem, free_bytes, keep, memory_budget, device,
                             _scratch_bytes(problem, dataclasses.replace(plan, table_axes=())))
        # Tables and the mask are optimisations: together they take at most half of what the
        # memory plan leaves free (tables first), and never change what the solve keeps.
        spare = (free_bytes - memory.device_bytes) // 2
        if plan.table_axes and _tables_bytes(problem, plan) > spare:
            plan = plan_step(problem, device, tables=False)
        spare -= _tables_bytes(problem, plan)
        if plan.obstacles is ObstacleTest.MASK and not _mask_fits(problem, spare):
            plan = plan_step(problem, device, tables=bool(plan.table_axes), mask_fits=False)
        memory = dataclasses.replace(memory, device_bytes=memory.device_bytes + _tables_bytes(problem, plan)
                                     + _mask_bytes(problem, plan))
    else:
        plan = check_plan(problem, plan)
        memory = plan_memory(problem, free_bytes, keep, memory_budget, device,
                             _scratch_bytes(problem, plan) + _mask_bytes(problem, plan))
    n, m, T = problem.state_dim, problem.input_dim, problem.horizon
    stage, terminal, empty = problem.objective.funcs(n, m)
    dynamics = problem.dynamics.func

    started = time.perf_counter()
    step_kernels = build_step_kernels(n, m, dynamics, stage, empty, plan)
    terminal_kernel = build_terminal_kernel(n, terminal)
    table_kernel = build_axis_table_kernel(n, m, dynamics) if plan.table_axes else None
    mask_kernel = build_feasible_mask_kernel(n, m, dynamics) if plan.obstacles is ObstacleTest.MASK else None
    runs_kernel = build_input_runs_kernel() if plan.interpolation is Interpolation.RUNS else None
    for kernel in (*step_kernels, terminal_kernel, *(k for k in (table_kernel, mask_kernel, runs_kernel) if k)):
        wp.load_module(kernel.module, device=device)
    compiled = time.perf_counter()

    try:
        args = DeviceArgs(problem, device, plan)
        if memory.keep_values:
            values = wp.empty((T + 1) * n_nodes, dtype=wp.float32, device=device)
            value_slice = lambda t: values[t * n_nodes : (t + 1) * n_nodes]  # noqa: E731
        else:
            # Two separate slices (t even, t odd): one array of 2·N could pass Warp's int32 shape limit.
            pair = (wp.empty(n_nodes, dtype=wp.float32, device=device), wp.empty(n_nodes, dtype=wp.float32, device=device))
            values = pair[0]
            value_slice = lambda t: pair[t % 2]  # noqa: E731
        dtype = policy_dtype(plan.policy)
        if memory.keep_policy:
            policy = wp.empty(T * n_nodes, dtype=dtype, device=device)
            policy_slice = lambda t: policy[t * n_nodes : (t + 1) * n_nodes]  # noqa: E731
        else:
            policy = wp.empty(n_nodes, dtype=dtype, device=device)
            policy_slice = lambda t: policy  # noqa: E731
        words = mask_words(problem) if mask_kernel else 0
        tables = axis_tables_args(problem, plan, device, words)
        partial = wp.empty(n_nodes * plan.input_blocks, dtype=wp.vec2, device=device) if plan.split else None
    except RuntimeError as exc:  # the device refused an allocation the plan thought would fit
        if "alloc" not in str(exc).lower():
            raise
        raise MemoryBudgetError(memory.device_bytes, available_bytes(device), device,
                                f"allocation ({str(exc).splitlines()[0][:80]})") from None
    table_axes = sum(1 << a for a in plan.table_axes)
    # Tables of a time-invariant f are the same every step: built once, with the sweep's time.
    tables_once = problem.dynamics.time_invariant

    def launch_tables(t: int):
        wp.launch(table_kernel, dim=tables.cells.shape[0], inputs=[table_axes, args.inputs, t, args.scene, tables],
                  device=device)

    def launch_step(t: int):
        if table_kernel is not None and not tables_once:
            launch_tables(t)
        if not plan.split:
            wp.launch(step_kernels[0], dim=n_nodes,
                      inputs=[value_slice(t + 1), value_slice(t), policy_slice(t), args.inputs, t, args.scene, tables],
                      device=device)
            return
        wp.launch(step_kernels[0], dim=n_nodes * plan.input_blocks,
                  inputs=[value_slice(t + 1), partial, args.inputs, plan.block_size, t, args.scene, tables],
                  device=device)
        wp.launch(step_kernels[1], dim=n_nodes,
                  inputs=[partial, value_slice(t), policy_slice(t), plan.input_blocks, t, args.scene, tables],
                  device=device)

    from . import checkpoint as checkpoints

    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ProblemError("every", f"must be a whole number of steps >= 1, got {every!r}")
    digest = checkpoints.fingerprint(problem, plan, memory) if checkpoint is not None else ""
    start = T
    if resume:
        if checkpoint is None:
            raise ProblemError("resume", "needs a checkpoint folder")
        start, saved_values, saved_policy = checkpoints.load(checkpoint, digest, 2 * memory.device_bytes + (1 << 26))
        expect = ((T + 1 - start) if memory.keep_values else 1) * n_nodes
        if not 0 <= start <= T or saved_values.size != expect or (memory.keep_policy and (
                saved_policy is None or saved_policy.size != (T - start) * n_nodes)):
            raise ProblemError("checkpoint", f"{checkpoint}: its arrays do not fit this solve")
        if memory.keep_values:
            values[start * n_nodes:].assign(wp.array(saved_values.astype(np.float32), device=device))
        else:
            value_slice(start).assign(wp.array(saved_values.astype(np.float32), device=device))
        if memory.keep_policy and start < T:
            policy[start * n_nodes:].assign(wp.array(saved_policy, dtype=dtype, device=device))

    steps = list(range(start - 1, -1, -1))
    cuda = wp.get_device(device).is_cuda
    chunk = len(steps) if progress is None else (max(1, len(steps) // 20) if cuda else 1)
    if checkpoint is not None:
        chunk = min(max(1, chunk), every)
    since_saved = 0
    chunks = [steps[i : i + chunk] for i in range(0, len(steps), max(1, chunk))] or [[]]
    graphs = None
    if plan.graph and cuda:
        graphs = []
        for steps_of_chunk in chunks:
            with wp.ScopedCapture(device=device) as capture:
                for t in steps_of_chunk:
                    launch_step(t)
            graphs.append(capture.graph)
    wp.synchronize_device(device)
    prepared = time.perf_counter()

    if mask_kernel is not None:  # part of the sweep's time: it replaces every step's obstacle tests
        wp.launch(mask_kernel, dim=words * n_nodes, inputs=[args.inputs, args.scene, tables], device=device)
    if table_kernel is not None and tables_once:
        launch_tables(0)
    if runs_kernel is not None:
        run_axis = moving_axes(problem)[-1]
        wp.launch(runs_kernel, dim=problem.grid.points[run_axis], inputs=[run_axis, problem.input_count, tables],
                  device=device)
    if start == T:
        wp.launch(terminal_kernel, dim=n_nodes, inputs=[value_slice(T), T, args.scene], device=device)
    for i, steps_of_chunk in enumerate(chunks):
        if graphs is not None:
            wp.capture_launch(graphs[i])
        else:
            for t in steps_of_chunk:
                launch_step(t)
        since_saved += len(steps_of_chunk)
        if checkpoint is not None and steps_of_chunk and since_saved >= every:
            since_saved = 0
            low = steps_of_chunk[-1]
            wp.synchronize_device(device)
            checkpoints.save(checkpoint, digest, low,
                             values[low * n_nodes:].numpy() if memory.keep_values else value_slice(low).numpy(),
                             policy[low * n_nodes:].numpy() if memory.keep_policy else None)
        if progress is not None:
            wp.synchronize_device(device)
            progress(len(steps_of_chunk))
    wp.synchronize_device(device)
    finished = time.perf_counter()
    if checkpoint is not None:
        checkpoints.remove(checkpoint)

    timings = {
        "compile_s": compiled - started,
        "prepare_s": prepared - compiled,
        "sweep_s": finished - prepared,
        "step_s": (finished - prepared) / max(T, 1),
    }
    return Solution(problem, device, plan, memory, values, policy, args, timings)


def _scratch_bytes(problem: Problem, plan: StepPlan) -> int:
    """The split kernel's partial results — one (value, index) pair per (block, node) — and the
    plan's axis tables."""
    return (8 * problem.grid.size * plan.input_blocks if plan.split else 0) + _tables_bytes(problem, plan)


def _tables_bytes(problem: Problem, plan: StepPlan) -> int:
    """Axis tables (a vec4 cell and a coordinate per (axis, input, node index)) and input runs."""
    if not plan.table_axes:
        return 0
    points = max(problem.grid.points)
    runs = (16 * problem.input_count * points + 4 * points) if plan.interpolation is Interpolation.RUNS else 0
    return 20 * problem.state_dim * problem.input_count * points + runs


def _mask_bytes(problem: Problem, plan: StepPlan) -> int:
    return (4 * mask_words(problem) + 1) * problem.grid.size if plan.obstacles is ObstacleTest.MASK else 0


def _mask_fits(problem: Problem, spare_bytes: int) -> bool:
    words = mask_words(problem)
    return (4 * words + 1) * problem.grid.size <= spare_bytes and words * problem.grid.size <= MAX_INDEX
