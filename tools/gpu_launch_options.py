#!/usr/bin/env python3
"""Launch and compile options of the step kernels on a GPU, one variant at a time in one process:
threads per block (Warp's `block_dim`, 256 by default), a register cap (`cuda_max_registers`,
CUDA's __maxnreg__) and launch bounds (256 threads, k blocks an SM: at most 65536 / (256 k)
registers) — fewer registers a thread, more warps an SM to hide the gathers' latency (the Dubins
step ran at 95 registers, 21 % occupancy; the 6-D's minimising pass took 1.25x less time under
bounds (256, 5): BENCHMARKS.md run 13). Each variant's sweep on the bundled scenes is the median
of `--repeats` solves after a warm-up, with whether V(·, 0) is bit-identical to the first's.

    PYTHONPATH=/tmp/site:$PWD python3 tools/gpu_launch_options.py [--variants bd256,lb4,regs64] [--only dubins]

A variant is `default` (the engine as it is), `bd<threads per block>[:<kernel name prefix>]`
(block_dim for every launch, or only for kernels whose name starts with the prefix, e.g.
`bd128:gbe_block_pass`), `regs<registers>` or `lb<blocks an SM>` (the last two at 256 threads a
block), joined by `+` (`default+bd128:gbe_block`). A variant without `default` drops the runs
step's own bounds (kernels/step.py RUNS_BOUNDS), so `bd256` is the engine without them. The tool
wraps `wp.launch` to pass `block_dim` and sets the option in the kernels' shared options before
rebuilding the step kernels and the block passes (whose minimising pass keeps its own bounds,
kernels/passes.py); the engine's code is left as it is. Imports only numpy, warp and gbe_warp."""

import argparse
import json
import statistics

import numpy as np
import warp as wp

import gbe_warp as gbe
from gpu_compare import workloads
from gbe_warp.kernels import passes, step
from gbe_warp.kernels.options import KERNEL_OPTIONS

RUNS_BOUNDS = step.RUNS_BOUNDS

#: Every factory whose kernels the options reach (each caches its kernels: all cleared per variant).
FACTORIES = (step.build_step_kernels, step._step_kernel, step._split_step_kernels, passes.build_block_pass_kernel,
             passes.build_block_pack_kernel,
             passes.build_block_minimise_kernel)


def apply(variant: str, launch):
    """Set `variant` up: wp.launch passing its block_dim, the step kernels rebuilt with its options."""
    KERNEL_OPTIONS.pop("cuda_max_registers", None)
    KERNEL_OPTIONS.pop("launch_bounds", None)
    parts = variant.split("+")
    step.RUNS_BOUNDS = RUNS_BOUNDS if "default" in parts else None
    block_dim, prefix = 256, ""
    for part in parts:
        if part == "default":
            pass
        elif part.startswith("bd"):
            threads, _, prefix = part[2:].partition(":")
            block_dim = int(threads)
        elif part.startswith("regs"):
            KERNEL_OPTIONS["cuda_max_registers"] = int(part[4:])
        elif part.startswith("lb"):
            KERNEL_OPTIONS["launch_bounds"] = (256, int(part[2:]))
        else:
            raise SystemExit(f"gpu_launch_options: unknown variant {variant!r} (default, bd<threads>[:<prefix>], "
                             "regs<registers> or lb<blocks an SM>, joined by +)")
    for factory in FACTORIES:
        factory.cache_clear()

    def launch_with_block_dim(kernel, *a, **k):
        if kernel.func.__name__.startswith(prefix):
            k = {"block_dim": block_dim, **k}
        return launch(kernel, *a, **k)

    wp.launch = launch_with_block_dim


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--variants", default="default,bd256,bd128,regs64,regs48,lb3,lb4,lb5")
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
                step.RUNS_BOUNDS = RUNS_BOUNDS
                KERNEL_OPTIONS.pop("cuda_max_registers", None)
                KERNEL_OPTIONS.pop("launch_bounds", None)
            v0, sweep = solution.value(0), statistics.median(sweeps)
            if base is None:
                base, base_sweep = v0, sweep
            print(json.dumps({"workload": name, "variant": variant, "sweep_ms": round(1e3 * sweep, 3),
                              "vs_first": round(base_sweep / sweep, 3),
                              "identical": bool(np.array_equal(v0, base, equal_nan=True))}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
