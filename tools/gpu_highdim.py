#!/usr/bin/env python3
"""A 7-D problem with ≥ 10⁹ states on one GPU (issue 13): wall time of one solve in a fresh
process (compilation included), its compile and sweep seconds, memory, and a sanity check.

    PYTHONPATH=/tmp/site:$PWD python3 tools/gpu_highdim.py --device cuda:0

The model: a 7-D coupled linear map x' = A x + B u with 2 inputs (9 values), 20 points per axis
(20⁷ = 1.28·10⁹ states), one obstacle sphere, an additive cost, T steps. Imports only numpy,
warp and gbe_warp."""

import argparse
import json
import time

started = time.perf_counter()

import numpy as np  # noqa: E402

import gbe_warp as gbe  # noqa: E402
from gbe_warp import dynamics as dyn  # noqa: E402
from gbe_warp import objectives as obj  # noqa: E402


def problem(points: int, horizon: int) -> gbe.Problem:
    n, m = 7, 2
    rng = np.random.default_rng(7)
    A = np.eye(n) + 0.05 * rng.uniform(-1, 1, (n, n))
    B = np.zeros((n, m))
    B[0, 0], B[1, 0], B[2, 1], B[3, 1] = 0.2, 0.1, 0.2, 0.1
    grid = gbe.Grid([-1.0] * n, [1.0] * n, [points] * n, clamped=[True] * n)
    return gbe.Problem(grid=grid, inputs=gbe.input_grid([-1] * m, [1] * m, [3] * m), dynamics=dyn.linear(A, B),
                       objective=obj.additive(step_cost=0.1, state_weight=0.5), horizon=horizon,
                       obstacles=gbe.Region(spheres=(gbe.Sphere([0.3, -0.2, 0.1], 0.3),)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--points", type=int, default=20)
    ap.add_argument("--horizon", type=int, default=3)
    args = ap.parse_args()
    p = problem(args.points, args.horizon)
    solution = gbe.solve(p, device=args.device, keep="final")
    v0 = solution.value(0)
    wall = time.perf_counter() - started
    fin = np.isfinite(v0)
    print(json.dumps({"workload": f"7-D linear {args.points}^7", "states": p.grid.size, "inputs": p.input_count,
                      "horizon": p.horizon, "wall_s": round(wall, 2), **{k: round(v, 4) for k, v in
                                                                       solution.timings.items()},
                      "plan": solution.plan.describe(), "device_bytes": solution.memory.device_bytes,
                      "finite_share": round(float(fin.mean()), 4), "v0_mean": float(v0[fin].mean())}))


if __name__ == "__main__":
    main()
