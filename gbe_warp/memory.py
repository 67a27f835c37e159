"""How much memory a solve needs, and how much the device has — checked before allocating."""

from __future__ import annotations

from dataclasses import dataclass

from .kernels.plan import Interpolation, StepPlan
from .kernels.status import MAX_INDEX
from .problem import Problem
from .shapes import SHAPES

VALUE_BYTES = 4


def policy_bytes_per_entry(input_count: int) -> int:
    """Compact input indices: one byte up to 254 inputs, two up to 65534 (the max is 'no input')."""
    from .kernels.plan import PolicyType

    return 1 if PolicyType.for_inputs(input_count) is PolicyType.UINT8 else 2


@dataclass(frozen=True)
class MemoryPlan:
    """What a solve keeps: `values` (V for every t), `policy` (indices for every t) or neither."""

    keep_values: bool
    keep_policy: bool
    device_bytes: int
    history_bytes: int


#: A mesh on the device: its vertices, faces, BVH nodes and winding-number data, per face (about).
MESH_BYTES_PER_FACE = 160


def base_bytes(problem: Problem) -> int:
    """Two value slices, one policy slice, inputs and shape tables: the least any solve needs."""
    n_nodes = problem.grid.size
    regions = (problem.obstacles, problem.target, problem.keep_in)
    width = max([kind.row_width(problem.state_dim) for kind in SHAPES]
                + [s.pack(problem.state_dim).size for r in regions for s in r.shapes if s.variable_width])
    shapes = sum(len(r.shapes) for r in regions)
    return (
        2 * n_nodes * VALUE_BYTES
        + n_nodes * policy_bytes_per_entry(problem.input_count)
        + problem.inputs.size * 4
        + shapes * width * 4
        + sum(MESH_BYTES_PER_FACE * len(s.faces) for r in regions for s in r.shapes if s.reads_meshes)
        + rollout_bytes(problem)
        + (1 << 20)
    )


def rollout_bytes(problem: Problem, starts: int | None = None) -> int:
    """The rollout's buffers for the problem's starts: states (T+1, n), input indices, lengths."""
    count = len(problem.starts) if starts is None else int(starts)
    return count * ((problem.horizon + 1) * problem.state_dim * 4 + max(problem.horizon, 1) * 4 + 8)


def host_copy_bytes(problem: Problem) -> int:
    """What reading the result back takes on the host: V(·, 0) as float32 and the rollouts in float64."""
    return problem.grid.size * VALUE_BYTES + 2 * rollout_bytes(problem)


def value_history_bytes(problem: Problem) -> int:
    return (problem.horizon + 1) * problem.grid.size * VALUE_BYTES


def policy_history_bytes(problem: Problem) -> int:
    return problem.horizon * problem.grid.size * policy_bytes_per_entry(problem.input_count)


def available_bytes(device: str) -> int:
    """Free memory of a Warp device (for 'cpu', the host's available RAM), after the device's
    memory pool has handed back what earlier solves freed."""
    import warp as wp

    dev = wp.get_device(device)
    if dev.is_cuda:
        if wp.is_mempool_enabled(dev):
            # Memory freed into the stream-ordered pool returns to the device at a synchronize (the
            # pool's release threshold), not before: without it a second solve in one process
            # counted its predecessor's arrays as in use (BENCHMARKS.md run 12: 119 GiB free of 139).
            wp.synchronize_device(dev)
        return int(dev.free_memory)
    available = host_available_bytes(None)
    return available if available is not None else int(getattr(dev, "total_memory", 0) or 8 << 30)


def host_available_bytes(fallback: int | None = 8 << 30) -> int | None:
    """The host's available RAM (Linux: MemAvailable), else `fallback`."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return fallback


def plan_memory(
    problem: Problem,
    available: int,
    keep: str = "auto",
    budget: int | None = None,
    device: str = "the device",
    scratch_bytes: int = 0,
) -> MemoryPlan:
    """Choose what to keep. keep='auto' keeps V for every t when it fits `budget` (default: half of
    what is available), else the policy, else only V(·,0); 'values' / 'policy' / 'final' force it."""
    from .errors import MemoryBudgetError, ProblemError

    base = base_bytes(problem) + int(scratch_bytes)
    if base > available:
        raise MemoryBudgetError(base, available, device)
    budget = available // 2 if budget is None else int(budget)
    # Keeping values replaces the two value slices by the (T+1)-slice history.
    values_extra = value_history_bytes(problem) - 2 * problem.grid.size * VALUE_BYTES
    policy_extra = policy_history_bytes(problem)
    values_indexable = (problem.horizon + 1) * problem.grid.size <= MAX_INDEX
    policy_indexable = problem.horizon * problem.grid.size <= MAX_INDEX
    if keep == "auto":
        if values_indexable and values_extra <= budget and base + values_extra <= available:
            keep = "values"
        elif policy_indexable and policy_extra <= budget and base + policy_extra <= available:
            keep = "policy"
        else:
            keep = "final"
    if (keep == "values" and not values_indexable) or (keep == "policy" and not policy_indexable):
        raise ProblemError("keep", f"a {keep} history of {problem.horizon} steps × {problem.grid.size:,} nodes "
                                   f"exceeds {MAX_INDEX:,} entries; use keep='final' (or 'auto')")
    if keep == "values":
        need = base + values_extra
        if need > available:
            raise MemoryBudgetError(need, available, device, "keep=values")
        return MemoryPlan(True, False, need, value_history_bytes(problem))
    if keep == "policy":
        need = base + policy_extra
        if need > available:
            raise MemoryBudgetError(need, available, device, "keep=policy")
        return MemoryPlan(False, True, need, policy_history_bytes(problem))
    if keep == "final":
        return MemoryPlan(False, False, base, 0)
    raise ProblemError("keep", f"must be 'auto', 'values', 'policy' or 'final', got {keep!r}")


def tables_bytes(problem: Problem, plan: StepPlan) -> int:
    """Axis tables (a vec4 cell and a coordinate per (axis, input, node index)) and input runs."""
    if not plan.table_axes:
        return 0
    points = max(problem.grid.points)
    runs = (24 * problem.input_count * points + 4 * points) if plan.interpolation is Interpolation.RUNS else 0
    return 20 * problem.state_dim * problem.input_count * points + runs
