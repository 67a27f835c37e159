"""CPU vs GPU agreement on the paper's workloads, and an ablation of the kernel's hoisting.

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
               "feasible_mask": False}


def median_sweep(problem, device, repeats, **options):
    gbe.solve(problem.with_horizon(1), device=device, keep="final", **options)  # compile and load
    runs = [gbe.solve(problem, device=device, keep="final", **options) for _ in range(repeats)]
    return statistics.median(s.timings["sweep_s"] for s in runs), runs[-1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--only", default="dubins,point_mass,point_mass_moving")
    ap.add_argument("--ablation", action="store_true", help="also time the kernel without hoisting or culling")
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
            unsplit_s, _ = median_sweep(problem, args.device, args.repeats, input_split=1)
            row.update(unsplit_sweep_s=unsplit_s, split_speedup=unsplit_s / gpu_s)
            tables_s, _ = median_sweep(problem, args.device, args.repeats, axis_tables=True)
            row.update(tables_sweep_s=tables_s, tables_speedup=gpu_s / tables_s)
            if row["flags"]["feasible_mask"]:
                unmasked_s, _ = median_sweep(problem, args.device, args.repeats, feasible_mask=False)
                row.update(no_mask_sweep_s=unmasked_s, mask_speedup=unmasked_s / gpu_s)
                tmask_s, _ = median_sweep(problem, args.device, args.repeats, axis_tables=True, feasible_mask=False)
                row.update(tables_no_mask_sweep_s=tmask_s, tables_mask_speedup=tmask_s / tables_s)
            if row["flags"]["layer_cache"]:
                for tables in (False, True):
                    uncached_s, _ = median_sweep(problem, args.device, args.repeats, axis_tables=tables, layer_cache=False)
                    key = "tables_" if tables else ""
                    row[f"{key}no_layer_cache_sweep_s"] = uncached_s
                    row[f"{key}layer_cache_speedup"] = uncached_s / (tables_s if tables else gpu_s)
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
