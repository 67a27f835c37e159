#!/usr/bin/env python3
"""The block passes against the corner blend on the 6-D double integrator (issue 16, item 3's
32⁶ × 27 sweep): sweep seconds of each plan, V(·, 0) of the two compared, in one process.

    PYTHONPATH=/tmp/site:$PWD python3 tools/bench_passes.py --device cuda:0 --points 32 --horizon 10
    python3 tools/bench_passes.py --device cpu --points 10 --horizon 2      # this machine

The problem is tools/benchmarks/workloads.py's `double_integrator_6d` at `--points` an axis. The
first line is the passes' first solve from process start (`wall_s`: imports, compilation — cold
with an empty kernel cache — and the sweep); then `--repeats` solves of each plan in `--plans`
(median sweep), the blend's at `--blend-horizon` steps (its 32⁶ step takes seconds; per-step
figures compare), and the largest |ΔV(·, 0)| between the plans at that horizon. Imports only
numpy, warp and gbe_warp."""

import argparse
import gc
import json
import statistics
import sys
import time
from pathlib import Path

started = time.perf_counter()

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import gbe_warp as gbe  # noqa: E402
from benchmarks.workloads import _double_integrator  # noqa: E402


def problem(points: int, horizon: int) -> gbe.Problem:
    base = _double_integrator(smoke=False)
    grid = gbe.Grid(base.grid.lower, base.grid.upper, (points,) * 6)
    return base.replace(grid=grid).with_horizon(horizon)


def timed(p: gbe.Problem, device: str, interpolation: str, repeats: int):
    """The median sweep of `repeats` solves; the passes as the solver fits them (the plan a user
    gets: by levels where their arrays fit, else the tree), the blend as plan_step gives it."""
    plan = None if interpolation == "passes" else gbe.plan_step(p, device, interpolation=interpolation)
    sweeps, solution = [], None
    for _ in range(repeats):
        solution = None  # the last solve's 30 GB freed before the next allocates (run 7 ran out)
        gc.collect()
        solution = gbe.solve(p, device=device, keep="final", plan=plan)
        sweeps.append(solution.timings["sweep_s"])
    return statistics.median(sweeps), solution


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--points", type=int, default=32)
    ap.add_argument("--horizon", type=int, default=10)
    ap.add_argument("--blend-horizon", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--plans", default="passes,blend")
    args = ap.parse_args()
    p = problem(args.points, args.horizon)
    first = gbe.solve(p, device=args.device, keep="final")
    wall = time.perf_counter() - started
    print(json.dumps({"workload": f"double_integrator_6d {args.points}^6", "states": p.grid.size,
                      "inputs": p.input_count, "horizon": p.horizon, "plan": first.plan.describe(),
                      "first_wall_s": round(wall, 2), **{k: round(v, 4) for k, v in first.timings.items()},
                      "device_bytes": first.memory.device_bytes}), flush=True)
    del first
    values = {}
    for way in args.plans.split(","):
        horizon = args.horizon if way == "passes" else args.blend_horizon
        sweep, solution = timed(p.with_horizon(horizon), args.device, way, args.repeats if way == "passes" else 1)
        if way == "passes" and horizon != args.blend_horizon:
            solution = None
            _, solution = timed(p.with_horizon(args.blend_horizon), args.device, way, 1)
        values[way] = solution.value(0).astype(np.float64)
        print(json.dumps({"plan": way, "described": solution.plan.describe(), "horizon": horizon, "sweep_s": round(sweep, 4),
                          "step_s": round(sweep / horizon, 4), "finite_share": round(float(
                              np.isfinite(values[way]).mean()), 4)}), flush=True)
        del solution
    if len(values) == 2:
        a, b = values.values()
        same = np.array_equal(np.isfinite(a), np.isfinite(b))
        fin = np.isfinite(a) & np.isfinite(b)
        print(json.dumps({"compare_horizon": args.blend_horizon, "same_finite_nodes": bool(same),
                          "max_abs_diff": float(np.abs(a[fin] - b[fin]).max()) if fin.any() else None}), flush=True)


if __name__ == "__main__":
    main()
