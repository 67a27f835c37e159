#!/usr/bin/env python3
"""CPU step threads (issue 16, item 4): sweep seconds of the bundled Dubins and point-mass scenes
on Warp's CPU backend for 1, 2, 4, … threads up to the cores this process may use, median of
`--repeats` solves after a warm-up, and whether V(·, 0) is bit-identical to one thread.

    python3 tools/cpu_threads.py [--horizon 5] [--repeats 3] [--only dubins,point_mass] [--trace]
                                 [--pieces 2,8,16] [--counts 1,16]

`--trace` times every launch inside the solves (the C call, from the launching thread) and adds
to each row where the threads' time goes: `busy_s` (launches' time summed over threads: if it
grows with the threads, the cores themselves slow down — shared caches, memory, hyper-threads,
clocks), `utilisation` (busy ÷ threads × sweep: the rest is hand-offs and waiting) and `lscpu`'s
cores and threads per core once. `--pieces` repeats the every-core row with that many pieces a
thread (sweep.SLABS_PER_THREAD, 4 by default): fewer hand-offs against a better balance.

Imports only numpy, warp and gbe_warp (it runs on the GPU machine's CPU cores too)."""

import argparse
import json
import os
import statistics
import subprocess
import time
from pathlib import Path

import numpy as np

import gbe_warp as gbe
import gbe_warp.sweep as sweep_module
from gbe_warp.sweep import cpu_threads

SCENES = Path(__file__).resolve().parent.parent / "scenes"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", default="dubins,point_mass")
    ap.add_argument("--trace", action="store_true", help="time each launch (see the docstring)")
    ap.add_argument("--pieces", default="", help="pieces a thread to try on every core, e.g. 2,8,16")
    ap.add_argument("--counts", default="", help="thread counts (default 1, 2, 4, … and every core), e.g. 1,16")
    args = ap.parse_args()
    cores = cpu_threads()
    busy = _trace_launches() if args.trace else None
    if args.trace:
        print(json.dumps({"lscpu": _lscpu()}), flush=True)
    counts = sorted({1, cores} | {2**k for k in range(1, 8) if 2**k < cores})
    if args.counts:
        counts = sorted({1} | {int(c) for c in args.counts.split(",")})  # 1: the speed-up's base
    default_pieces = sweep_module.SLABS_PER_THREAD
    for name in args.only.split(","):
        problem = gbe.load_scene(SCENES / f"{name}.toml", horizon=args.horizon)
        gbe.solve(problem.with_horizon(1), device="cpu", keep="final", threads=1)  # compile
        base, base_v = None, None
        runs = [(threads, default_pieces) for threads in counts]
        runs += [(cores, int(p)) for p in args.pieces.split(",") if p]
        for threads, pieces in runs:
            sweep_module.SLABS_PER_THREAD = pieces
            sweeps, busies, v = [], [], None
            for _ in range(args.repeats):
                if busy is not None:
                    busy.clear()
                solution = gbe.solve(problem, device="cpu", keep="final", threads=threads)
                sweeps.append(solution.timings["sweep_s"])
                if busy is not None:
                    busies.append(sum(busy))
                v = solution.value(0)
            sweep = statistics.median(sweeps)
            if base is None:
                base, base_v = sweep, v
            row = {"workload": name, "horizon": args.horizon, "threads": threads, "pieces": pieces, "cores": cores,
                   "cpu_count": os.cpu_count(), "sweep_s": round(sweep, 4),
                   "speedup": round(base / sweep, 2), "identical": bool(np.array_equal(v, base_v))}
            if busies:  # launches outside the sweep (compile, terminal) are in busy too: they are small
                row["busy_s"] = round(statistics.median(busies), 4)
                row["utilisation"] = round(row["busy_s"] / (threads * sweep), 3)
            print(json.dumps(row), flush=True)


def _trace_launches() -> list[float]:
    """Wrap wp.launch, wp.Launch.launch and the launch pool's direct calls of its pieces (sweep.py,
    launch_pool.py) so that each launch's seconds land in the returned list (list.append is atomic
    under the GIL); recording a launch is not one."""
    import warp as wp

    from gbe_warp import launch_pool

    busy, launch, replay, refresh = [], wp.launch, wp.Launch.launch, launch_pool._Direct.refresh

    def timed(*args, **kwargs):
        if kwargs.get("record_cmd"):
            return launch(*args, **kwargs)
        start = time.perf_counter()
        try:
            return launch(*args, **kwargs)
        finally:
            busy.append(time.perf_counter() - start)

    def timed_replay(self, *args, **kwargs):
        start = time.perf_counter()
        try:
            return replay(self, *args, **kwargs)
        finally:
            busy.append(time.perf_counter() - start)

    def timed_call(call):
        def piece():
            start = time.perf_counter()
            try:
                return call()
            finally:
                busy.append(time.perf_counter() - start)
        return piece

    def timed_refresh(self, launches):
        calls = refresh(self, launches)
        if getattr(self, "timed_calls", None) is None:  # the same calls every run: wrapped once
            self.timed_calls = [timed_call(call) for call in calls]
        return self.timed_calls

    wp.launch = timed
    wp.Launch.launch = timed_replay
    launch_pool._Direct.refresh = timed_refresh
    return busy


def _lscpu() -> dict:
    """Sockets, cores and threads per core, and the model, as lscpu reports them ({} without lscpu)."""
    try:
        text = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        return {}
    keys = ("Model name", "Socket(s)", "Core(s) per socket", "Thread(s) per core", "CPU(s)", "CPU max MHz",
            "L2 cache", "L3 cache", "NUMA node(s)")
    fields = dict(line.split(":", 1) for line in text.splitlines() if ":" in line)
    return {k: fields[k].strip() for k in keys if k in fields}


if __name__ == "__main__":
    main()
