"""`solve`: the backward sweep of the GBE, one fused kernel launch per time step.

Allocates V(·, t+1) and V(·, t) (or the whole history when it fits the memory budget),
launches the terminal kernel then T step kernels; on CUDA the T launches are captured in CUDA
graphs and replayed."""

from __future__ import annotations

import dataclasses
import time
from typing import Callable

import numpy as np
import warp as wp

from . import _warp
from .axis_passes import AxisPassStep, axis_moves
from .errors import ProblemError
from .memory import available_bytes, plan_memory, policy_bytes_per_entry
from .problem import Problem
from .solution import Solution

MAX_NODES = 2**31 - 1


class SolverArgs:
    """The device-side arguments of a problem, shared by the sweep and the rollout: the inputs
    and the `Scene` struct (grid, regions, parameters; kernels/types.py)."""

    def __init__(self, problem: Problem, device: str, no_input: int = 255):
        from .kernels.types import input_type, scene_struct

        n, m = problem.state_dim, problem.input_dim
        self.inputs = wp.array(problem.inputs.astype(np.float32), dtype=input_type(m), device=device)
        scene = scene_struct(n)()
        scene.grid = _warp.grid_args(problem.grid)
        scene.obstacles = _warp.region_args(problem.obstacles, n, device)
        scene.target = _warp.region_args(problem.target, n, device)
        scene.keep_in = _warp.region_args(problem.keep_in, n, device)
        scene.dynamics_params = _warp.float_array(problem.dynamics.params, device)
        scene.objective_params = _warp.float_array(problem.objective.kernel_params(n, m, problem.horizon), device)
        scene.infeasible_value = problem.objective.infeasible_value(problem.horizon)
        scene.no_input = no_input
        self.scene = scene
        self.no_input = no_input


def solve(
    problem: Problem,
    device: str = "cpu",
    keep: str = "auto",
    memory_budget: int | None = None,
    progress: Callable[[int], None] | None = None,
    use_graph: bool = True,
    input_split: int | None = None,
    axis_tables: bool = True,
    layer_cache: bool = True,
    feasible_mask: bool = True,
    input_runs: bool = True,
    axis_passes: bool = False,
) -> Solution:
    """Solve the GBE backwards from t = T to 0 on `device` ('cpu', 'cuda', 'cuda:N').

    keep: 'auto' keeps V for every t when it fits `memory_budget` bytes (default half the free
    device memory), else the policy as compact input indices, else only V(·,0); 'values',
    'policy' and 'final' force a choice. `progress(k)` is called as k more steps finish.
    `input_split` blocks of inputs per node run in parallel (default: on a GPU, enough to fill
    it for grids below 2^17 nodes; one block otherwise).
    `axis_tables` tabulates the separable axes of the dynamics once per step (BENCHMARKS.md:
    1.7–2.6× on the CPU backend).
    `layer_cache` (when one axis alone moves with the input) reuses the interpolation over the
    other axes between inputs; `feasible_mask` (static obstacles, time-invariant dynamics) tests
    the obstacles once per solve, one bit per (node, input), when the mask takes at most half of
    the memory the solve leaves free; `input_runs` (φ ignoring u, one moving axis: Dubins) reads
    two inputs per run of inputs sharing a cell instead of every input, with the same result;
    `axis_passes` (separable f whose inputs are a product of per-axis moves: the point mass)
    interpolates V one axis at a time (kernels/passes.py; off by default: no faster on the CPU
    backend, measured on a GPU by `tools/gpu_check.py --ablation`). The others are on except
    for ablations."""
    from .kernels import (
        build_axis_table_kernel,
        build_feasible_mask_kernel,
        build_input_runs_kernel,
        build_split_step_kernels,
        build_step_kernel,
        build_terminal_kernel,
    )

    device = _warp.resolve_device(device)
    n_nodes = problem.grid.size
    if n_nodes > MAX_NODES:
        raise ProblemError("states.points", f"the grid has {n_nodes} nodes; at most {MAX_NODES} are supported")
    flags = kernel_flags(problem, axis_tables, layer_cache, feasible_mask, input_runs, axis_passes)
    moves = axis_moves(problem) if flags["axis_passes"] else None
    if moves is not None:
        slices, block = split_blocks(problem, moves.groups, device, input_split)
        scratch = moves.scratch_bytes(n_nodes, slices)
    else:
        slices, block = input_blocks(problem, device, input_split)
        scratch = 8 * n_nodes * slices if slices > 1 else 0
    free_bytes = available_bytes(device)
    plan = plan_memory(problem, free_bytes, keep, memory_budget, device, scratch)
    # The mask is an optimisation: it takes at most half of what the plan leaves free, and never
    # changes what the solve keeps.
    words = mask_words(problem) if flags["feasible_mask"] else 0
    mask_bytes = (4 * words + 1) * n_nodes if words else 0
    if words and (mask_bytes > (free_bytes - plan.device_bytes) // 2 or words * n_nodes > MAX_NODES):
        flags = kernel_flags(problem, axis_tables, layer_cache, feasible_mask=False, input_runs=input_runs,
                             axis_passes=axis_passes)
        words, mask_bytes = 0, 0
    plan = dataclasses.replace(plan, device_bytes=plan.device_bytes + mask_bytes)
    n, m, T = problem.state_dim, problem.input_dim, problem.horizon
    policy_dtype = wp.uint8 if policy_bytes_per_entry(problem.input_count) == 1 else wp.uint16
    no_input = 255 if policy_dtype == wp.uint8 else 65535
    stage, terminal, empty = problem.objective.funcs(n, m)

    started = time.perf_counter()
    pass_step = None
    if moves is not None:
        pass_step = AxisPassStep(problem, moves, device, flags, stage, empty, policy_dtype, slices, block)
        step_kernels = pass_step.kernels
    elif slices > 1:
        step_kernels = build_split_step_kernels(n, m, problem.dynamics.func, stage, empty, policy_dtype,
                                                **step_kernel_flags(flags))
    else:
        step_kernels = (build_step_kernel(n, m, problem.dynamics.func, stage, empty, policy_dtype,
                                          **step_kernel_flags(flags)),)
    terminal_kernel = build_terminal_kernel(n, terminal)
    table_kernel = build_axis_table_kernel(n, m, problem.dynamics.func) if flags["table_axes"] else None
    mask_kernel = build_feasible_mask_kernel(n, m, problem.dynamics.func) if words else None
    runs_kernel = build_input_runs_kernel() if flags["input_runs"] else None
    for kernel in (*step_kernels, terminal_kernel,
                   *(k for k in (table_kernel, mask_kernel, runs_kernel) if k is not None)):
        wp.load_module(kernel.module, device=device)
    compiled = time.perf_counter()

    args = SolverArgs(problem, device, no_input)
    if plan.keep_values:
        values = wp.empty((T + 1) * n_nodes, dtype=wp.float32, device=device)
        value_slice = lambda t: values[t * n_nodes : (t + 1) * n_nodes]  # noqa: E731
    else:
        # Two separate slices (t even, t odd): one array of 2·N could pass Warp's int32 shape limit.
        pair = (wp.empty(n_nodes, dtype=wp.float32, device=device), wp.empty(n_nodes, dtype=wp.float32, device=device))
        values = pair[0]
        value_slice = lambda t: pair[t % 2]  # noqa: E731
    if plan.keep_policy:
        policy = wp.empty(T * n_nodes, dtype=policy_dtype, device=device)
        policy_slice = lambda t: policy[t * n_nodes : (t + 1) * n_nodes]  # noqa: E731
    else:
        policy = wp.empty(n_nodes, dtype=policy_dtype, device=device)
        policy_slice = lambda t: policy  # noqa: E731

    def launch_terminal():
        wp.launch(terminal_kernel, dim=n_nodes, inputs=[value_slice(T), T, args.scene], device=device)

    partial = wp.empty(n_nodes * slices, dtype=wp.vec2, device=device) if slices > 1 and moves is None else None
    tables = axis_tables_args(n * max(problem.grid.points) * problem.input_count if table_kernel else 0,
                              max(problem.grid.points) if table_kernel else 0, device, words, n_nodes,
                              problem.input_count if runs_kernel else 0)

    # Tables of a time-invariant f are the same every step: built once, with the sweep's time.
    tables_once = problem.dynamics.time_invariant

    def launch_tables(t: int):
        wp.launch(table_kernel, dim=tables.cells.shape[0],
                  inputs=[flags["table_axes"], args.inputs, t, args.scene, tables], device=device)

    def launch_step(t: int):
        if table_kernel is not None and not tables_once:
            launch_tables(t)
        if pass_step is not None:
            pass_step.launch(value_slice(t + 1), value_slice(t), policy_slice(t), t, args.inputs, args.scene, tables)
            return
        if slices == 1:
            wp.launch(step_kernels[0], dim=n_nodes,
                      inputs=[value_slice(t + 1), value_slice(t), policy_slice(t), args.inputs, t, args.scene, tables],
                      device=device)
            return
        wp.launch(step_kernels[0], dim=n_nodes * slices,
                  inputs=[value_slice(t + 1), partial, args.inputs, block, t, args.scene, tables], device=device)
        wp.launch(step_kernels[1], dim=n_nodes,
                  inputs=[partial, value_slice(t), policy_slice(t), slices, t, args.scene, tables], device=device)

    steps = list(range(T - 1, -1, -1))
    chunks = _chunks(steps, 1 if progress is not None and not wp.get_device(device).is_cuda else
                     (max(1, len(steps) // 20) if progress is not None else len(steps)))
    graphs = None
    if use_graph and wp.get_device(device).is_cuda:
        graphs = []
        for chunk in chunks:
            with wp.ScopedCapture(device=device) as capture:
                for t in chunk:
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
    launch_terminal()
    for i, chunk in enumerate(chunks):
        if graphs is not None:
            wp.capture_launch(graphs[i])
        else:
            for t in chunk:
                launch_step(t)
        if progress is not None:
            wp.synchronize_device(device)
            progress(len(chunk))
    wp.synchronize_device(device)
    finished = time.perf_counter()

    timings = {
        "input_split": slices,
        "flags": flags,
        "compile_s": compiled - started,
        "prepare_s": prepared - compiled,
        "sweep_s": finished - prepared,
        "step_s": (finished - prepared) / max(T, 1),
    }
    return Solution(problem, device, plan, values, policy, args, timings)


#: On a GPU, grids below SPLIT_BELOW nodes get their inputs split into blocks so that about
#: GPU_THREADS threads run. Measured on an H100 (BENCHMARKS.md): the 40³ point mass gains 1.21×
#: with 16 blocks, while the 60³ Dubins car (216,000 nodes) is 12 % slower with 5 blocks.
GPU_THREADS = 1 << 20
SPLIT_BELOW = 1 << 17


def input_blocks(problem: Problem, device: str, input_split: int | None) -> tuple[int, int]:
    """(number of input blocks, inputs per block). One block on the CPU backend (one thread)."""
    return split_blocks(problem, problem.input_count, device, input_split, input_run(problem.inputs))


def split_blocks(problem: Problem, count: int, device: str, input_split: int | None, run: int = 1) -> tuple[int, int]:
    """(number of blocks, items per block) for `count` items a node (inputs, or the axis
    passes' groups): on a GPU and a grid below SPLIT_BELOW nodes, enough (block, node) threads
    to fill it, blocks rounded up to whole runs of `run` items; one block on the CPU backend."""
    if input_split is None:
        if not wp.get_device(device).is_cuda or problem.grid.size >= SPLIT_BELOW:
            return 1, count
        input_split = -(-GPU_THREADS // problem.grid.size)
    slices = max(1, min(int(input_split), count))
    if problem.grid.size * slices > MAX_NODES:
        slices = max(1, MAX_NODES // problem.grid.size)
    block = -(-count // slices)
    if 1 < run < block:
        block = -(-block // run) * run  # whole runs per block keep the layer cache's hits
    return -(-count // block), block


def input_run(inputs: np.ndarray) -> int:
    """How many leading inputs differ only in their last component (a Cartesian input grid's last
    axis): consecutive inputs the layer cache serves from the same cells of the other axes."""
    if inputs.shape[1] < 2:
        return 1
    same = np.all(inputs[:, :-1] == inputs[0, :-1], axis=1)
    return int(np.argmin(same)) if not same.all() else int(inputs.shape[0])


def kernel_flags(problem: Problem, axis_tables: bool = True, layer_cache: bool = True,
                 feasible_mask: bool = True, input_runs: bool = True, axis_passes: bool = False) -> dict:
    """Structural flags of the step kernel: which work can leave the input loop (kernels/sweep.py)."""
    free = set(problem.dynamics.input_free_axes)
    tabulated = set(problem.dynamics.separable_axes) - free if axis_tables else set()
    moving = moving_axes(problem)
    shapes = (*problem.obstacles.spheres, *problem.obstacles.boxes)
    tested = {k for shape in shapes for k in range(shape.ndim)}
    hoist = tested <= free
    mask = (feasible_mask and bool(shapes) and not hoist and problem.dynamics.time_invariant
            and not any(shape.moving for shape in shapes))
    return {
        "free_axes": sum(1 << k for k in free),
        "hoist_obstacles": hoist,
        "cull_obstacles": bool(shapes) and not hoist and not mask,
        "feasible_mask": mask,
        "table_axes": sum(1 << k for k in tabulated),
        "layer_cache": layer_cache and layers_pay(problem),
        "input_runs": bool(input_runs and layer_cache and hoist and problem.dynamics.time_invariant
                           and problem.objective.ignores_input and len(moving) == 1
                           and set(moving) <= tabulated),
        "axis_passes": bool(axis_passes and tabulated == set(range(problem.state_dim)) and passes_fit(problem)),
    }


def step_kernel_flags(flags: dict) -> dict:
    """The flags `build_step_kernel` and `build_split_step_kernels` take (not the solver's choice
    of the one-axis-at-a-time step, which uses kernels of its own)."""
    return {key: value for key, value in flags.items() if key != "axis_passes"}


def passes_fit(problem: Problem) -> bool:
    """Whether the one-axis-at-a-time step serves this problem and its last level stays within
    the kernels' int32 indexing."""
    moves = axis_moves(problem)
    return moves is not None and moves.level_sizes(problem.grid.size)[-1] <= MAX_NODES


def moving_axes(problem: Problem) -> list[int]:
    """Axes of f(x, u) that move with the input, in order (Dubins: the heading)."""
    return [a for a in range(problem.state_dim) if a not in problem.dynamics.input_free_axes]


def layers_pay(problem: Problem) -> bool:
    """Whether the layer cache (kernels/sweep.py) should hit often: one axis moves with the input
    (Dubins), or every moving axis is separable and driven by an input axis of its own, the last
    by the fastest-varying one (the integrator). Elsewhere (the 6-D double integrator: u_z moves
    both p_z and v_z) almost every input would miss, so the plain blend is kept."""
    dynamics = problem.dynamics
    moving = moving_axes(problem)
    if len(moving) == 1:
        return True
    return len(moving) == problem.input_dim and set(moving) <= set(dynamics.separable_axes)


def axis_tables_args(size: int, points: int, device: str, mask_words: int = 0, nodes: int = 0, run_inputs: int = 0):
    """The `AxisTables` struct: `size` axis-table entries, a feasibility mask of `mask_words`
    words per node and room for the runs of `run_inputs` inputs at each of `points` node indices
    (one placeholder entry where there are none)."""
    from .kernels.types import AxisTables

    tables = AxisTables()
    tables.cells = wp.zeros(max(1, size), dtype=wp.vec4, device=device)
    tables.states = wp.zeros(max(1, size), dtype=wp.float32, device=device)
    tables.points = int(points)
    tables.feasible = wp.zeros(max(1, mask_words * nodes), dtype=wp.int32, device=device)
    tables.words = int(mask_words)
    tables.blocked = wp.zeros(max(1, nodes if mask_words else 0), dtype=wp.uint8, device=device)
    tables.runs = wp.zeros(max(1, run_inputs * points), dtype=wp.vec4i, device=device)
    tables.run_counts = wp.zeros(max(1, points if run_inputs else 0), dtype=wp.int32, device=device)
    return tables


def mask_words(problem: Problem) -> int:
    """32-bit words per node of the feasibility mask: one bit per input."""
    return -(-problem.input_count // 32)


def _chunks(items: list, size: int) -> list[list]:
    size = max(1, size)
    return [items[i : i + size] for i in range(0, len(items), size)] or [[]]
