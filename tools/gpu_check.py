"""CPU vs GPU agreement on the paper's workloads, and an ablation of the step plan's optimisations.

    PYTHONPATH=$PWD python3 tools/gpu_check.py --device cuda:0 [--ablation] [--only dubins,...]

Uses the benchmark workloads (tools/benchmarks/workloads.py). Prints one JSON line per workload:
sizes, the engine's plan, GPU sweep time (median), pairs per second, Warp-CPU sweep time, and the
agreement of V(·,0). With --ablation also the plain kernel (every obstacle tested at every
input, corner blend, no tables, no input-free axes) and each optimisation of the engine's plan
switched off alone: `slowdown` = that sweep / the engine plan's sweep."""

import argparse
import json
import statistics
import sys
from pathlib import Path

import numpy as np

_TOOLS = Path(__file__).resolve().parent
if str(_TOOLS) not in sys.path:
    sys.path.insert(0, str(_TOOLS))

from benchmarks import WORKLOADS  # noqa: E402
from benchmarks.workloads import pairs  # noqa: E402

import gbe_warp as gbe  # noqa: E402
from gbe_warp.plan import stencil_fits  # noqa: E402


def median_sweep(problem, device, repeats, plan):
    """(median sweep seconds, last solution) of `repeats` solves with `plan`, after a one-step warm-up."""
    gbe.solve(problem.with_horizon(1), device=device, keep="final", plan=plan)  # compile and load
    runs = [gbe.solve(problem, device=device, keep="final", plan=plan) for _ in range(repeats)]
    return statistics.median(s.timings["sweep_s"] for s in runs), runs[-1]


def plain_plan(problem, device):
    """No optional optimisation (the dynamics' input-free axes are still located once per node):
    the reference of `hoisting_speedup`."""
    return gbe.plan_step(problem, device, obstacles="each" if problem.obstacles else "none", interpolation="blend",
                         tables=False)


def _passes_fit(problem) -> bool:
    """Whether the block passes (block_passes.py) can take `problem` (the plan's choice aside)."""
    try:
        gbe.plan_step(problem, "cuda:0", interpolation="passes")
    except gbe.ProblemError:
        return False
    return True


def ablations(plan, problem=None) -> dict:
    """name -> plan_step overrides that switch one optimisation of `plan` off (and, for a
    `problem` the stencil fits where the device's default is another, the stencil on)."""
    out = {}
    own = plan.as_dict()
    if problem is not None and own["interpolation"] != "stencil" and stencil_fits(problem, plan.table_axes):
        out["interpolation_stencil"] = {"interpolation": "stencil"}
    if problem is not None and own["interpolation"] != "passes" and _passes_fit(problem):
        out["interpolation_passes"] = {"interpolation": "passes"}  # by levels, split on a GPU's small grids
        out["interpolation_passes_unsplit"] = {"interpolation": "passes", "input_blocks": 1}
        out["interpolation_passes_unpacked"] = {"interpolation": "passes", "pass_packed": False}
    if own.get("pass_packed"):
        out["unpacked"] = {"pass_packed": False}
    if own["obstacles"] not in ("none", "each"):
        out["obstacles_each"] = {"obstacles": "each"}
    if own["obstacles"] == "mask":
        out["obstacles_cull"] = {"obstacles": "cull"}
    if own.get("node_flags"):
        out["hoist_each_step"] = {"node_flags": False}  # the hoisted test made each step, not once
    if own["interpolation"] == "runs":
        out["interpolation_layers"] = {"interpolation": "layers"}
        # The Dubins lab's fastest kernel was the layer cache split in 5 (BENCHMARKS.md run 8: 75.5
        # against the engine's 129.9 µs a step): the engine's own split plans, beside it.
        out["interpolation_layers_split5"] = {"interpolation": "layers", "input_blocks": 5}
        if own["input_blocks"] == 1:
            out["split5"] = {"input_blocks": 5}
    if own["interpolation"] != "blend":
        out["interpolation_blend"] = {"interpolation": "blend"}
    if own["table_axes"]:
        out["no_tables"] = {"tables": False}
    if own["input_blocks"] > 1:
        out["unsplit"] = {"input_blocks": 1}
    if own["graph"]:
        out["no_graph"] = {"graph": False}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--only", default="dubins,point_mass,point_mass_moving")
    ap.add_argument("--ablation", action="store_true",
                    help="also time the plain kernel, and the engine's plan with each optimisation off alone")
    ap.add_argument("--skip-cpu", action="store_true")
    args = ap.parse_args(argv)
    for name in args.only.split(","):
        problem = WORKLOADS[name].problem()
        work = pairs(problem)
        plan = gbe.plan_step(problem, args.device)
        gpu_s, gpu = median_sweep(problem, args.device, args.repeats, plan)
        row = {"workload": name, "nodes": problem.grid.size, "inputs": problem.input_count, "T": problem.horizon,
               "gpu_sweep_s": gpu_s, "gpu_step_ms": 1e3 * gpu_s / problem.horizon, "gpu_pairs_per_s": work / gpu_s,
               "plan": gpu.plan.describe(), "plan_dict": gpu.plan.as_dict()}
        if args.ablation:
            plain_s, _ = median_sweep(problem, args.device, args.repeats, plain_plan(problem, args.device))
            row.update(plain_sweep_s=plain_s, plain_pairs_per_s=work / plain_s, hoisting_speedup=plain_s / gpu_s)
            for variant, overrides in ablations(plan, problem).items():
                try:
                    changed = gbe.plan_step(problem, args.device, **overrides)
                except gbe.ProblemError as exc:  # an override this problem does not take
                    row[f"{variant}_skipped"] = str(exc)
                    continue
                variant_s, _ = median_sweep(problem, args.device, args.repeats, changed)
                row[f"{variant}_sweep_s"] = variant_s
                row[f"{variant}_slowdown"] = variant_s / gpu_s
            # The default once more, last: run 8's moving point mass took longer first than every variant.
            row["default_again_sweep_s"], _ = median_sweep(problem, args.device, args.repeats, plan)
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
