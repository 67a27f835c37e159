#!/usr/bin/env python3
"""CPU step threads (issue 16, item 4): sweep seconds of the bundled Dubins and point-mass scenes
on Warp's CPU backend for 1, 2, 4, … threads up to the cores this process may use, median of
`--repeats` solves after a warm-up, and whether V(·, 0) is bit-identical to one thread.

    python3 tools/cpu_threads.py [--horizon 5] [--repeats 3] [--only dubins,point_mass]

Imports only numpy, warp and gbe_warp (it runs on the GPU machine's CPU cores too)."""

import argparse
import json
import os
import statistics
from pathlib import Path

import numpy as np

import gbe_warp as gbe
from gbe_warp.sweep import cpu_threads

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", default="dubins,point_mass")
    args = ap.parse_args()
    cores = cpu_threads()
    counts = sorted({1, cores} | {2**k for k in range(1, 8) if 2**k < cores})
    for name in args.only.split(","):
        problem = gbe.load_scene(SCENES / f"{name}.toml", horizon=args.horizon)
        gbe.solve(problem.with_horizon(1), device="cpu", keep="final", threads=1)  # compile
        base, base_v = None, None
        for threads in counts:
            sweeps, v = [], None
            for _ in range(args.repeats):
                solution = gbe.solve(problem, device="cpu", keep="final", threads=threads)
                sweeps.append(solution.timings["sweep_s"])
                v = solution.value(0)
            sweep = statistics.median(sweeps)
            if base is None:
                base, base_v = sweep, v
            print(json.dumps({"workload": name, "horizon": args.horizon, "threads": threads, "cores": cores,
                              "cpu_count": os.cpu_count(), "sweep_s": round(sweep, 4),
                              "speedup": round(base / sweep, 2), "identical": bool(np.array_equal(v, base_v))}),
                  flush=True)


if __name__ == "__main__":
    main()
