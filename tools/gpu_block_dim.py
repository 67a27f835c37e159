#!/usr/bin/env python3
"""Threads per block of the step kernels on a GPU (Warp's `block_dim`, 256 by default): the bundled
scenes' sweep for each block size in one process, median of `--repeats` solves after a warm-up,
and whether V(·, 0) is bit-identical to the default's (a node's arithmetic does not depend on its
block, so it must be).

    PYTHONPATH=/tmp/site:$PWD python3 tools/gpu_block_dim.py [--sizes 64,128,256,512] [--only dubins,...]

The engine launches through `wp.launch`; this wraps it to pass `block_dim` (each size compiles its
own module) and leaves the engine's code as it is. Imports only numpy, warp and gbe_warp."""

import argparse
import json
import statistics

import numpy as np
import warp as wp

import gbe_warp as gbe
from gpu_compare import workloads


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sizes", default="256,64,128,512")
    ap.add_argument("--only", default="dubins,point_mass,point_mass_moving,dubins_large")
    args = ap.parse_args(argv)
    launch, chosen = wp.launch, workloads()
    for name in args.only.split(","):
        problem, base, base_sweep = chosen[name], None, None
        for size in (int(s) for s in args.sizes.split(",")):
            wp.launch = lambda *a, _size=size, **k: launch(*a, **{"block_dim": _size, **k})
            try:
                gbe.solve(problem.with_horizon(1), device=args.device, keep="final")
                sweeps, solution = [], None
                for _ in range(args.repeats):
                    solution = gbe.solve(problem, device=args.device, keep="final")
                    sweeps.append(solution.timings["sweep_s"])
            finally:
                wp.launch = launch
            v0, sweep = solution.value(0), statistics.median(sweeps)
            if base is None:
                base, base_sweep = v0, sweep
            print(json.dumps({"workload": name, "block_dim": size, "sweep_ms": round(1e3 * sweep, 3),
                              "vs_first": round(base_sweep / sweep, 3),
                              "identical": bool(np.array_equal(v0, base, equal_nan=True))}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
