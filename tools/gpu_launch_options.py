#!/usr/bin/env python3
"""Launch and compile options of the step kernels on a GPU, one variant at a time in one process:
threads per block (Warp's `block_dim`, 256 by default) and a register cap (`cuda_max_registers`,
CUDA's __maxnreg__: fewer registers a thread, more warps an SM to hide the gathers' latency —
the kernel is latency-bound, BENCHMARKS.md "Roofline"). Each variant's sweep on the bundled
scenes is the median of `--repeats` solves after a warm-up, with whether V(·, 0) is bit-identical
to the first variant's.

    PYTHONPATH=/tmp/site:$PWD python3 tools/gpu_launch_options.py [--variants bd256,bd128,regs64] [--only dubins]

A variant is `bd<threads per block>` or `regs<registers>` (at 256 threads a block). The tool
wraps `wp.launch` to pass `block_dim` and sets the register cap in the kernels' shared options
before rebuilding the step kernels; the engine's code is left as it is. Imports only numpy,
warp and gbe_warp."""

import argparse
import json
import statistics

import numpy as np
import warp as wp

import gbe_warp as gbe
from gpu_compare import workloads
from gbe_warp.kernels import step
from gbe_warp.kernels.options import KERNEL_OPTIONS


def apply(variant: str, launch):
    """Set `variant` up: wp.launch passing its block_dim, the step kernels rebuilt with its options."""
    KERNEL_OPTIONS.pop("cuda_max_registers", None)
    block_dim = 256
    if variant.startswith("bd"):
        block_dim = int(variant[2:])
    elif variant.startswith("regs"):
        KERNEL_OPTIONS["cuda_max_registers"] = int(variant[4:])
    else:
        raise SystemExit(f"gpu_launch_options: unknown variant {variant!r} (bd<threads> or regs<registers>)")
    step.build_step_kernels.cache_clear()
    wp.launch = lambda *a, **k: launch(*a, **{"block_dim": block_dim, **k})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--variants", default="bd256,bd128,bd64,bd512,regs64,regs48")
    ap.add_argument("--only", default="dubins,point_mass,point_mass_moving,dubins_large")
    args = ap.parse_args(argv)
    launch, chosen = wp.launch, workloads()
    for name in args.only.split(","):
        problem, base, base_sweep = chosen[name], None, None
        for variant in args.variants.split(","):
            try:
                apply(variant, launch)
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
            print(json.dumps({"workload": name, "variant": variant, "sweep_ms": round(1e3 * sweep, 3),
                              "vs_first": round(base_sweep / sweep, 3),
                              "identical": bool(np.array_equal(v0, base, equal_nan=True))}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
