"""`solve`: the backward sweep of the GBE, one step plan and one fused kernel launch per time step.

Chooses the `StepPlan` (plan.py; its memory-dependent choices: fitting.py) and the memory plan
(memory.py) before allocating anything, packs the problem for the device once (args.py),
launches the terminal kernel then T step kernels; on CUDA the T launches are captured in CUDA
graphs and replayed."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import warp as wp

from . import _warp
from .errors import ProblemError
from .fitting import bare, fitted_plan, mask_bytes, scratch_bytes
from .kernels.plan import StepPlan
from .kernels.status import MAX_INDEX
from .memory import available_bytes, plan_memory
from .plan import check_plan
from .problem import Problem
from .slab_solution import SlabSolution
from .solution import Solution
from .sweep import Sweep, allocation_error


def solve(
    problem: Problem,
    device: str = "auto",
    keep: str = "auto",
    memory_budget: int | None = None,
    progress: Callable[[int], None] | None = None,
    plan: StepPlan | None = None,
    checkpoint=None,
    every: int = 10,
    resume: bool = False,
    until_converged: bool | None = None,
    tol: float | None = None,
    max_steps: int | None = None,
    threads: int | None = None,
    comm=None,
    gather: str = "auto",
    overlap: bool = True,
) -> Solution | SlabSolution | None:
    """Solve the GBE backwards from t = T to 0 on `device`: 'auto' (the first GPU if there is one,
    else the CPU; `solution.device` says which), 'cpu', 'cuda' or 'cuda:N'.

    keep: 'auto' keeps V for every t when it fits `memory_budget` bytes (default half the free
    device memory), else the policy as compact input indices, else only V(·,0); 'values',
    'policy' and 'final' force a choice. `progress(k)` is called as k more steps finish.
    `plan`: the step's strategies (default: `plan_step(problem, device)`, the fastest exact
    ones; pass another `plan_step(...)` for an ablation). `checkpoint` (a folder): V(·, t) (and the
    kept history) is written there atomically every `every` steps; `resume` continues from it,
    with a result bit-identical to an uninterrupted solve (gbe_warp/checkpoint.py).
    `until_converged` (default: whether the problem has `convergence`): iterate to V's fixed point
    instead of T steps, until no node changes (min_time) or ‖ΔV‖∞ <= `tol`, within `max_steps`
    (convergence.py). `threads`: how many threads a CPU step is split over (default
    $GBE_THREADS, else every core this process may use; results are bit-identical).
    `comm` (an mpi4py communicator of several ranks): solve over its ranks, one slab of the grid
    each (distributed.py; bit-identical to one process); the root rank gets the Solution, the
    others None — or, when the result is too large for the root (or `gather='slabs'`), every
    rank gets its SlabSolution (collective rollouts, one result part file per rank); `overlap`:
    exchange each step's halo while the slab's interior is stepped (default)."""
    _check_arguments(memory_budget, progress, resume, until_converged)
    if gather not in ("auto", "root", "slabs"):
        raise ProblemError("gather", f"must be 'auto', 'root' or 'slabs', got {gather!r}")
    if not isinstance(overlap, bool):
        raise ProblemError("overlap", f"must be True or False, got {overlap!r}")
    if comm is not None and _ranks(comm) > 1:
        from .convergence import convergence_of
        from .distributed import solve_distributed

        converging = problem.convergence is not None if until_converged is None else until_converged
        if not converging and (tol is not None or max_steps is not None):
            raise ProblemError("tol" if tol is not None else "max_steps", "only with until_converged=True")
        return solve_distributed(problem, comm, device, keep, memory_budget, progress, plan, checkpoint, every,
                                 resume, threads, convergence=convergence_of(problem, tol, max_steps)
                                 if converging else None, gather=gather, overlap=overlap)
    device = _warp.resolve_device(device)
    if until_converged is None:
        until_converged = problem.convergence is not None
    if until_converged:
        from .convergence import convergence_of, solve_until_converged

        if checkpoint is not None or resume:
            raise ProblemError("checkpoint", "a converging solve keeps no checkpoints (it holds one V)")
        return solve_until_converged(problem, device, convergence_of(problem, tol, max_steps), memory_budget, plan,
                                     progress, threads)
    if tol is not None or max_steps is not None:
        raise ProblemError("tol" if tol is not None else "max_steps", "only with until_converged=True")
    n_nodes = problem.grid.size
    if n_nodes > MAX_INDEX:
        raise ProblemError("states.points", f"the grid has {n_nodes} nodes; at most {MAX_INDEX} are supported")
    free_bytes = available_bytes(device)
    if plan is None:
        plan, memory = fitted_plan(problem, device, free_bytes, lambda p: plan_memory(
            problem, free_bytes, keep, memory_budget, device, scratch_bytes(problem, bare(p))))
    else:
        plan = check_plan(problem, plan)
        memory = plan_memory(problem, free_bytes, keep, memory_budget, device,
                             scratch_bytes(problem, plan) + mask_bytes(problem, plan))
    started = time.perf_counter()
    sweep = Sweep(problem, device, plan, memory, threads=threads, companions=_rollout_kernels(problem, plan, memory))
    try:
        return _sweep(problem, device, plan, memory, sweep, started, progress, checkpoint, every, resume)
    finally:
        sweep.close()


def _check_arguments(memory_budget, progress, resume, until_converged) -> None:
    """solve()'s arguments that no later check reads the same way: one line each, never a
    TypeError from deep inside (a budget of '8GB', a progress that is not a function)."""
    import numbers

    if memory_budget is not None and (isinstance(memory_budget, bool) or not isinstance(memory_budget, numbers.Integral)
                                      or memory_budget < 1):
        raise ProblemError("memory_budget", f"must be a whole number of bytes >= 1 (e.g. 8 << 30), got {memory_budget!r}")
    if progress is not None and not callable(progress):
        raise ProblemError("progress", f"must be a function of the steps finished, got {type(progress).__name__}")
    if not isinstance(resume, bool):
        raise ProblemError("resume", f"must be True or False, got {resume!r}")
    if until_converged is not None and not isinstance(until_converged, bool):
        raise ProblemError("until_converged", f"must be True, False or None, got {until_converged!r}")


def _rollout_kernels(problem: Problem, plan: StepPlan, memory) -> tuple:
    """The rollout kernel of the problem's listed starts (the CLI rolls them out, and so does
    `Solution.rollout()` by default), compiled with the step's; none without starts, and none for
    a game that keeps only its policy (its rollouts need V: rollout.checked_rollouts refuses them)."""
    from .rollout import rollout_kernel

    if not problem.starts or not (memory.keep_values or memory.keep_policy):
        return ()
    if problem.disturbance is not None and not memory.keep_values:
        return ()
    return (rollout_kernel(problem, plan, "values" if memory.keep_values else "policy"),)


def _sweep(problem: Problem, device: str, plan: StepPlan, memory, sweep: Sweep, started: float, progress,
           checkpoint, every: int, resume: bool) -> Solution:
    """The T steps of `solve` on a built Sweep: allocate, (resume,) launch, checkpoint, time."""
    from .kernels.step import policy_dtype

    T, n_nodes = problem.horizon, problem.grid.size
    compiled = started + sweep.compile_s

    try:
        if memory.keep_values:
            values = wp.empty((T + 1) * n_nodes, dtype=wp.float32, device=device)
            value_slice = lambda t: values[t * n_nodes : (t + 1) * n_nodes]
        else:
            # Two separate slices (t even, t odd): one array of 2·N could pass Warp's int32 shape limit.
            pair = (wp.empty(n_nodes, dtype=wp.float32, device=device), wp.empty(n_nodes, dtype=wp.float32, device=device))
            values = pair[0]
            value_slice = lambda t: pair[t % 2]
        dtype = policy_dtype(plan.policy)
        if memory.keep_policy:
            policy = wp.empty(T * n_nodes, dtype=dtype, device=device)
            policy_slice = lambda t: policy[t * n_nodes : (t + 1) * n_nodes]
        else:
            policy = wp.empty(n_nodes, dtype=dtype, device=device)
            policy_slice = lambda t: policy
    except RuntimeError as exc:
        raise allocation_error(exc, memory, device) from None

    def launch_step(t: int):
        sweep.step(t, value_slice(t + 1), value_slice(t), policy_slice(t))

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
            checkpoints.check_policy(saved_policy, plan, problem.input_count, checkpoint)
            policy[start * n_nodes:].assign(wp.array(saved_policy, dtype=dtype, device=device))

    steps = list(range(start - 1, -1, -1))
    cuda = wp.get_device(device).is_cuda
    chunk = len(steps) if progress is None else (max(1, len(steps) // 20) if cuda else 1)
    if checkpoint is not None:
        chunk = min(max(1, chunk), every)
    since_saved = 0
    chunks = [steps[i : i + chunk] for i in range(0, len(steps), max(1, chunk))] or [[]]
    graphs = None
    if plan.graph and cuda and _capturable(device):
        graphs = []
        for steps_of_chunk in chunks:
            with wp.ScopedCapture(device=device) as capture:
                for t in steps_of_chunk:
                    launch_step(t)
            graphs.append(capture.graph)
    wp.synchronize_device(device)
    prepared = time.perf_counter()

    sweep.prepare()  # part of the sweep's time: the mask replaces every step's obstacle tests
    if start == T:
        sweep.terminal(value_slice(T), T)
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
        "threads": sweep.threads,
    }
    return Solution(problem, device, plan, memory, values, policy, sweep.args, timings)


def _capturable(device: str) -> bool:
    """A CUDA graph is captured on the device's current stream, and the legacy null stream cannot
    be. Warp's `array.numpy()` swaps the null stream in for its copy, and two threads doing so at
    once can leave it in place (docs/kernels.md, the plan's `graph`): the steps are then launched one
    by one, with the same results."""
    return bool(wp.get_device(device).stream.cuda_stream)


def _ranks(comm) -> int:
    """How many ranks `comm` has (checked to be a communicator)."""
    from .ranks import Ranks

    return Ranks(comm).size


