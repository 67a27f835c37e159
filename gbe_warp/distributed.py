"""`solve_distributed`: the backward sweep over several MPI ranks, one slab of the grid each
(slabs.py), the halo exchanged after every step (ranks.py), the result gathered on the root —
or, when it is too large for one rank (or asked so), kept on the slabs (slab_solution.py).

Every rank runs the one-process step kernels of the same plan on its window (`plan.slab`), so
each node's value and input are computed from the same numbers by the same code: the result is
bit-identical to a one-process solve, for any number of ranks. Gathered, the root rank returns
the Solution (its arrays on the root's device, or on the host when they do not fit there) and
the other ranks None; kept on the slabs, every rank returns its SlabSolution. The kernels index
a rank's window only, so the whole grid may have more than 2³¹ nodes when the result stays on
the slabs. Design and the scaling model: docs/distributed.md."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import warp as wp

from . import _warp
from .args import DeviceArgs, mask_words
from .block_passes import passes_bytes
from .convergence import check_convergent, converging_funcs, iterate_to_fixed_point
from .errors import GbeError, MemoryBudgetError, ProblemError
from .kernels.plan import Interpolation, ObstacleTest, StepPlan
from .kernels.status import MAX_INDEX
from .memory import (
    MemoryPlan,
    available_bytes,
    base_bytes,
    policy_bytes_per_entry,
    tables_bytes,
)
from .plan import check_plan, plan_step
from .problem import Convergence, Problem
from .ranks import DistributedError, Ranks, host_share
from .slab_solution import SlabSolution
from .slabs import Window, slab_layers, step_transfers, transfers, window_of
from .solution import Solution
from .sweep import Sweep, allocation_error

_KEEPS = ("values", "policy", "final")
#: Where the result goes: 'root' gathers it on rank 0, 'slabs' leaves it on each rank's slab,
#: 'auto' gathers it when rank 0 can hold it (and Warp can index it), else leaves it.
GATHERS = ("auto", "root", "slabs")


def solve_distributed(problem: Problem, comm, device: str = "auto", keep: str = "auto",
                      memory_budget: int | None = None, progress=None, plan: StepPlan | None = None,
                      checkpoint=None, every: int = 10, resume: bool = False, threads: int | None = None,
                      timeout: float | None = None, convergence: Convergence | None = None,
                      gather: str = "auto", overlap: bool = True) -> Solution | SlabSolution | None:
    """`solve(problem, ..., comm=comm)` on each rank of `comm`: the same arguments as `solve`
    (`memory_budget` and the memory plan per rank; `device` 'auto' or 'cuda' takes the GPU of
    this rank's index on its host), plus `timeout`, the seconds any exchange may wait,
    `convergence` to iterate to V's fixed point (convergence.py) instead of T steps,
    `gather` (GATHERS): the Solution on the root, or a SlabSolution on every rank, and
    `overlap`: step the slab's boundary layers first and exchange them while its interior is
    stepped (on a GPU the interior kernel runs while the host exchanges; on CPU ranks it
    measured within the noise of the plain order — BENCHMARKS.md)."""
    ranks = Ranks(comm, timeout)
    error, state = None, None
    try:
        if convergence is not None and (checkpoint is not None or resume):
            raise ProblemError("checkpoint", "a converging solve keeps no checkpoints (it holds one V)")
        if gather not in GATHERS:
            raise ProblemError("gather", f"must be 'auto', 'root' or 'slabs', got {gather!r}")
        state = _Setup(problem, ranks, device, keep, memory_budget, plan, threads, convergence, gather, overlap)
    except Exception as exc:  # noqa: BLE001 — every rank must hear of it, or the others wait for this one
        if getattr(exc, "agreed", False) or isinstance(exc, DistributedError):  # all know, or a peer is silent
            raise
        error = exc
    ranks.agree(error)
    try:
        if convergence is not None:
            return state.converge(progress)
        return state.run(progress, checkpoint, every, resume)
    finally:
        state.sweep.close()


def rank_device(device: str, local_index: int) -> str:
    """'auto' or 'cuda': the GPU of this rank's index on its host (round robin), else the CPU."""
    _warp.init()
    name = str(device)
    if name in ("auto", "cuda") and wp.is_cuda_available():
        return f"cuda:{local_index % wp.get_cuda_device_count()}"
    return _warp.resolve_device(name)


def rank_threads(threads: int | None, ranks_on_host: int) -> int | None:
    """A CPU rank's step threads: as asked ($GBE_THREADS or `threads`), else its share of the
    cores this process may use, so that R ranks on a host do not start R × cores threads."""
    import os

    from .sweep import cpu_threads

    if threads is not None or os.environ.get("GBE_THREADS", "").strip():
        return threads
    return max(1, cpu_threads() // ranks_on_host)


class _Setup:
    """One rank's share of a distributed solve, planned and allocated (errors raised here are
    agreed on by every rank before any step)."""

    def __init__(self, problem: Problem, ranks: Ranks, device: str, keep: str, memory_budget, plan, threads,
                 convergence: Convergence | None = None, gather: str = "auto", overlap: bool = True):
        if convergence is not None:
            check_convergent(problem)
            keep = "final"  # the fixed point holds one V
        self.problem, self.ranks, self.convergence = problem, ranks, convergence
        local_index, on_host = host_share(ranks)
        self.device = rank_device(device, local_index)
        threads = rank_threads(threads, on_host)
        chosen = plan is None
        plan = plan_step(problem, self.device) if chosen else check_plan(problem, plan)
        # The one-process plan, unsplit, its block passes as the tree (what a slab runs: for_slab).
        self.plan = dataclasses.replace(plan, input_blocks=1, block_size=0, pass_levels=False)
        if convergence is not None:  # as a one-process fixed point plans it
            self.plan = dataclasses.replace(self.plan, graph=False)
        self.slabs = slab_layers(problem.grid.points[0], ranks.size)
        begin, end = self.slabs[ranks.rank]
        reach_kernel = ranks.root_first(lambda: _reach_kernel(problem, self.plan, self.device), "halo kernel")
        by_step = layer_reach(problem, self.device, self.plan, window_of(problem.grid, begin, end, 0, 0), reach_kernel)
        self.reach = tuple(max(r[side] for r in by_step) for side in (0, 1))
        # Every rank's reach at every step (one entry when f does not vary with t): a window is as
        # wide as its widest step; each step's exchange sends only what the next step reads.
        self.reaches = ranks.allgather(by_step, "halo width")
        self.windows = [window_of(problem.grid, b, e, *(max(r[side] for r in steps) for side in (0, 1)))
                        for (b, e), steps in zip(self.slabs, self.reaches)]
        self.window = self.windows[ranks.rank]
        self.transfers = transfers(problem.grid, self.slabs, self.windows)
        self._step_transfers: dict = {}
        if not isinstance(overlap, bool):
            raise ProblemError("overlap", f"must be True or False, got {overlap!r}")
        self.overlap = overlap
        # A CUDA-aware MPI sends the halo straight between device arrays; else through host buffers.
        self.direct = ranks.cuda_aware and wp.get_device(self.device).is_cuda
        self.boundary, self.interior = _boundary_and_interior(self.window, self.transfers, ranks.rank)
        free = available_bytes(self.device)
        if chosen and self.plan.interpolation is Interpolation.PASSES:
            # An optimisation whose arrays must fit every rank's window: all ranks plan alike.
            fits = ranks.allgather(passes_bytes(problem, self.plan, self.window.nodes) <= free // 4, "block passes")
            if not all(fits):
                self.plan = dataclasses.replace(plan_step(problem, self.device, passes_ok=False), input_blocks=1,
                                                block_size=0, graph=self.plan.graph)
        if self.plan.obstacles is ObstacleTest.MASK and _mask_bytes(problem, self.window) > free // 4:
            if chosen:  # the mask is an optimisation: without it the results are the same
                self.plan = dataclasses.replace(plan_step(problem, self.device, mask_fits=False,
                                                          passes_ok=self.plan.interpolation is Interpolation.PASSES),
                                                input_blocks=1, block_size=0, pass_levels=False)
        self.memory, self.gathered = _plan_memory(problem, self.window, self.plan, keep, memory_budget, free,
                                                  self.device, ranks, gather)
        self.sweep = None

        def build() -> Sweep:
            funcs = None
            if convergence is not None:
                from .kernels.convergence import build_change_kernel, build_raise_cap_kernel, build_unreachable_kernel

                funcs = converging_funcs(problem, self.plan)
                for kernel in (build_change_kernel(), build_raise_cap_kernel(), build_unreachable_kernel()):
                    wp.load_module(kernel.module, device=self.device)  # iterate_to_fixed_point's
            return Sweep(problem, self.device, self.plan.for_slab(), self.memory, funcs, threads=threads,
                         window=self.window)

        self.sweep = ranks.root_first(build, "compiled kernels")
        if convergence is None:
            self._allocate()

    def _allocate(self) -> None:
        """The window's V slices and policy slices for the kept history (a refusal is agreed on)."""
        from .kernels.step import policy_dtype

        T, W, memory = self.problem.horizon, self.window.nodes, self.memory
        try:
            self.values = wp.empty(((T + 1) if memory.keep_values else 2) * W, dtype=wp.float32, device=self.device)
            self.policy = wp.empty((T if memory.keep_policy else 1) * W, dtype=policy_dtype(self.plan.policy),
                                   device=self.device)
        except RuntimeError as exc:
            raise allocation_error(exc, memory, self.device) from None

    def run(self, progress, checkpoint, every: int, resume: bool) -> Solution | None:
        """The T steps on this rank's slab, each followed by the halo exchange; then the gather."""
        from . import checkpoint as checkpoints

        problem, ranks, window, memory, sweep = self.problem, self.ranks, self.window, self.memory, self.sweep
        T, W, values, policy = problem.horizon, window.nodes, self.values, self.policy
        started = time.perf_counter() - sweep.compile_s
        slice_of = (lambda t: values[t * W:(t + 1) * W]) if memory.keep_values else \
            (lambda t: values[(t % 2) * W:(t % 2 + 1) * W])
        policy_of = (lambda t: policy[t * W:(t + 1) * W]) if memory.keep_policy else (lambda t: policy)
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ProblemError("every", f"must be a whole number of steps >= 1, got {every!r}")
        saves = _Checkpoints(checkpoint, ranks, checkpoints.fingerprint(problem, self.plan, memory) +
                             f"/{self.slabs}") if checkpoint is not None else None
        start = T
        wp.synchronize_device(self.device)
        prepared = time.perf_counter()
        sweep.prepare()
        if resume:
            if saves is None:
                raise ProblemError("resume", "needs a checkpoint folder")
            error = None
            try:
                start = saves.restore(self, slice_of, policy_of, T)
            except GbeError as exc:
                error = exc
            ranks.agree(error)
            if start > 0:  # the next step reads V(·, start) on its window
                self.exchange(slice_of(start), start - 1)
        else:
            sweep.terminal(slice_of(T), T)  # on the whole window: V(·, T) needs no exchange
        exchange_s, since_saved = 0.0, 0
        # The block passes step the owned nodes in one tree of launches (block_passes.py): no overlap.
        overlap = self.overlap and bool(self.interior) and self.plan.interpolation is not Interpolation.PASSES
        for t in range(start - 1, -1, -1):
            step = (slice_of(t + 1), slice_of(t), policy_of(t))
            if t == 0:  # no later step reads V(·, 0): no exchange
                sweep.step(t, *step)
            elif overlap:  # the layers others read, their exchange posted, the rest meanwhile
                for nodes in self.boundary:
                    sweep.step(t, *step, nodes=nodes)
                began = time.perf_counter()
                finish = self.start_exchange(slice_of(t), t - 1)
                exchange_s += time.perf_counter() - began
                for nodes in self.interior:
                    sweep.step(t, *step, nodes=nodes)
                began = time.perf_counter()
                finish()
                exchange_s += time.perf_counter() - began
            else:
                sweep.step(t, *step)
                began = time.perf_counter()
                self.exchange(slice_of(t), t - 1)
                exchange_s += time.perf_counter() - began
            since_saved += 1
            if saves is not None and since_saved >= every and t > 0:
                since_saved = 0
                error = None
                try:
                    saves.save(self, t, slice_of, policy_of, T)
                except (OSError, GbeError) as exc:  # a full disk on one rank ends every rank
                    error = ProblemError("checkpoint", f"{saves.paths[0].parent}: cannot be written ({exc})")
                ranks.agree(error)
            if progress is not None and ranks.rank == 0:
                progress(1)
        wp.synchronize_device(self.device)
        finished = time.perf_counter()
        if saves is not None:
            saves.remove()
        timings = {"compile_s": sweep.compile_s, "prepare_s": prepared - started - sweep.compile_s,
                   "sweep_s": finished - prepared, "step_s": (finished - prepared) / max(T, 1),
                   "exchange_s": exchange_s, "threads": sweep.threads, "ranks": ranks.size,
                   "halo_layers": list(self.reach), "halo_bytes_per_step": self.halo_bytes()}
        return self.gather(values, policy, timings)

    def converge(self, progress) -> Solution | None:
        """V's fixed point over the ranks: each step's halo exchanged, the changes summed over them."""
        ranks = self.ranks
        started = time.perf_counter() - self.sweep.compile_s
        exchange_s = [0.0]

        def exchange(value):
            began = time.perf_counter()
            self.exchange(value)
            exchange_s[0] += time.perf_counter() - began

        def reduce(changed: int, largest: float) -> tuple[int, float]:
            counts = ranks.allgather((changed, largest), "change count")
            return sum(c for c, _ in counts), max(b for _, b in counts)

        value, policy, timings, converged = iterate_to_fixed_point(
            self.problem, self.device, self.convergence, self.memory, self.sweep, started,
            progress if ranks.rank == 0 else None, exchange, reduce)
        timings.update(exchange_s=exchange_s[0], ranks=ranks.size, halo_layers=list(self.reach),
                       halo_bytes_per_step=self.halo_bytes())
        return self.gather(value, policy, timings, converged)

    def halo_bytes(self) -> int:
        """The V bytes this rank receives after each step."""
        return sum(4 * m.layers * self.window.layer_nodes for m in self.transfers if m.dest == self.ranks.rank)

    def exchange(self, value, reader: int | None = None) -> None:
        """Fill the window's halo of `value` (V at one t) from the ranks that own it — the layers
        the step at t = `reader` reads (None: the whole halo): on the CPU straight from and into
        the arrays; from a GPU device to device when MPI is CUDA-aware, else through host buffers."""
        self.start_exchange(value, reader)()

    def moves_for(self, reader: int | None) -> list:
        """The transfers the step at t = `reader` needs (None, or f time-invariant: all of them)."""
        if reader is None or all(len(steps) == 1 for steps in self.reaches):
            return self.transfers
        key = tuple(steps[reader] for steps in self.reaches)
        if key not in self._step_transfers:
            self._step_transfers[key] = step_transfers(self.problem.grid, self.slabs, self.windows, self.transfers,
                                                       list(key))
        return self._step_transfers[key]

    def start_exchange(self, value, reader: int | None = None):
        """`exchange` posted (the layers to send read now), finished by calling what it returns."""
        mine, S = self.ranks.rank, self.window.layer_nodes
        sends, receives, staged = [], [], []
        moves = self.moves_for(reader)
        if self.direct:  # device memory to device memory, once the layers sent are written
            wp.synchronize_device(self.device)
            for move in moves:
                if move.source == mine:
                    sends.append((move.dest, value[move.source_layer * S:(move.source_layer + move.layers) * S]))
                elif move.dest == mine:
                    receives.append((move.source, value[move.dest_layer * S:(move.dest_layer + move.layers) * S]))
            return self.ranks.start_exchange(sends, receives, "halo")
        for move in moves:
            if move.source == mine:
                sends.append((move.dest, _read(value, move.source_layer * S, move.layers * S)))
            elif move.dest == mine:
                buffer = _receive_buffer(value, move.dest_layer * S, move.layers * S)
                receives.append((move.source, buffer))
                staged.append((move, buffer))
        wait = self.ranks.start_exchange(sends, receives, "halo")

        def finish() -> None:
            wait()
            for move, buffer in staged:
                _write(value, move.dest_layer * S, buffer)

        return finish

    def gather(self, values, policy, timings: dict, converged: dict | None = None) -> Solution | SlabSolution | None:
        """The result: the owned nodes of every kept slice gathered on the root into a Solution
        (of a fixed point, `converged`: its problem's horizon the steps taken, as in one
        process), or left on every rank as its SlabSolution."""
        problem, ranks, memory, window = self.problem, self.ranks, self.memory, self.window
        T, N, W = problem.horizon, problem.grid.size, window.nodes
        timings = self._job_timings(timings, converged)
        if converged is not None:
            problem = problem.replace(horizon=max(converged["steps"], 1))
        if not self.gathered:
            return SlabSolution(problem, self.device, self.plan, memory, window, self.slabs, ranks, values, policy,
                                DeviceArgs(problem, self.device, self.plan.for_slab(), window), timings, converged)
        first, count = window.owned_nodes
        value_slices = (T + 1) if memory.keep_values else 1
        policy_slices = T if memory.keep_policy else 1
        # V(·, 0) is slice 0 of the pair when only the last V is kept
        mine_v = values.numpy().reshape(-1, W)[:value_slices, first:first + count]
        mine_p = policy.numpy().reshape(policy_slices, W)[:, first:first + count]
        if ranks.rank != 0:
            ranks.exchange([(0, np.ascontiguousarray(mine_v)), (0, np.ascontiguousarray(mine_p))], [], "result")
            return None
        all_v = np.empty((value_slices, N), dtype=np.float32)
        all_p = np.empty((policy_slices, N), dtype=mine_p.dtype)
        S = window.layer_nodes
        receives = []
        for r in range(1, ranks.size):
            begin, end = self.slabs[r]
            receives.append((r, np.empty((value_slices, (end - begin) * S), dtype=np.float32)))
            receives.append((r, np.empty((policy_slices, (end - begin) * S), dtype=mine_p.dtype)))
        ranks.exchange([], receives, "result")
        pieces = [(mine_v, mine_p)] + [(receives[2 * i][1], receives[2 * i + 1][1]) for i in range(ranks.size - 1)]
        for (begin, end), (v, p) in zip(self.slabs, pieces):
            all_v[:, begin * S:end * S] = v
            all_p[:, begin * S:end * S] = p
        device = self.device if all_v.nbytes + all_p.nbytes <= available_bytes(self.device) // 2 else "cpu"
        from .kernels.step import policy_dtype

        dtype = policy_dtype(self.plan.policy)
        return Solution(problem, device, self.plan, memory, wp.array(all_v.ravel(), dtype=wp.float32, device=device),
                        wp.array(all_p.ravel(), dtype=dtype, device=device), DeviceArgs(problem, device, self.plan),
                        timings, converged=converged)

    def _job_timings(self, timings: dict, converged: dict | None) -> dict:
        """This rank's timings with the job's figures: the slowest rank's compile, sweep and
        exchange, the widest halo, every rank's halo bytes."""
        reports = self.ranks.allgather({k: timings[k] for k in ("compile_s", "sweep_s", "exchange_s", "halo_layers",
                                                                "halo_bytes_per_step")}, "timings")
        timings = dict(timings)
        timings.update(compile_s=max(r["compile_s"] for r in reports), sweep_s=max(r["sweep_s"] for r in reports),
                       exchange_s=max(r["exchange_s"] for r in reports),
                       halo_layers=[max(r["halo_layers"][side] for r in reports) for side in (0, 1)],
                       halo_bytes_per_step=[r["halo_bytes_per_step"] for r in reports])
        steps = self.problem.horizon if converged is None else max(converged["steps_checked"], 1)
        timings["step_s"] = timings["sweep_s"] / steps
        return timings


def _reach_kernel(problem: Problem, plan: StepPlan, device: str):
    """kernels/halo.py's kernel for this problem, compiled for `device`."""
    from .kernels.halo import build_layer_reach_kernel

    kernel = build_layer_reach_kernel(problem.state_dim, problem.input_dim, problem.dynamics.func,
                                      bool(plan.disturbed_dynamics), plan.disturbance_dim)
    wp.load_module(kernel.module, device=device)
    return kernel


def layer_reach(problem: Problem, device: str, plan: StepPlan, window: Window, kernel=None) -> list[tuple[int, int]]:
    """(behind, ahead) of each step (one entry when f does not vary with t): how many axis-0
    layers the step at t, at the nodes of `window`, reads beyond each side of a node's own layer
    (f evaluated at every node, input and disturbance), plus one layer of margin each side."""
    dynamics = problem.dynamics
    kernel = _reach_kernel(problem, plan, device) if kernel is None else kernel
    args = DeviceArgs(problem, device, dataclasses.replace(plan, slab=True), window)
    first, count = window.owned_nodes
    out = []
    for t in ([0] if dynamics.time_invariant else range(max(problem.horizon, 1))):
        reach = wp.zeros(2, dtype=wp.int32, device=device)
        wp.launch(kernel, dim=count, inputs=[args.inputs, t, args.scene, reach, first], device=device)
        behind, ahead = (int(v) for v in reach.numpy())
        out.append((behind + 1, ahead + 1))  # a margin of one layer each side, as the issue's ⌈max |Δx_0| / h⌉ + 1
    return out


def _boundary_and_interior(window: Window, moves: list, rank: int) -> tuple[list, list]:
    """The owned nodes other ranks read (the sources of this rank's transfers), and the rest, as
    (first, count) runs of window nodes: what an overlapped step computes before and after
    posting the exchange."""
    S, begin, end = window.layer_nodes, window.owned_start, window.owned_start + window.owned
    sent = [False] * window.layers
    for move in moves:
        if move.source == rank:
            for layer in range(move.source_layer, move.source_layer + move.layers):
                sent[layer] = True
    runs: dict[bool, list] = {True: [], False: []}
    layer = begin
    while layer < end:
        stop = layer
        while stop < end and sent[stop] == sent[layer]:
            stop += 1
        runs[sent[layer]].append((layer * S, (stop - layer) * S))
        layer = stop
    return runs[True], runs[False]


def _mask_bytes(problem: Problem, window: Window) -> int:
    return (4 * mask_words(problem) + 1) * window.nodes


def _rank_bytes(problem: Problem, window: Window, plan: StepPlan, keep: str) -> int:
    """What one rank's window takes for `keep`: its V slices, policy slices, mask, tables, shapes."""
    W, T = window.nodes, problem.horizon
    pb = policy_bytes_per_entry(problem.input_count)
    whole = base_bytes(problem) - problem.grid.size * (8 + pb)  # inputs, shapes, meshes, rollouts
    values = (T + 1 if keep == "values" else 2) * W * 4
    policy = (T if keep == "policy" else 1) * W * pb
    mask = _mask_bytes(problem, window) if plan.obstacles is ObstacleTest.MASK else W if plan.node_flags else 0
    return whole + values + policy + mask + tables_bytes(problem, plan) + passes_bytes(problem, plan, W)


def _result_bytes(problem: Problem, keep: str) -> int:
    """The gathered result on the root: V and the policy of every kept t, over the whole grid."""
    N, T = problem.grid.size, problem.horizon
    pb = policy_bytes_per_entry(problem.input_count)
    return (T + 1 if keep == "values" else 1) * N * 4 + (T if keep == "policy" else 1) * N * pb


def _plan_memory(problem: Problem, window: Window, plan: StepPlan, keep: str, budget, free: int, device: str,
                 ranks: Ranks, gather: str = "auto") -> tuple[MemoryPlan, bool]:
    """The keep every rank can afford (for 'auto': the most any rank's budget allows, values then
    policy then final) and whether the result is gathered on the root (`gather`: for 'root' the
    root must hold the kept history; for 'auto' it is gathered when the root can hold it and
    Warp can index it, else left on the slabs); refused per rank with its figure."""
    if keep not in ("auto", *_KEEPS):
        raise ProblemError("keep", f"must be 'auto', 'values', 'policy' or 'final', got {keep!r}")
    budget = free // 2 if budget is None else int(budget)
    T, N, W = problem.horizon, problem.grid.size, window.nodes
    indexable = {"values": (T + 1) * W <= MAX_INDEX, "policy": T * W <= MAX_INDEX, "final": 2 * W <= MAX_INDEX}
    host = available_bytes("cpu")

    def need(k: str) -> int:
        return _rank_bytes(problem, window, plan, k)

    def root_holds(k: str) -> bool:
        """The root can gather keep k's result: in its memory, and within Warp's array index."""
        slices = {"values": (T + 1, 1), "policy": (1, T), "final": (1, 1)}[k]
        return max(slices) * N <= MAX_INDEX and _result_bytes(problem, k) <= max(host, free) // 2

    def root_refusal(k: str) -> ProblemError:
        return ProblemError("gather", f"rank 0 cannot hold the gathered result ({_result_bytes(problem, k):,} bytes, "
                                      f"{N:,} nodes); leave it on the slabs (gather='slabs')")

    def fits(k: str, rooted: bool = True) -> bool:
        extra = need(k) - need("final")
        root_ok = not rooted or gather != "root" or ranks.rank != 0 or root_holds(k)
        return indexable[k] and need(k) <= free and extra <= budget and root_ok

    mine = next((k for k in _KEEPS if fits(k)), None) if keep == "auto" else keep
    error = None
    if not indexable["final"]:
        error = ProblemError("states.points", f"rank {ranks.rank}'s window of {W:,} nodes exceeds {MAX_INDEX:,} "
                                              "indices for its two V slices; use more ranks")
    elif mine is None and fits("final", rooted=False):
        error = root_refusal("final")
    elif mine is None:
        error = MemoryBudgetError(need("final"), free, f"{device} (rank {ranks.rank})")
    elif keep != "auto" and not indexable[keep]:
        error = ProblemError("keep", f"a {keep} history of {T} steps × {W:,} nodes of rank {ranks.rank}'s window "
                                     f"exceeds {MAX_INDEX:,} entries; use keep='final' (or 'auto')")
    elif need(mine) > free:
        error = MemoryBudgetError(need(mine), free, f"{device} (rank {ranks.rank})", f"keep={mine}")
    elif gather == "root" and ranks.rank == 0 and not root_holds(mine):
        error = root_refusal(mine)
    ranks.agree(error)
    choices = ranks.allgather(mine, "memory plan")
    if keep == "auto":
        mine = max(choices, key=_KEEPS.index)  # the least any rank can keep
    gathered = gather == "root" or (gather == "auto" and ranks.allgather(
        root_holds(mine) if ranks.rank == 0 else None, "gather plan")[0])
    return MemoryPlan(mine == "values", mine == "policy", need(mine), _result_bytes(problem, mine)), gathered


def _read(array, start: int, count: int) -> np.ndarray:
    """`count` entries of a Warp array from `start` as host memory: a view on the CPU, a copy from a GPU."""
    return array[start:start + count].numpy()


def _receive_buffer(array, start: int, count: int) -> np.ndarray:
    """Where a message for `array[start:start + count]` lands: that memory itself on the CPU."""
    if array.device.is_cpu:
        return array[start:start + count].numpy()
    return np.empty(count, dtype=np.float32)


def _write(array, start: int, data: np.ndarray) -> None:
    """Put `data` into `array` from `start` (nothing to do on the CPU when it landed there)."""
    target = array[start:start + data.size]
    if array.device.is_cpu:
        host = target.numpy()
        if not np.shares_memory(host, data):
            host[:] = data
    else:
        target.assign(wp.array(data, dtype=array.dtype, device=array.device))


class _Checkpoints:
    """Each rank's owned V (and kept history) in two alternating files, so that a job killed while
    ranks were saving resumes from the last step every rank saved."""

    def __init__(self, folder, ranks: Ranks, digest: str):
        from .checkpoint import path_in

        self.ranks, self.digest = ranks, digest
        base = path_in(folder)
        self.paths = [base.with_name(f"gbe-checkpoint.rank{ranks.rank}of{ranks.size}.{k}.npz") for k in (0, 1)]
        self.count = 0

    def save(self, setup: _Setup, low: int, slice_of, policy_of, T: int) -> None:
        from .checkpoint import save

        first, count = setup.window.owned_nodes
        values = np.stack([slice_of(t).numpy()[first:first + count]
                           for t in (range(low, T + 1) if setup.memory.keep_values else [low])])
        policy = np.stack([policy_of(t).numpy()[first:first + count] for t in range(low, T)]) \
            if setup.memory.keep_policy else None
        save(None, self.digest, low, values, policy, path=self.paths[self.count % 2])
        self.count += 1

    def _read(self, path, budget: int):
        """This solve's checkpoint in `path`, or None (absent, unreadable, another solve's)."""
        from .checkpoint import read

        if not path.is_file():
            return None
        try:
            arrays = read(path, budget)
        except GbeError:
            return None
        if str(arrays.get("fingerprint")) != self.digest or "t" not in arrays or "values" not in arrays:
            return None
        return arrays

    def restore(self, setup: _Setup, slice_of, policy_of, T: int) -> int:
        """The lowest t every rank saved, loaded into the slab's own nodes (the caller exchanges
        the halo once every rank has loaded)."""
        from .checkpoint import check_policy

        budget = 4 * setup.memory.device_bytes + (1 << 26)
        found = [self._read(p, budget) for p in self.paths]
        mine = sorted({int(a["t"]) for a in found if a is not None})
        every = self.ranks.allgather(mine, "checkpoint steps")
        common = set(every[0]).intersection(*map(set, every[1:]))
        if not common:
            raise ProblemError("checkpoint", f"{self.paths[0].parent}: no step that every one of the "
                                             f"{self.ranks.size} ranks saved for this solve; solve without --resume")
        low = min(common)
        arrays = next(a for a in found if a is not None and int(a["t"]) == low)
        first, count = setup.window.owned_nodes
        kept = range(low, T + 1) if setup.memory.keep_values else [low]
        if arrays["values"].shape != (len(kept), count):
            raise ProblemError("checkpoint", f"{self.paths[0]}: its arrays do not fit this solve")
        if np.isnan(arrays["values"]).any():
            raise ProblemError("checkpoint", f"{self.paths[0]}: values holds NaN; not a value function a solve wrote")
        for row, t in zip(arrays["values"], kept):
            _write(slice_of(t), first, row.astype(np.float32))
        if setup.memory.keep_policy:
            policy = arrays.get("policy")
            if policy is None or policy.shape != (T - low, count):
                raise ProblemError("checkpoint", f"{self.paths[0]}: its arrays do not fit this solve")
            check_policy(policy, setup.plan, setup.problem.input_count, self.paths[0])
            for row, t in zip(policy, range(low, T)):
                _write(policy_of(t), first, row)
        # The next save goes to the other file: the one restored from stays until it is written.
        self.count = 1 + next(k for k, a in enumerate(found) if a is not None and int(a["t"]) == low)
        return low

    def remove(self) -> None:
        for path in self.paths:
            path.unlink(missing_ok=True)
        self.ranks.allgather(None, "checkpoint removal")
