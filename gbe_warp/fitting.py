"""Which of a plan's optional arrays — the block passes' arrays, the axis tables, the feasibility
mask — fit beside what a solve keeps: the memory-dependent choices of the default plan, made the
same way for `solve` and for a converging solve. None of them changes what a solve computes."""

from __future__ import annotations

import dataclasses
from typing import Callable

from .args import mask_words
from .block_passes import passes_bytes
from .kernels.plan import ObstacleTest, StepPlan
from .kernels.status import MAX_INDEX
from .layer_lists import lists_bytes
from .memory import MemoryPlan, tables_bytes
from .plan import plan_step
from .problem import Problem


def scratch_bytes(problem: Problem, plan: StepPlan) -> int:
    """The split kernel's partial results — one (value, index) pair per (block, node) — and the
    plan's axis tables, layer lists and block passes."""
    return ((8 * problem.grid.size * plan.input_blocks if plan.split else 0) + tables_bytes(problem, plan)
            + lists_bytes(problem, plan) + passes_bytes(problem, plan))


def bare(plan: StepPlan) -> StepPlan:
    """The plan without its optional arrays (tables, block passes) for the memory plan's scratch."""
    return dataclasses.replace(plan, table_axes=(), pass_blocks=(), pass_inputs=())


def spare_bytes(free_bytes: int, own_bytes: int) -> int:
    """What the optional arrays may take: three quarters of what the solve's own arrays leave free
    (the rest: the allocator's slack, and what else runs on the device meanwhile). Half was too
    little for the 6-D at 32⁶ on an 80 GB card: its packed tree and mask, 39.7 GB beside 9.7 GB."""
    return (free_bytes - own_bytes) * 3 // 4


def free_bytes_for(own_bytes: int, spare: int) -> int:
    """The least free memory for which `spare_bytes` is at least `spare` (what tests ask for)."""
    return own_bytes + -(-4 * spare // 3)


def mask_bytes(problem: Problem, plan: StepPlan) -> int:
    """The mask's words and node bytes, or the node flags' bytes (`StepPlan.node_flags`)."""
    if plan.obstacles is ObstacleTest.MASK:
        return (4 * mask_words(problem) + 1) * problem.grid.size
    return problem.grid.size if plan.node_flags else 0


def mask_fits(problem: Problem, spare_bytes: int) -> bool:
    words = mask_words(problem)
    return (4 * words + 1) * problem.grid.size <= spare_bytes and words * problem.grid.size <= MAX_INDEX


def fitted_plan(problem: Problem, device: str, free_bytes: int, memory_for: Callable[[StepPlan], MemoryPlan],
                **choices) -> tuple[StepPlan, MemoryPlan]:
    """The default plan (`plan_step(problem, device, **choices)`) and its memory plan
    (`memory_for(plan)`, which counts the bare plan's scratch), its optional arrays taking together
    at most three quarters of what the memory plan leaves free (`spare_bytes`), in this order: the
    block passes (by levels, else as the packed tree, else the tree, else none), the axis tables,
    the mask — but the mask before a packed level (the mask saves the minimising pass Γ's tests;
    the packing, loads). The memory plan returned counts them."""
    plan = plan_step(problem, device, **choices)
    memory = memory_for(plan)
    spare = spare_bytes(free_bytes, memory.device_bytes)
    passes_ok = passes_bytes(problem, plan) <= spare
    if not passes_ok and plan.pass_levels:  # the tree's arrays: one slice a level (a packed one its values)
        plan = plan_step(problem, device, pass_levels=False, **choices)
        passes_ok = passes_bytes(problem, plan) <= spare
    if plan.pass_packed and (not passes_ok or (plan.obstacles is ObstacleTest.MASK and not mask_fits(
            problem, spare - passes_bytes(problem, plan) - tables_bytes(problem, plan)))):
        plan = plan_step(problem, device, pass_levels=False, pass_packed=False, **choices)
        passes_ok = passes_bytes(problem, plan) <= spare
    if not passes_ok:
        plan = plan_step(problem, device, passes_ok=False, **choices)
        memory = memory_for(plan)
        spare = spare_bytes(free_bytes, memory.device_bytes)
    spare -= passes_bytes(problem, plan)
    if plan.table_axes and tables_bytes(problem, plan) > spare:
        plan = plan_step(problem, device, tables=False, passes_ok=passes_ok, pass_levels=plan.pass_levels,
                         pass_packed=plan.pass_packed, **choices)
    spare -= tables_bytes(problem, plan)
    if plan.obstacles is ObstacleTest.MASK and not mask_fits(problem, spare):
        plan = plan_step(problem, device, tables=bool(plan.table_axes), mask_fits=False, passes_ok=passes_ok,
                         pass_levels=plan.pass_levels, pass_packed=plan.pass_packed, **choices)
    return plan, dataclasses.replace(memory, device_bytes=memory.device_bytes + tables_bytes(problem, plan)
                                     + mask_bytes(problem, plan) + passes_bytes(problem, plan))
