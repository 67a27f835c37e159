#!/usr/bin/env python3
"""Where a CUDA step's time goes, kernel by kernel: Warp's CUDA activity timing (every kernel,
memset and copy of the sweep) over a solve with the default plan, CUDA graphs off.

    PYTHONPATH=/tmp/site:$PWD python3 tools/gpu_kernel_times.py --only double_integrator_6d --points 32

The default plan is the one `solve` fits (its first, untimed solve says which); the timed solve
re-runs it with `graph=False` (a replayed graph is one activity) at `--horizon` steps. One JSON
line per (workload, activity name): launches, total and mean milliseconds, nanoseconds a node and
launch, and its share of the summed activity; then the sweep's wall for comparison."""

import argparse
import dataclasses
import json
import sys
from collections import defaultdict
from pathlib import Path

_TOOLS = Path(__file__).resolve().parent
if str(_TOOLS) not in sys.path:
    sys.path.insert(0, str(_TOOLS))

import warp as wp  # noqa: E402

import gbe_warp as gbe  # noqa: E402
from benchmarks import WORKLOADS  # noqa: E402


def problem_of(name: str, points: int | None, horizon: int) -> gbe.Problem:
    problem = WORKLOADS[name].problem()
    if points is not None:
        grid = problem.grid
        problem = problem.replace(grid=gbe.Grid(grid.lower, grid.upper, (points,) * len(grid.points),
                                                periodic=grid.periodic))
    return problem.with_horizon(horizon)


def activity(problem: gbe.Problem, device: str) -> tuple[list, dict]:
    """(the timed solve's activities, its figures) with the default plan, graphs off."""
    first = gbe.solve(problem, device=device, keep="final")  # compiles, loads, and says the plan
    plan = dataclasses.replace(first.plan, graph=False)
    del first
    wp.timing_begin(cuda_filter=wp.TIMING_ALL)
    solution = gbe.solve(problem, device=device, keep="final", plan=plan)
    results = wp.timing_end()
    return results, {"plan": solution.plan.describe(), "sweep_s": round(solution.timings["sweep_s"], 4)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--only", default="double_integrator_6d,point_mass,dubins")
    ap.add_argument("--points", type=int, default=None, help="points an axis (default: the workload's own)")
    ap.add_argument("--horizon", type=int, default=2)
    args = ap.parse_args()
    for name in args.only.split(","):
        problem = problem_of(name, args.points if name == "double_integrator_6d" else None, args.horizon)
        results, figures = activity(problem, args.device)
        by_name = defaultdict(list)
        for r in results:
            by_name[r.name].append(r.elapsed)
        total = sum(sum(v) for v in by_name.values()) or 1.0
        for label, times in sorted(by_name.items(), key=lambda kv: -sum(kv[1])):
            print(json.dumps({"workload": name, "nodes": problem.grid.size, "horizon": problem.horizon,
                              "activity": label, "launches": len(times), "total_ms": round(sum(times), 3),
                              "mean_ms": round(sum(times) / len(times), 4),
                              "ns_a_node": round(1e6 * sum(times) / len(times) / problem.grid.size, 3),
                              "share": round(sum(times) / total, 4)}), flush=True)
        print(json.dumps({"workload": name, "summed_ms": round(total, 3), **figures}), flush=True)


if __name__ == "__main__":
    main()
