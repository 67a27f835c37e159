#!/usr/bin/env python3
"""Sweep times of whichever gbe_warp is on sys.path, on the bundled scenes — so that two versions
(e.g. a baseline checkout and this one) can be timed in one GPU call on identical problems.

    PYTHONPATH=/tmp/site:$PWD/_baseline python3 tools/gpu_compare.py --label before
    PYTHONPATH=/tmp/site:$PWD python3 tools/gpu_compare.py --label after

Imports only numpy, warp and gbe_warp (no trimesh/meshcat on the GPU machine); prints one JSON
line per workload: median sweep seconds of `--repeats` solves (keep='final', after a one-step
warm-up), pairs per second, and a checksum of V(·, 0) to confirm both versions solved the same."""

import argparse
import inspect
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import gbe_warp as gbe

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def workloads():
    dubins = gbe.load_scene(SCENES / "dubins.toml")
    large = dubins.replace(grid=gbe.Grid(dubins.grid.lower, dubins.grid.upper, (128, 128, 128), dubins.grid.periodic,
                                         dubins.grid.clamped))
    return {"dubins": dubins, "point_mass": gbe.load_scene(SCENES / "point_mass.toml"),
            "point_mass_moving": gbe.load_scene(SCENES / "point_mass_moving.toml"), "dubins_large": large}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--label", required=True)
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--only", default="dubins,point_mass,point_mass_moving,dubins_large")
    ap.add_argument("--variants", default="", help="comma-separated solve() keywords set to True, e.g. axis_passes")
    args = ap.parse_args(argv)
    known = set(inspect.signature(gbe.solve).parameters)
    chosen = workloads()
    for name in args.only.split(","):
        problem = chosen[name]
        for variant in [""] + [v for v in args.variants.split(",") if v]:
            if variant and variant not in known:
                continue
            options = {variant: True} if variant else {}
            started = time.perf_counter()
            gbe.solve(problem.with_horizon(1), device=args.device, keep="final", **options)
            warm = time.perf_counter() - started
            sweeps, solution = [], None
            for _ in range(args.repeats):
                solution = gbe.solve(problem, device=args.device, keep="final", **options)
                sweeps.append(solution.timings["sweep_s"])
            v0 = solution.value(0).astype(np.float64)
            fin = np.isfinite(v0)
            sweep = statistics.median(sweeps)
            plan = getattr(solution.plan, "describe", None)
            print(json.dumps({
                "label": args.label, "workload": name, "variant": variant or "default", "sweep_s": sweep,
                "step_ms": 1e3 * sweep / problem.horizon, "runs_s": sweeps, "warmup_s": warm,
                "pairs_per_s": problem.grid.size * problem.input_count * problem.horizon / sweep,
                "value_sum": float(v0[fin].sum()), "finite": int(fin.sum()),
                "plan": plan() if callable(plan) else solution.timings.get("flags"),
            }), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
