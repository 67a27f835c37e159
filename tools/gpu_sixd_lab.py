#!/usr/bin/env python3
"""The 6-D's block-pass kernels under other launch options: CUDA launch bounds (a register cap) on
the minimising pass, which ran at 81 registers and 23 % occupancy (BENCHMARKS.md, run 11), and on
the passes (48 registers, 5 blocks an SM); and another schedule of the same kernels, `hybrid`:
the tree over the first block's values, the second block's pass by levels under each (one launch
over its values, into as many slices), the minimising pass one launch over those slices — 3
minimising launches a step at 32⁶ instead of 9 (each repeats the node's decoding and tests:
about 310 of its 1,012 instructions a node, BENCHMARKS.md run 12), for 2 more slices. Its
3-slice array is indexed in int32, as every pass array is: up to 715·10⁶ nodes (28⁶, not 32⁶).

    PYTHONPATH=/tmp/site:$PWD python3 tools/gpu_sixd_lab.py --variant bounds256x4 --points 32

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
from gbe_warp.kernels.status import MAX_INDEX  # noqa: E402
from bench_passes import problem  # noqa: E402

#: By variant: the minimising pass's launch bounds (kernels/passes.py MINIMISE_BOUNDS; None: none)
#: and the other pass kernels' extra `wp.kernel` options.
VARIANTS = {
    "default": (passes.MINIMISE_BOUNDS, {}),
    "unbounded": (None, {}),  # the minimising pass at 81 registers (run 11)
    "minimise256x4": ((256, 4), {}),  # ≤ 64 registers
    "minimise256x6": ((256, 6), {}),  # ≤ 42 registers
    "passes256x6": (passes.MINIMISE_BOUNDS, {"launch_bounds": (256, 6)}),  # the passes ≤ 42 registers
    "hybrid": (passes.MINIMISE_BOUNDS, {}),  # the default kernels, the schedule below
}


def use_hybrid_schedule() -> None:
    """Three blocks' passes as the tree over the first block's values with the second's by levels
    beneath (the engine's kernels and arguments; gbe_warp/block_passes.py left as it is)."""
    import gbe_warp.block_passes as bp

    tree_slices = bp.slices

    def slices(blocks, plan):
        if plan.pass_levels or len(blocks) != 3:
            return tree_slices(blocks, plan)
        return [1, blocks[1].values]

    def checked_allocate(self, nodes: int) -> None:
        if len(self.blocks) == 3 and self.blocks[1].values * nodes > MAX_INDEX:  # the kernels index in int32
            raise SystemExit(f"gpu_sixd_lab: the hybrid's {self.blocks[1].values} slices of {nodes:,} nodes exceed "
                             f"int32 indices (at most {MAX_INDEX // self.blocks[1].values:,} nodes: 28^6, not 32^6)")
        allocate(self, nodes)

    allocate = bp.BlockPasses.allocate

    def by_hybrid(self, value_next, value_out, policy_out, common, launch_all, launch_owned) -> None:
        scene = common[2]
        first, second, last = self.blocks
        for r in range(first.values):
            launch = launch_owned if 0 in first.axes[:first.size] else launch_all
            launch(self.pass_kernels[0], [value_next, self.passes[0], scene.grid, self.shapes[0], *self.corners(0),
                                          r * first.block_nodes, first.block_nodes, self.one, self.node_divisor])
            launch_all(self.pass_kernels[1], [self.passes[0], self.passes[1], scene.grid, self.shapes[1],
                                              *self.corners(1), 0, second.block_nodes, self.value_divisors[1],
                                              self.node_divisor], second.values)
            launch_owned(self.minimise_kernels[0], [self.passes[1], value_out, policy_out, *common, self.shapes[2],
                                                    *self.corners(2), 0, last.block_nodes, last.values,
                                                    last.input_stride, self.combo_base, r * second.values,
                                                    second.values, 0, self.nodes, int(r == 0),
                                                    int(r == first.values - 1)])

    bp.slices = slices
    bp.BlockPasses.allocate = checked_allocate
    bp.BlockPasses._by_tree = by_hybrid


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

    if args.variant == "hybrid":
        use_hybrid_schedule()
    p = problem(args.points, args.horizon)
    first = gbe.solve(p, device=args.device, keep="final")
    plan = dataclasses.replace(first.plan, graph=False, **({"pass_levels": False} if args.tree else {}))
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
