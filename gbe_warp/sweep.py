"""`Sweep`: the step kernels of one plan, compiled and ready to launch on one device — the piece
the finite-horizon solve (solver.py) and the fixed-point iteration (convergence.py) share.

Building one compiles the kernels (`compile_s`), packs the problem for the device (args.py) and
allocates what the plan's pieces need (axis tables, the obstacle mask, the split's partial
results); `prepare()` fills them (part of the sweep's time); `step(t, value_next, value_out,
policy_out)` launches one step: V(·, t) from V(·, t+1). On the CPU a step is split into pieces of
nodes run by a pool of threads (launch_pool.py: Warp runs one CPU launch on one thread, and
ctypes releases the GIL while it runs); every node is computed as in one launch, so the result
is bit-identical for any number of threads."""

from __future__ import annotations

import os
import time

import warp as wp

from ._warp import load_kernels
from .args import DeviceArgs, axis_tables_args, mask_words
from .block_passes import BlockPasses
from .errors import MemoryBudgetError, ProblemError
from .launch_pool import LaunchPool
from .layer_lists import LayerLists, layer_lists_apply, row_lists_apply
from .kernels.plan import Interpolation, ObstacleTest, StepPlan
from .memory import MemoryPlan, available_bytes
from .plan import moving_axes
from .problem import Problem


#: Pieces per thread of a CPU step: more than one, so that a thread whose piece is mostly obstacle
#: nodes (cheap) takes another instead of idling.
SLABS_PER_THREAD = 4
#: A thread is worth its hand-off (about 0.1 ms a step) only with this many (node, input) pairs
#: to evaluate: a tiny grid stepped many times runs on one thread.
MIN_PAIRS_PER_THREAD = 1 << 16


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def max_threads() -> int:
    """The most step threads one may ask for: beyond the cores they only add hand-offs, and
    thousands of Python threads take minutes to start and wake (a typo must not hang a solve)."""
    return max(64, 4 * _cores())


def cpu_threads(threads: int | None = None) -> int:
    """Threads for a CPU step: `threads`, else $GBE_THREADS, else the cores this process may use."""
    key = "threads"
    if threads is None:
        env = os.environ.get("GBE_THREADS", "").strip()
        if not env:
            return _cores()
        key = "GBE_THREADS"
        try:
            threads = int(env)
        except ValueError:
            raise ProblemError(key, f"expected a whole number of threads, got {env!r}") from None
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ProblemError(key, f"must be a whole number >= 1, got {threads!r}")
    if threads > max_threads():
        raise ProblemError(key, f"{threads} threads asked for; at most {max_threads()} (64, or 4 a core where "
                                f"that is more; this process may use {_cores()} cores)")
    return threads


class Sweep:
    """The compiled step of `plan` for `problem` on `device`, with the objective maps `stage`,
    `terminal`, `empty` (default: the problem's own); `threads` for a CPU step (default: every
    core, fewer when the grid is too small to pay for them). With a slab's `window`
    (slabs.Window, a `plan.slab` plan) the device holds that window's nodes and a step computes
    the slab's own. `companions`: kernels the solve will launch later (a rollout's), compiled
    with the step's, in parallel."""

    def __init__(self, problem: Problem, device: str, plan: StepPlan, memory: MemoryPlan, funcs=None,
                 threads: int | None = None, window=None, companions=()):
        from .kernels.step import build_step_kernels, build_terminal_kernel
        from .kernels.tables import (
            build_axis_ranges_kernel,
            build_axis_table_kernel,
            build_feasible_mask_kernel,
            build_input_runs_kernel,
            build_node_flags_kernel,
            build_row_lists_kernel,
        )

        from .kernels.plan import Game

        n, m = problem.state_dim, problem.input_dim
        stage, terminal, empty = funcs or problem.objective.funcs(n, m, plan.disturbance_dim)
        dynamics = problem.dynamics.func
        self.problem, self.device, self.plan = problem, device, plan
        started = time.perf_counter()
        # The block passes (block_passes.py) replace the fused step kernel by a tree of launches.
        self.passes = (BlockPasses(problem, device, plan, stage, empty)
                       if plan.interpolation is Interpolation.PASSES else None)
        self.step_kernels = (self.passes.kernels if self.passes is not None
                             else build_step_kernels(n, m, dynamics, stage, empty, plan))
        fold = plan.game if problem.objective.terminal_reads_disturbance and funcs is None else Game.NONE
        self.terminal_kernel = build_terminal_kernel(n, terminal, plan.distances, fold, plan.disturbance_dim,
                                                     plan.meshes)
        self.table_kernel = build_axis_table_kernel(n, m, dynamics) if plan.table_axes else None
        # The stencil's mask comes from the axis tables' per-axis shares (kernels/tables.py).
        self.mask_kernel = (build_feasible_mask_kernel(n, m, dynamics, plan.meshes, plan.input_points)
                            if plan.obstacles is ObstacleTest.MASK else None)
        self.flags_kernel = build_node_flags_kernel(n, m, dynamics, plan.meshes) if plan.node_flags else None
        self.runs_kernel = build_input_runs_kernel() if plan.interpolation is Interpolation.RUNS else None
        # The stencil's cull and mask read each node's box of next states from per-axis ranges of the tables.
        self.ranges_kernel = (build_axis_ranges_kernel(plan.input_points) if plan.input_points
                              and plan.obstacles in (ObstacleTest.CULL, ObstacleTest.MASK) else None)
        listed = layer_lists_apply(problem, plan, device, window)
        rows = listed and self.ranges_kernel is not None and row_lists_apply(problem, plan)
        self.rows_kernel = build_row_lists_kernel(n) if rows else None
        load_kernels((*self.step_kernels, *companions, self.terminal_kernel, *self._setup_kernels()), device)
        self.compile_s = time.perf_counter() - started
        if (window is not None) != plan.slab or (plan.slab and plan.split):
            raise ValueError(f"a slab's window goes with a slab plan, never split: {plan}")
        # The nodes this device holds, and the range [first, first + count) of them a step computes.
        nodes = problem.grid.size if window is None else window.nodes
        self.nodes, (self.first, self.count) = nodes, ((0, nodes) if window is None else window.owned_nodes)
        try:
            self.args = DeviceArgs(problem, device, plan, window)
            self.words = mask_words(problem) if self.mask_kernel else 0
            # A CPU thread takes all of a node's words (one cull of the obstacles a node), a GPU one.
            self.mask_words_a_thread = 1 if wp.get_device(device).is_cuda else max(self.words, 1)
            self.tables = axis_tables_args(problem, plan, device, self.words, nodes, plan.node_flags)
            self.lists = LayerLists(problem, self.tables, device, rows) if listed else None
            if self.lists is not None:
                self.tables.listed, self.tables.layers = self.lists.array, self.lists.layers
                self.tables.list_stride = self.lists.stride
                self.tables.row_listed, self.tables.row_lists = self.lists.row_array, self.lists.rows
            self.partial = wp.empty(nodes * plan.input_blocks, dtype=wp.vec2, device=device) if plan.split else None
            if self.passes is not None:
                self.passes.allocate(nodes)
        except RuntimeError as exc:  # the device refused an allocation the plan thought would fit
            raise allocation_error(exc, memory, device) from None
        self.table_axes = sum(1 << a for a in plan.table_axes)
        # Tables of a time-invariant f are the same every step: built once, in prepare().
        self.tables_once = problem.dynamics.time_invariant
        self._tables_t = None  # the t the tables of a time-varying f were last built for
        if wp.get_device(device).is_cuda or plan.split:
            self.threads = 1
        elif threads is None:  # as many as the cores and the work pay for
            self.threads = max(1, min(cpu_threads(), self.count * problem.input_count // MIN_PAIRS_PER_THREAD))
        else:  # as many as asked for (a piece has at least one node)
            self.threads = min(cpu_threads(threads), self.count)
        self.pool = LaunchPool(self.threads, device) if self.threads > 1 else None
        self.pieces = _pieces(self.count, self.threads, self.first)
        self.all_pieces = _pieces(self.nodes, self.threads)  # every node held (a slab's window: its halo too)

    def _launch_pieces(self, kernel, count: int, inputs: list, pieces=None, first: int = 0) -> None:
        """`kernel` over threads first..first + count, its last argument the first thread: one
        launch, or on the CPU pieces of them from the pool (every thread computes what it would in
        one launch)."""
        if self.pool is None:
            wp.launch(kernel, dim=count, inputs=[*inputs, first], device=self.device)
            return
        self.pool.run(kernel, inputs, pieces or _pieces(count, self.threads, first))

    def close(self) -> None:
        """Stop the CPU step's threads (a Sweep is not used after its solve)."""
        if self.pool is not None:
            self.pool.close()
            self.pool = None

    def _setup_kernels(self):
        return [k for k in (self.table_kernel, self.mask_kernel, self.flags_kernel, self.runs_kernel,
                            self.ranges_kernel, self.rows_kernel) if k is not None]

    def _launch_tables(self, t: int) -> None:
        self._launch_pieces(self.table_kernel, self.tables.cells.shape[0],
                            [self.table_axes, self.args.inputs, t, self.args.scene, self.tables])
        if self.ranges_kernel is not None:
            wp.launch(self.ranges_kernel, dim=self.tables.ranges.shape[0],
                      inputs=[self.problem.input_count, self.tables], device=self.device)

    def prepare(self) -> None:
        """What the plan computes once before the first step: the obstacle mask or the node flags
        (they replace every step's obstacle tests), the tables of a time-invariant f, the input runs."""
        problem, device = self.problem, self.device
        if self.table_kernel is not None and self.tables_once:  # before the stencil's mask, which reads them
            self._launch_tables(0)
        if self.mask_kernel is not None:
            per = self.mask_words_a_thread
            self._launch_pieces(self.mask_kernel, -(-self.words // per) * self.nodes,
                               [self.args.inputs, self.args.scene, self.tables, per])
        if self.flags_kernel is not None:
            self._launch_pieces(self.flags_kernel, self.nodes, [self.args.inputs, self.args.scene, self.tables],
                               self.all_pieces)
        if self.passes is not None and self.tables_once:
            self.passes.fill_tables(0, self.args.inputs, self.args.scene)
        if self.lists is not None:
            self.lists.read_next_states()
            self.lists.fill_held()
        if self.runs_kernel is not None:
            run_axis = moving_axes(problem)[-1]
            wp.launch(self.runs_kernel, dim=problem.grid.points[run_axis],
                      inputs=[run_axis, problem.input_count, self.tables], device=device)

    def terminal(self, value_out, horizon: int) -> None:
        """V(·, T) = φ_T, obstacle nodes at T (at every node the device holds: a slab's halo too)."""
        self._launch_pieces(self.terminal_kernel, self.nodes, [value_out, horizon, self.args.scene],
                            self.all_pieces)

    def step(self, t: int, value_next, value_out, policy_out, nodes: tuple[int, int] | None = None) -> None:
        """V(·, t) and the policy at t from V(·, t+1): one fused launch, the split's two, or the block
        passes' tree of launches (block_passes.py).
        `nodes` (first, count): only those of the owned nodes (a slab's boundary layers before
        its interior, so that the halo exchange overlaps the interior; never split)."""
        if not (value_next.is_contiguous and value_out.is_contiguous):  # the kernels read V at its addresses
            raise ValueError("Sweep.step takes contiguous V arrays (kernels/loads.py)")
        if self.table_kernel is not None and not self.tables_once and self._tables_t != t:
            self._launch_tables(t)
            self._tables_t = t
        if self.lists is not None:
            self.lists.fill(t)
        if self.rows_kernel is not None:
            self._launch_pieces(self.rows_kernel, 2 * self.tables.row_lists, [t, self.args.scene, self.tables])
        nodes_all, plan, args = self.problem.grid.size, self.plan, self.args
        if self.passes is not None:
            if nodes is not None:
                raise ValueError("the block passes step all of a slab's owned nodes at once")
            if not self.tables_once and self._tables_t != t:
                self.passes.fill_tables(t, args.inputs, args.scene)
                self._tables_t = t
            self.passes.step(t, value_next, value_out, policy_out, args.inputs, args.scene, self.tables,
                             lambda kernel, inputs, times=1: self._launch_pieces(
                                 kernel, self.nodes * times, inputs, self.all_pieces if times == 1 else None),
                             lambda kernel, inputs: self._launch_pieces(kernel, self.count, inputs, self.pieces,
                                                                        self.first), self.partial)
            return
        if not plan.split:
            first, count = (self.first, self.count) if nodes is None else nodes
            pieces = self.pieces if nodes is None else _pieces(count, self.threads, first)
            self._launch_pieces(self.step_kernels[0], count,
                               [value_next, value_out, policy_out, args.inputs, t, args.scene, self.tables],
                               pieces, first)
            return
        wp.launch(self.step_kernels[0], dim=nodes_all * plan.input_blocks,
                  inputs=[value_next, self.partial, args.inputs, plan.block_size, t, args.scene, self.tables],
                  device=self.device)
        wp.launch(self.step_kernels[1], dim=nodes_all,
                  inputs=[self.partial, value_out, policy_out, plan.input_blocks, t, args.scene, self.tables],
                  device=self.device)


def _pieces(count: int, threads: int, first: int = 0) -> list[tuple[int, int]]:
    """Threads first..first + count in SLABS_PER_THREAD × `threads` contiguous pieces (fewer when
    count is small)."""
    pieces = max(1, min(count, threads * SLABS_PER_THREAD))
    return [(first + count * k // pieces, first + count * (k + 1) // pieces) for k in range(pieces)]


def allocation_error(exc: RuntimeError, memory: MemoryPlan, device: str) -> Exception:
    """A refused device allocation as a MemoryBudgetError (anything else is re-raised as is)."""
    if "alloc" not in str(exc).lower():
        return exc
    return MemoryBudgetError(memory.device_bytes, available_bytes(device), device,
                             f"allocation ({str(exc).splitlines()[0][:80]})")
