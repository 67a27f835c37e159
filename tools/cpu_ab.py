#!/usr/bin/env python3
"""Two versions of the engine timed at once, one CPU core each (issue 16, item 4): a kernel
change's effect on a machine whose speed drifts.

On a shared 2-core machine whose speed moves by ±30 % within minutes, timing a version after the
other (tools/bench.py, even alternating fresh processes) cannot resolve a 5-10 % change. Here the
two versions run *at the same time*, one single-threaded process each pinned to its own core,
the cores swapped every round: both see the same moment of the machine, and the ratio new ÷ base
of each round is steady to a few percent where the times themselves move by tens (session 30:
an A/A run — the same tree twice — gave 0.93-1.00; BENCHMARKS.md, "The CPU step by source line").

    python3 tools/cpu_ab.py --base /tmp/base_tree [--new .] [--scene point_mass_moving]
                            [--horizon 20] [--rounds 5]

`--base` and `--new` are checkouts (`git archive REV | tar -x -C DIR` makes one). Both compile
first (a one-step solve each, untimed); then each round solves the bundled scene once to warm up
and three times more, and keeps the fastest. Prints one JSON line a round and a summary (the median ratio, its
range, whether V(·, 0) of the two is the same bit for bit). Needs two cores it may pin
(os.sched_setaffinity); imports numpy, warp and the checkouts' gbe_warp only."""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

#: What each pinned process runs: a warm-up solve, then the fastest of three, and a digest of V(·, 0).
CHILD = """
import hashlib, sys, time
import warp as wp
wp.config.quiet = True
from gbe_warp.scene import load_scene
from gbe_warp.solver import solve
problem = load_scene(sys.argv[1], horizon=int(sys.argv[2]))
solution = solve(problem, device="cpu", keep="final", threads=1)
best = float("inf")
for _ in range(3):
    start = time.perf_counter()
    solution = solve(problem, device="cpu", keep="final", threads=1)
    best = min(best, time.perf_counter() - start)
print(best, hashlib.sha256(solution.value(0).tobytes()).hexdigest()[:16])
"""


def run_pair(trees: dict[str, Path], cores: dict[str, int], scene: Path, horizon: int) -> dict:
    """Both trees at once, each on its core; {name: (seconds, digest)}."""
    procs = {}
    for name, tree in trees.items():
        env = {**os.environ, "PYTHONPATH": str(tree)}
        procs[name] = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(scene), str(horizon)], cwd=tree, env=env, text=True,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            preexec_fn=lambda core=cores[name]: os.sched_setaffinity(0, {core}))
    results = {}
    for name, proc in procs.items():
        out, err = proc.communicate()
        if proc.returncode != 0:
            sys.exit(f"cpu_ab: the {name} tree ({trees[name]}) failed: {err.strip().splitlines()[-1:]}")
        seconds, digest = out.split()[-2:]
        results[name] = (float(seconds), digest)
    return results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, type=Path, help="the checkout to compare against")
    ap.add_argument("--new", default=Path("."), type=Path, help="the checkout with the change (default: here)")
    ap.add_argument("--scene", default="point_mass_moving", help="a bundled scene's name")
    ap.add_argument("--horizon", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    trees = {"base": args.base.resolve(), "new": args.new.resolve()}
    for name, tree in trees.items():
        if not (tree / "gbe_warp" / "__init__.py").is_file():
            sys.exit(f"cpu_ab: --{name} {tree} is not a checkout (no gbe_warp/__init__.py)")
    scene = trees["new"] / "scenes" / f"{args.scene}.toml"
    if not scene.is_file():
        sys.exit(f"cpu_ab: no bundled scene {args.scene!r} ({scene})")
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        sys.exit("cpu_ab: needs two cores to pin the versions to (this process may use one)")
    if args.rounds < 1 or args.horizon < 1:
        sys.exit("cpu_ab: --rounds and --horizon must be at least 1")
    run_pair(trees, {"base": cores[0], "new": cores[1]}, scene, 1)  # compiles both, untimed
    ratios, same = [], True
    for r in range(args.rounds):
        pinned = {"base": cores[r % 2], "new": cores[(r + 1) % 2]}
        res = run_pair(trees, pinned, scene, args.horizon)
        ratio = res["new"][0] / res["base"][0]
        ratios.append(ratio)
        same = same and res["new"][1] == res["base"][1]
        print(json.dumps({"round": r + 1, "base_s": round(res["base"][0], 4), "new_s": round(res["new"][0], 4),
                          "ratio": round(ratio, 3), "cores": pinned, "same_values": res["new"][1] == res["base"][1]}),
              flush=True)
    print(json.dumps({"scene": args.scene, "horizon": args.horizon, "rounds": args.rounds,
                      "ratio_median": round(statistics.median(ratios), 3),
                      "ratio_range": [round(min(ratios), 3), round(max(ratios), 3)],
                      "same_values_every_round": same}))


if __name__ == "__main__":
    main()
