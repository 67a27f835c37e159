#!/usr/bin/env python3
"""What the CPU launch pool itself costs a step (gbe_warp/launch_pool.py): `run` of one kernel over
64 pieces of 8 threads each — work too small to matter — with a step's argument changes (two arrays
swapped, a new t), on 2 and on every core's count of threads; microseconds a run, median of 5
batches of 400 runs. The step's own pieces cost this on top of their work, under the GIL.

    python3 tools/cpu_pool_overhead.py [--threads 2,16]
    PYTHONPATH=/tmp/base_tree python3 tools/cpu_pool_overhead.py     # another checkout's pool

BENCHMARKS.md, session 40: 580-690 -> 116-154 µs on 2 threads once the pieces were called at the
kernel's entry point. Imports numpy, warp and gbe_warp only."""

import argparse
import json
import os
import statistics
import time

import warp as wp

import gbe_warp
from gbe_warp.launch_pool import LaunchPool


@wp.struct
class Shift:
    by: float
    table: wp.array(dtype=wp.float32)


@wp.kernel
def piece_kernel(out: wp.array(dtype=wp.float32), value_in: wp.array(dtype=wp.float32),
                 policy: wp.array(dtype=wp.uint8), t: int, scale: float, shift: Shift, first: int):
    i = wp.tid() + first
    out[i] = value_in[i] + float(t) * scale + shift.by
    policy[i] = wp.uint8(t % 7)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", default=",".join(sorted({"2", str(os.cpu_count())}, key=int)))
    ap.add_argument("--pieces", type=int, default=64)
    args = ap.parse_args()
    wp.config.quiet = True
    wp.init()
    shift = Shift()
    shift.by = 0.5
    shift.table = wp.zeros(1, dtype=wp.float32, device="cpu")
    size = 8 * args.pieces
    values = [wp.zeros(size, dtype=wp.float32, device="cpu") for _ in range(2)]
    policy = wp.zeros(size, dtype=wp.uint8, device="cpu")
    pieces = [(8 * k, 8 * k + 8) for k in range(args.pieces)]
    rows = {}
    for threads in (int(t) for t in args.threads.split(",")):
        pool = LaunchPool(threads)
        step = lambda t: pool.run(piece_kernel, [values[t % 2], values[1 - t % 2], policy, t, 1.0, shift], pieces)
        for t in range(20):
            step(t)
        batches = []
        for _ in range(5):
            started = time.perf_counter()
            for t in range(400):
                step(t)
            batches.append((time.perf_counter() - started) / 400 * 1e6)
        pool.close()
        rows[threads] = round(statistics.median(batches), 1)
    print(json.dumps({"gbe_warp": os.path.dirname(gbe_warp.__file__), "pieces": args.pieces,
                      "us_per_run": rows}))


if __name__ == "__main__":
    main()
