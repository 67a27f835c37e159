#!/usr/bin/env python3
"""How far N cores of this host can go at all (issue 16, item 4): N independent one-thread solves at
once, in N processes, against one alone — no hand-offs, no shared arrays, no waiting on a last
piece. The host's ceiling for a threaded solve of the same scene is N × t₁ / t_N (t: a solve's
sweep, median over the processes of each one's median); where it is below the target (0.7 × N),
the cores' slowing down with company (all-core clocks, shared caches and memory) is the limit,
not the engine's threads (tools/cpu_threads.py measures those on the same scenes).

    python3 tools/cpu_ceiling.py [--counts 1,2,4,8,16] [--only dubins,point_mass] [--horizon 5] [--repeats 3]

One JSON line per (scene, N): the per-solve sweep, the ceiling speed-up and its share of N. The
parent compiles each scene's kernels into Warp's cache first; the workers start together (a
shared start time) and run unpinned, as the engine's threads do. Imports only numpy, warp and
gbe_warp (it runs on the GPU machine's CPU cores too)."""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def worker(scene: str, horizon: int, repeats: int, start: float) -> None:
    import warp as wp

    import gbe_warp as gbe

    wp.config.quiet = True

    problem = gbe.load_scene(SCENES / f"{scene}.toml", horizon=horizon)
    gbe.solve(problem.with_horizon(1), device="cpu", keep="final", threads=1)  # load the cached kernels
    time.sleep(max(0.0, start - time.time()))
    sweeps = [gbe.solve(problem, device="cpu", keep="final", threads=1).timings["sweep_s"] for _ in range(repeats)]
    print(json.dumps({"sweep_s": statistics.median(sweeps)}), flush=True)


def together(scene: str, count: int, horizon: int, repeats: int) -> list[float]:
    """Each of `count` processes' median sweep, all started at one moment."""
    start = time.time() + 2.0 + 0.15 * count  # time for every process to import and load its kernels
    args = [sys.executable, __file__, "--worker", scene, "--horizon", str(horizon), "--repeats", str(repeats),
            "--start", repr(start)]
    procs = [subprocess.Popen(args, stdout=subprocess.PIPE, text=True, env=dict(os.environ, GBE_THREADS="1"))
             for _ in range(count)]
    sweeps = []
    for proc in procs:
        out, _ = proc.communicate()
        if proc.returncode != 0:
            raise SystemExit(f"cpu_ceiling: a worker failed ({proc.returncode})")
        sweeps.append(json.loads(out.strip().splitlines()[-1])["sweep_s"])
    return sweeps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--counts", default="", help="process counts (default 1, 2, 4, … and every core)")
    ap.add_argument("--only", default="dubins,point_mass")
    ap.add_argument("--horizon", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--start", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.worker, args.horizon, args.repeats, args.start)
        return
    cores = len(os.sched_getaffinity(0))
    counts = sorted({1, cores} | {2**k for k in range(1, 8) if 2**k < cores})
    if args.counts:
        counts = sorted({1} | {int(c) for c in args.counts.split(",")})
    import warp as wp

    import gbe_warp as gbe

    wp.config.quiet = True

    for scene in args.only.split(","):
        problem = gbe.load_scene(SCENES / f"{scene}.toml", horizon=args.horizon)
        gbe.solve(problem.with_horizon(1), device="cpu", keep="final", threads=1)  # compile once, for all
        alone = None
        for count in counts:
            sweeps = together(scene, count, args.horizon, args.repeats)
            sweep = statistics.median(sweeps)
            alone = sweep if alone is None else alone
            ceiling = count * alone / sweep
            print(json.dumps({"workload": scene, "horizon": args.horizon, "processes": count, "cores": cores,
                              "sweep_s": round(sweep, 4), "slowest_s": round(max(sweeps), 4),
                              "ceiling_speedup": round(ceiling, 2), "ceiling_share": round(ceiling / count, 3)}),
                  flush=True)


if __name__ == "__main__":
    main()
