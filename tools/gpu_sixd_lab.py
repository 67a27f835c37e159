#!/usr/bin/env python3
"""The 6-D's block-pass kernels under other launch options: CUDA launch bounds (a register cap) on
the minimising pass, which ran at 81 registers and 23 % occupancy (BENCHMARKS.md, run 11), and on
the passes (48 registers, 5 blocks an SM); and `unpacked`: the tree without its packed last level
(plan.pass_packed; the lab's `hybrid` of session 38, the second block by levels under each value
of the first, measured the first step towards it: BENCHMARKS.md run 14). (A `words` variant — the
packed entries as rows of 16-byte words, 2 loads a corner instead of 6 — was slower on an H100 and
went: run 16.)

    PYTHONPATH=/tmp/site:$PWD python3 tools/gpu_sixd_lab.py --variant minimise256x4 --points 32

One variant a process (each compiles its own kernels): the solver's fitted plan, graphs off, at
`--horizon` steps after an untimed first solve; one JSON line with the sweep, each block kernel's
mean launch (Warp's CUDA activity timing) and a digest of V(·, 0) and the policy, which every
variant must share (a register cap changes no arithmetic). Every launch has Warp's 256 threads a block."""

import argparse
import dataclasses
import hashlib
import json
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import warp as wp  # noqa: E402

import gbe_warp.kernels.passes as passes  # noqa: E402
from bench_passes import problem  # noqa: E402

#: By variant: the minimising pass's launch bounds (kernels/passes.py MINIMISE_BOUNDS; None: none)
#: and the other pass kernels' extra `wp.kernel` options.
VARIANTS = {
    "default": (passes.MINIMISE_BOUNDS, {}),
    "unbounded": (None, {}),  # the minimising pass at 81 registers (run 11)
    "minimise256x4": ((256, 4), {}),  # ≤ 64 registers
    "minimise256x6": ((256, 6), {}),  # ≤ 42 registers
    "passes256x6": (passes.MINIMISE_BOUNDS, {"launch_bounds": (256, 6)}),  # the passes ≤ 42 registers
    "passes256x4": (passes.MINIMISE_BOUNDS, {"launch_bounds": (256, 4)}),  # ≤ 64: the pack kernel took 78
    "unpacked": (passes.MINIMISE_BOUNDS, {}),  # the tree without its packed level (plan.pass_packed)
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", choices=sorted(VARIANTS), default="default")
    ap.add_argument("--points", type=int, default=32)
    ap.add_argument("--horizon", type=int, default=2)
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--tree", action="store_true", help="the passes' tree even where levels fit (small grids)")
    args = ap.parse_args()
    passes.MINIMISE_BOUNDS, extra = VARIANTS[args.variant]  # both read when a factory builds
    passes.KERNEL_OPTIONS = {**passes.KERNEL_OPTIONS, **extra}

    import gbe_warp as gbe

    p = problem(args.points, args.horizon)
    first = gbe.solve(p, device=args.device, keep="final")
    plan = dataclasses.replace(first.plan, graph=False, **({"pass_levels": False} if args.tree else {}),
                               **({"pass_packed": False} if args.variant == "unpacked" else {}))
    del first
    wp.timing_begin(cuda_filter=wp.TIMING_KERNEL)
    solution = gbe.solve(p, device=args.device, keep="final", plan=plan)
    results = wp.timing_end()
    kernels = defaultdict(list)
    for r in results:
        if "gbe_block" in r.name:
            kernels[r.name.split("__locals__")[-1].rsplit("_", 1)[0]].append(r.elapsed)
    digest = hashlib.sha256(solution.value(0).tobytes() + solution.policy(0).tobytes()).hexdigest()[:16]
    print(json.dumps({"variant": args.variant, "options": str(VARIANTS[args.variant]), "points": args.points,
                      "horizon": args.horizon, "plan": solution.plan.describe(),
                      "sweep_s": round(solution.timings["sweep_s"], 4),
                      "kernels_ms": {k: {"launches": len(v), "mean": round(sum(v) / len(v), 3)}
                                     for k, v in sorted(kernels.items())},
                      "digest": digest}), flush=True)


if __name__ == "__main__":
    main()
