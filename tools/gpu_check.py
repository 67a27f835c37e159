"""CPU vs GPU agreement on the paper's workloads, and an ablation of the kernel's optimisations.

    PYTHONPATH=$PWD python3 tools/gpu_check.py --device cuda:0 [--ablation] [--only dubins,...]

Uses the benchmark workloads (gbe_warp/bench.py). Prints one JSON line per workload: sizes, GPU
sweep time (median), pairs per second, Warp-CPU sweep time, and the agreement of V(·,0)."""

import argparse
import json
import statistics
import sys

import numpy as np

import gbe_warp as gbe
import gbe_warp.solver as solver
from gbe_warp.bench import WORKLOADS

PLAIN_FLAGS = {"free_axes": 0, "hoist_obstacles": False, "cull_obstacles": False, "table_axes": 0, "layer_cache": False,
               "feasible_mask": False, "input_runs": False, "axis_passes": False}


def kernel_decorator_options(options: dict) -> None:
    """Rebuild the step kernels with these `@wp.kernel` options (e.g. launch_bounds), for the
    ablation only: the factories are cleared so the next solve compiles fresh kernels."""
    from gbe_warp.kernels import sweep

    sweep._OPTIONS.clear()
    sweep._OPTIONS.update(options)
    for factory in (sweep.minimise_func, sweep.build_step_kernel, sweep.build_split_step_kernels):
        factory.cache_clear()


def median_sweep(problem, device, repeats, **options):
    gbe.solve(problem.with_horizon(1), device=device, keep="final", **options)  # compile and load
    runs = [gbe.solve(problem, device=device, keep="final", **options) for _ in range(repeats)]
    return statistics.median(s.timings["sweep_s"] for s in runs), runs[-1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--only", default="dubins,point_mass,point_mass_moving")
    ap.add_argument("--ablation", action="store_true", help="also time the kernel with no hoisting at all, and with each optimisation off alone")
    ap.add_argument("--skip-cpu", action="store_true")
    args = ap.parse_args(argv)
    for name in args.only.split(","):
        problem = WORKLOADS[name].problem()
        pairs = problem.grid.size * problem.input_count * problem.horizon
        gpu_s, gpu = median_sweep(problem, args.device, args.repeats)
        row = {"workload": name, "nodes": problem.grid.size, "inputs": problem.input_count, "T": problem.horizon,
               "gpu_sweep_s": gpu_s, "gpu_step_ms": 1e3 * gpu_s / problem.horizon, "gpu_pairs_per_s": pairs / gpu_s,
               "flags": solver.kernel_flags(problem), "input_split": gpu.timings["input_split"]}
        if args.ablation:
            original = solver.kernel_flags
            solver.kernel_flags = lambda p, *args, **kwargs: dict(PLAIN_FLAGS)
            try:
                plain_s, _ = median_sweep(problem, args.device, args.repeats)
            finally:
                solver.kernel_flags = original
            row.update(plain_sweep_s=plain_s, plain_pairs_per_s=pairs / plain_s, hoisting_speedup=plain_s / gpu_s)
            # Each optimisation switched off alone: speed-up = that sweep / the default sweep.
            variants = {"unsplit": {"input_split": 1}, "no_tables": {"axis_tables": False}}
            if row["flags"]["layer_cache"]:
                variants["no_layer_cache"] = {"layer_cache": False}
            if row["flags"]["input_runs"]:
                variants["no_input_runs"] = {"input_runs": False}
            if solver.kernel_flags(problem, axis_passes=True)["axis_passes"]:
                variants["axis_passes"] = {"axis_passes": True}  # opt-in: "slowdown" < 1 means faster
            if row["flags"]["feasible_mask"]:
                variants["no_mask"] = {"feasible_mask": False, "input_runs": False, "axis_passes": False}
            for name, options in variants.items():
                variant_s, _ = median_sweep(problem, args.device, args.repeats, **options)
                row[f"{name}_sweep_s"] = variant_s
                row[f"{name}_slowdown"] = variant_s / gpu_s
            # Register caps (more resident warps, some spills): 6 and 8 blocks of 256 per SM.
            from gbe_warp.kernels import sweep

            default_options = dict(sweep._OPTIONS)
            for blocks in (6, 8):
                kernel_decorator_options({**default_options, "launch_bounds": (256, blocks)})
                try:
                    capped_s, _ = median_sweep(problem, args.device, args.repeats)
                finally:
                    kernel_decorator_options(default_options)
                row[f"launch_bounds_{blocks}_sweep_s"] = capped_s
                row[f"launch_bounds_{blocks}_slowdown"] = capped_s / gpu_s
        if not args.skip_cpu:
            cpu = gbe.solve(problem, device="cpu", keep="final")
            a, b = gpu.value(0).astype(np.float64), cpu.value(0).astype(np.float64)
            fin = np.isfinite(a) & np.isfinite(b)
            row.update(cpu_sweep_s=cpu.timings["sweep_s"], speedup_vs_warp_cpu=cpu.timings["sweep_s"] / gpu_s,
                       max_abs_diff=float(np.max(np.abs(a[fin] - b[fin]))) if fin.any() else 0.0,
                       differing_nodes=int(np.sum(a != b)), infeasible_mismatch=int(np.sum(np.isinf(a) != np.isinf(b))))
        print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
