"""The fixed point of the GBE (`horizon = "converge"`): the step applied to V until V stops
changing, with the same step plan and kernels as a finite horizon (sweep.py), launched at t = 0.

Only a time-invariant problem has one: static regions, dynamics that do not read t, and a
built-in objective. min_time iterates steps-to-target, φ = 0 in S else min(C, 1 + z), down from the
cap C = max_steps, to the exact fixed point (the step is monotone, so V only falls and stops in
finitely many steps; float32 rounding may leave it alternating between two vectors an ulp apart,
which also ends the iteration); then once more with the cap doubled (nodes at the cap start there):
a node whose value moves with the cap is not a step count but a blend with "never arrives",
and is reported unreachable (+inf).
Other objectives stop when ‖ΔV‖∞ ≤ tol; additive costs need a discount below 1 to converge.
The why, and what is measured: docs/semantics.md "Converged values"."""

from __future__ import annotations

import time
from typing import Callable

import warp as wp

from .errors import ProblemError
from .kernels.plan import StepPlan
from .memory import available_bytes, plan_memory
from .fitting import bare, fitted_plan, mask_bytes, scratch_bytes
from .plan import check_plan
from .problem import Convergence, Problem
from .solution import Solution
from .sweep import Sweep, allocation_error


def convergence_of(problem: Problem, tol: float | None, max_steps: int | None) -> Convergence:
    """The problem's convergence settings with `tol` / `max_steps` overriding them."""
    base = problem.convergence or Convergence()
    return Convergence(base.tol if tol is None else tol, base.max_steps if max_steps is None else max_steps)


def check_convergent(problem: Problem) -> None:
    """A one-line ProblemError where V(·, t) would depend on t, so no fixed point exists."""
    why = "give a whole number of steps instead"
    for key, region in (("obstacles", problem.obstacles), ("target", problem.target),
                        ("constraints", problem.keep_in)):
        if region.moving:
            raise ProblemError("horizon", f"cannot converge: the {key} move, so V depends on t; {why}")
    if not problem.dynamics.time_invariant:
        raise ProblemError("horizon", f"cannot converge: dynamics {problem.dynamics.name!r} depend on t; {why}")
    kind = problem.objective.kind
    if kind == "custom":
        raise ProblemError("horizon", f"cannot converge a custom objective (its maps may read t); {why}")
    if kind == "additive" and float(problem.objective.options.get("discount", 1.0)) >= 1.0:
        raise ProblemError("objective.discount", "an additive cost converges only with a discount below 1, "
                                                 "e.g. discount = 0.95")


def solve_until_converged(problem: Problem, device: str, convergence: Convergence, memory_budget: int | None = None,
                          plan: StepPlan | None = None, progress: Callable[[int], None] | None = None,
                          threads: int | None = None) -> Solution:
    """Iterate the step to V's fixed point (module docstring). The Solution holds that V and its
    policy, `converged` = {"steps", "largest_change", "changed", "tol", "max_steps"}, and a problem
    whose horizon is the steps taken (what its rollouts run)."""
    check_convergent(problem)
    nodes = problem.grid.size
    min_time = problem.objective.kind == "min_time"
    one_step, free = problem.with_horizon(1), available_bytes(device)
    # One V and its policy, the previous V for min_time and the change counters; the plan's
    # optional arrays (block passes, tables, mask) fitted as `solve` fits them.
    own = (4 * nodes if min_time else 0) + 8
    if plan is None:
        plan, memory = fitted_plan(problem, device, free, lambda p: plan_memory(
            one_step, free, "final", memory_budget, device, own + scratch_bytes(problem, bare(p))), graph=False)
    else:
        plan = check_plan(problem, plan)
        memory = plan_memory(one_step, free, "final", memory_budget, device,
                             own + scratch_bytes(problem, plan) + mask_bytes(problem, plan))
    funcs = converging_funcs(problem, plan)
    started = time.perf_counter()
    sweep = Sweep(problem, device, plan, memory, funcs, threads, companions=_companions(problem, plan))
    try:
        value, policy, timings, converged = iterate_to_fixed_point(problem, device, convergence, memory, sweep,
                                                                   started, progress)
    finally:
        sweep.close()
    solved = problem.replace(horizon=max(converged["steps"], 1))
    return Solution(solved, device, plan, memory, value, policy, sweep.args, timings, converged=converged)


def _companions(problem: Problem, plan: StepPlan) -> tuple:
    """The iteration's own kernels and the rollout kernel of the problem's listed starts, compiled
    with the step's."""
    from .kernels.convergence import build_change_kernel, build_raise_cap_kernel, build_unreachable_kernel
    from .rollout import rollout_kernel

    own = (build_change_kernel(),)
    if problem.objective.kind == "min_time":
        own += (build_raise_cap_kernel(), build_unreachable_kernel())
    return own + ((rollout_kernel(problem, plan, "values"),) if problem.starts else ())


def _keep_two_back(two_back: list, nodes: int, device: str) -> bool:
    """Room for V two steps back (the 2-cycle check): allocated once, outside the memory plan, so
    only into less than half of what the device has free; False where it does not fit (the
    iteration then runs on to max_steps)."""
    if not two_back:
        if 4 * nodes > available_bytes(device) // 2:
            return False
        try:
            two_back.append(wp.empty(nodes, dtype=wp.float32, device=device))
        except RuntimeError:
            return False
    return True


def converging_funcs(problem: Problem, plan: StepPlan):
    """The objective maps a converging solve steps with (min_time counts steps to go), or None."""
    from .kernels.objectives import objective_funcs

    if problem.objective.kind != "min_time":
        return None
    return objective_funcs("min_time_to_go", problem.state_dim, problem.input_dim, plan.disturbance_dim)


def iterate_to_fixed_point(problem: Problem, device: str, convergence: Convergence, memory, sweep: Sweep,
                           started: float, progress, exchange=None, reduce=None):
    """The fixed-point iteration of `solve_until_converged` on a built Sweep: (V, policy, timings,
    converged). On a slab of a distributed solve, `exchange(value)` fills V's halo after each
    step and `reduce(changed, largest)` gives the counts over every rank."""
    from .kernels.convergence import (
        build_change_kernel,
        build_raise_cap_kernel,
        build_unreachable_kernel,
    )
    from .kernels.step import policy_dtype

    nodes, (first, count_owned) = sweep.nodes, (sweep.first, sweep.count)
    min_time = problem.objective.kind == "min_time"
    cap = float(convergence.max_steps)
    compiled = started + sweep.compile_s
    if min_time:
        sweep.args.scene.objective_params = wp.array([cap], dtype=wp.float32, device=device)
    try:
        values = [wp.empty(nodes, dtype=wp.float32, device=device) for _ in range(2)]
        policy = wp.empty(nodes, dtype=policy_dtype(sweep.plan.policy), device=device)
        first_cap = wp.empty(nodes, dtype=wp.float32, device=device) if min_time else None
        changed = wp.zeros(1, dtype=wp.int32, device=device)
        largest = wp.zeros(1, dtype=wp.float32, device=device)
    except RuntimeError as exc:
        raise allocation_error(exc, memory, device) from None
    change_kernel = build_change_kernel()
    wp.load_module(change_kernel.module, device=device)
    prepared = time.perf_counter()

    sweep.prepare()
    sweep.terminal(values[0], int(cap))  # min_time: the cap everywhere; else φ_T

    owned = slice(first, first + count_owned)  # a slab's halo is another rank's to count
    two_back = []  # V two steps before, once a 2-cycle is suspected (allocated then)

    def differ(before, after) -> tuple[int, float]:
        """Nodes (over every rank) where `before` and `after` differ, and the largest difference."""
        changed.zero_()
        largest.zero_()
        wp.launch(change_kernel, dim=count_owned, inputs=[before[owned], after[owned], changed, largest], device=device)
        count, big = int(changed.numpy()[0]), float(largest.numpy()[0])
        return reduce(count, big) if reduce is not None else (count, big)

    def iterate(current: int, steps: int, exact: bool) -> tuple[int, int, float, int]:
        """Steps from values[current] until no node changes (`exact`) or ‖ΔV‖∞ <= tol; returns
        (the slice holding V, steps taken in all, the last largest change, nodes changed). An
        exact iteration also stops where float32 rounding makes V alternate between two vectors
        (the lerps a + f·(b − a) are not monotone in a bit for bit, so V need not settle: the point
        mass scene's 3,931 nodes flip by one ulp): the same changes three steps running, then V
        equal to itself two steps before, bit for bit."""
        count, big = nodes, float("inf")
        last, same, check_at = None, 0, -1
        while steps < convergence.max_steps:
            sweep.step(0, values[current], values[1 - current], policy)
            count, big = differ(values[current], values[1 - current])
            current, steps = 1 - current, steps + 1
            if exchange is not None:
                exchange(values[current])
            if progress is not None:
                progress(1)
            if count == 0 or (not exact and big <= convergence.tol):
                return current, steps, big, count
            same = same + 1 if (count, big) == last else 0
            last = (count, big)
            if exact and steps == check_at:
                if differ(two_back[0], values[current])[0] == 0:
                    return current, steps, big, count
                check_at = -1
            elif exact and same >= 2 and check_at < 0 and _keep_two_back(two_back, nodes, device):
                wp.copy(two_back[0], values[current])
                check_at = steps + 2
        raise ProblemError("convergence.max_steps",
                           f"V did not converge within {convergence.max_steps:,} steps ({count:,} nodes still "
                           f"changed, by up to {big:.3g}"
                           + ("" if exact else f"; tolerance {convergence.tol:g}") + "); raise max_steps"
                           + ("" if exact else " or the tolerance"))

    current, steps, big, count = iterate(0, 0, exact=min_time)
    total = steps
    if min_time:
        first_cap.assign(values[current])
        wp.copy(sweep.args.scene.objective_params, wp.array([2.0 * cap], dtype=wp.float32, device=device))
        wp.launch(build_raise_cap_kernel(), dim=nodes, inputs=[values[current], cap, 2.0 * cap], device=device)
        current, total, _, _ = iterate(current, steps, exact=True) if steps < convergence.max_steps else \
            (current, steps, 0.0, 0)
        wp.launch(build_unreachable_kernel(), dim=nodes, inputs=[first_cap, values[current], values[1 - current]],
                  device=device)
    wp.synchronize_device(device)
    finished = time.perf_counter()
    timings = {"compile_s": compiled - started, "prepare_s": prepared - compiled, "sweep_s": finished - prepared,
               "step_s": (finished - prepared) / max(total, 1), "threads": sweep.threads}
    converged = {"steps": steps, "steps_checked": total, "largest_change": big, "changed": count,
                 "tol": convergence.tol, "max_steps": convergence.max_steps}
    return values[current], policy, timings, converged

