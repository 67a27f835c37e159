#!/usr/bin/env python3
"""How evenly a CPU step's pieces share the work (issue 16, item 4), measured on any machine:
every piece of every launch the pool would run on `--threads` threads, timed one after another on
one core, then the pool's schedule (threads claim pieces in order from one counter) replayed on
those times for `--threads` threads.

Run 6 timed 5.7× (Dubins) and 6.3× (point mass) on 16 cores against the 11.2× the issue asks.
A piece's hand-off is ≈ 10 µs (BENCHMARKS.md, session 31), so what else is lost is the cores'
own slow-down (shared caches, clocks, hyper-threads) or the wait for the last piece. This tool
measures the second without 16 cores: `balance` = ideal (total ÷ threads) ÷ the replayed
makespan, per step summed; 1.0 means no thread waits.

    python3 tools/cpu_balance.py [--only dubins,point_mass,point_mass_moving] [--horizon 5]
                                 [--threads 16] [--pieces 4,8]

Prints one JSON line per scene and pieces-per-thread: total piece seconds, the replayed
makespan, `balance`, and the predicted speed-up (balance × threads, hand-offs and the cores'
slow-down left out). Imports only numpy, warp and gbe_warp."""

from __future__ import annotations

import argparse
import heapq
import json
import time
from pathlib import Path

import gbe_warp as gbe
import gbe_warp.sweep as sweep_module
from gbe_warp.launch_pool import LaunchPool

SCENES = Path(__file__).resolve().parent.parent / "scenes"
HAND_OFF_S = 10e-6  # a piece's Python cost under the GIL (BENCHMARKS.md, session 31)


def makespan(times: list[float], threads: int, hand_off: float = HAND_OFF_S) -> float:
    """The pool's schedule on these piece times: each thread, when free, claims the next piece."""
    free = [0.0] * threads
    heapq.heapify(free)
    for seconds in times:
        heapq.heappush(free, heapq.heappop(free) + seconds + hand_off)
    return max(free)


def timed_pieces(problem, threads: int):
    """(kernel name, its pieces' seconds) for every pooled launch of one solve on `threads`
    threads, the pieces run one after another on the calling thread; and the solution."""
    calls: list[tuple[str, list[float]]] = []
    original = LaunchPool.run

    def serial(self, kernel, inputs, pieces):
        launches = self._launches(kernel, inputs, [p for p in pieces if p[1] > p[0]])
        seconds = []
        for launch in launches:
            start = time.perf_counter()
            launch.launch()
            seconds.append(time.perf_counter() - start)
        calls.append((kernel.key, seconds))

    LaunchPool.run = serial
    try:
        solution = gbe.solve(problem, device="cpu", keep="final", threads=threads)
    finally:
        LaunchPool.run = original
    return calls, solution


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="dubins,point_mass,point_mass_moving")
    ap.add_argument("--horizon", type=int, default=5)
    ap.add_argument("--threads", type=int, default=16)
    ap.add_argument("--pieces", default="4", help="pieces a thread (sweep.SLABS_PER_THREAD), e.g. 4,8,16")
    args = ap.parse_args()
    default = sweep_module.SLABS_PER_THREAD
    for name in args.only.split(","):
        problem = gbe.load_scene(SCENES / f"{name}.toml", horizon=args.horizon)
        gbe.solve(problem.with_horizon(1), device="cpu", keep="final", threads=1)  # compile
        for pieces in (int(p) for p in args.pieces.split(",")):
            sweep_module.SLABS_PER_THREAD = pieces
            try:
                calls, _ = timed_pieces(problem, args.threads)
            finally:
                sweep_module.SLABS_PER_THREAD = default
            total = sum(sum(s) for _, s in calls)
            span = sum(makespan(s, args.threads) for _, s in calls)
            steps = [s for key, s in calls if "step" in key]
            worst = max((max(s) / (sum(s) / len(s)) for s in steps), default=0.0)
            print(json.dumps({"scene": name, "horizon": args.horizon, "threads": args.threads,
                              "pieces_per_thread": pieces, "launches": len(calls), "total_s": round(total, 4),
                              "makespan_s": round(span, 4), "balance": round(total / args.threads / span, 3),
                              "predicted_speedup": round(total / span, 2),
                              "step_worst_piece_over_mean": round(worst, 2)}), flush=True)


if __name__ == "__main__":
    main()
