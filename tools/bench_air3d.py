#!/usr/bin/env python3
"""Air3D with its worst-case pursuer (issue 14's bench): the bundled scene at N³ grids (the
Mitchell–Bayen–Tomlin box, ψ periodic), 3 evader inputs × 3 pursuer disturbances, T = 40 steps
of dt = 0.05 (2 s) — wall time of one solve in this process (compilation included), its compile
and sweep seconds, and the share of nodes in the capture tube (V(·, 0) > 0).

    PYTHONPATH=/tmp/site:$PWD python3 tools/bench_air3d.py --device cuda:0 --points 101,201

Imports only numpy, warp and gbe_warp (it runs on the GPU machine)."""

import argparse
import json
import time
from pathlib import Path

started = time.perf_counter()


import gbe_warp as gbe  # noqa: E402

SCENE = Path(__file__).resolve().parent.parent / "scenes" / "air3d.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--points", default="101,201")
    ap.add_argument("--horizon", type=int, default=40)
    args = ap.parse_args()
    base = gbe.load_scene(SCENE, horizon=args.horizon)
    for points in (int(p) for p in args.points.split(",")):
        g = base.grid
        problem = base.replace(grid=gbe.Grid(g.lower, g.upper, [points] * 3, g.periodic, g.clamped))
        begun = time.perf_counter()
        solution = gbe.solve(problem, device=args.device, keep="final")
        v0 = solution.value(0)
        wall = time.perf_counter() - begun
        print(json.dumps({"workload": f"air3d {points}^3", "states": problem.grid.size, "inputs": problem.input_count,
                          "disturbances": problem.disturbance.count, "horizon": problem.horizon,
                          "device": solution.device, "wall_s": round(wall, 3),
                          **{k: round(v, 4) for k, v in solution.timings.items()},
                          "pairs_per_s": round(problem.grid.size * problem.input_count * problem.disturbance.count
                                               * problem.horizon / solution.timings["sweep_s"]),
                          "plan": solution.plan.describe(), "tube_share": round(float((v0 > 0).mean()), 4),
                          "process_s": round(time.perf_counter() - started, 2)}), flush=True)


if __name__ == "__main__":
    main()
