"""The engine's case: gbe_warp's own plan for the problem, warmed up, then the timed sweeps."""

from __future__ import annotations

import statistics
import time

import gbe_warp as gbe

from .records import enough, finish_timing

NAME = "engine"


def run_engine(record: dict, problem: gbe.Problem, device: str, repeats: int, budget_s: float | None):
    """Time `solve` with the engine's plan (the same plan for the warm-up and every run); fill
    `record`; return V(·, 0). The warm-up is a one-step solve: it compiles or loads the kernels."""
    import warp as wp

    wp.config.quiet = True  # no banner on stdout, which may be the JSON table
    plan = gbe.plan_step(problem, device)
    started = time.perf_counter()
    warm = gbe.solve(problem.with_horizon(1), device=device, keep="final", plan=plan)
    record["warmup_s"] = time.perf_counter() - started
    device = warm.device
    del warm
    record["device_name"] = wp.get_device(device).name
    record["versions"] = {"warp": wp.__version__}
    sweeps, walls, prepares = [], [], []
    solution = None
    timed = time.perf_counter()
    while not enough(time.perf_counter() - timed, walls, repeats, budget_s):
        solution = None
        started = time.perf_counter()
        solution = gbe.solve(problem, device=device, keep="final", plan=plan)
        walls.append(time.perf_counter() - started)
        sweeps.append(solution.timings["sweep_s"])
        prepares.append(solution.timings["prepare_s"])
    finish_timing(record, sweeps, walls)
    record["setup_s"] = float(statistics.median(prepares))
    peak = None
    if wp.get_device(device).is_cuda and wp.is_mempool_enabled(device):
        peak = int(wp.get_mempool_used_mem_high(device))
        record["peak_source"] = "warp mempool high-water"
    if not peak:
        peak = int(solution.memory.device_bytes)
        record["peak_source"] = "engine memory plan"
    record["peak_bytes"] = peak
    record["plan"] = solution.plan.as_dict()
    record["notes"] = solution.plan.describe()
    return solution.value(0)
