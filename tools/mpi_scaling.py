"""Strong and weak scaling of a distributed solve on CPU ranks (issue 18, item 4). Run it as

    mpiexec -n R python3 tools/mpi_scaling.py --workload dubins --horizon 20 [--weak] [--overlap on|off|both]

R = 1 runs without MPI. Each rank steps on one thread (GBE_THREADS=1 unless set), so R ranks use
R cores; `--weak LAYERS` gives axis 0 LAYERS × R points (the same nodes per rank). Rank 0 prints one JSON line:
the sweep (the slowest rank's), the exchange's share, the halo, and that V matches a
one-process solve bit for bit (checked unless --no-check).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("GBE_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
from benchmarks import WORKLOADS  # noqa: E402

import gbe_warp as gbe  # noqa: E402
from gbe_warp.ranks import world  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workload", default="dubins", choices=[*WORKLOADS, "linear_7d"],
                        help="a benchmark workload, or linear_7d: tools/gpu_highdim.py's 7-D map (--points per axis)")
    parser.add_argument("--points", type=int, default=25, help="linear_7d: points per axis (25⁷ = 6.1e9 states)")
    parser.add_argument("--horizon", type=int, default=20)
    parser.add_argument("--weak", type=int, metavar="LAYERS", help="weak scaling: axis 0 has LAYERS × ranks points")
    parser.add_argument("--no-check", action="store_true")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--device", default="cpu", help="cpu, or auto: each rank the GPU of its local index")
    parser.add_argument("--overlap", choices=("on", "off", "both"), default="on",
                        help="exchange the halo while the interior is stepped; 'both' times each, in turns")
    args = parser.parse_args(argv)
    comm = world()
    ranks = 1 if comm is None else comm.Get_size()
    if args.workload == "linear_7d":  # beyond 2³¹ nodes: its result stays on the slabs
        from gpu_highdim import problem as linear_7d

        problem = linear_7d(args.points, args.horizon)
    else:
        problem = WORKLOADS[args.workload].problem(False, args.horizon)
    if args.weak:
        g = problem.grid
        problem = problem.replace(grid=gbe.Grid(g.lower, g.upper, (args.weak * ranks, *g.points[1:]), g.periodic,
                                                g.clamped))
    modes = {"on": [True], "off": [False], "both": [False, True]}[args.overlap]
    gbe.solve(problem, device=args.device, comm=comm, keep="final")  # compile (and warm the caches)
    runs = {mode: [] for mode in modes}
    for _ in range(args.repeats):  # the modes in turns, so drift hits each alike
        for mode in modes:
            runs[mode].append(gbe.solve(problem, device=args.device, comm=comm, keep="final", overlap=mode))
    if comm is not None and comm.Get_rank() != 0:
        return 0
    records = []
    for mode in modes:
        best = min(runs[mode], key=lambda s: s.timings["sweep_s"])
        record = {"workload": args.workload, "ranks": ranks, "weak": args.weak, "points": problem.grid.points,
                  "horizon": problem.horizon, "overlap": mode, "sweep_s": best.timings["sweep_s"],
                  "sweeps_s": [round(s.timings["sweep_s"], 4) for s in runs[mode]],
                  "exchange_s": best.timings.get("exchange_s", 0.0), "halo_layers": best.timings.get("halo_layers"),
                  "halo_bytes_per_step": best.timings.get("halo_bytes_per_step"), "cores": os.cpu_count(),
                  "device": best.device}
        if not args.no_check and ranks > 1:
            one = gbe.solve(problem, device=args.device, keep="final", plan=best.plan)
            record["bit_identical"] = bool(np.array_equal(one.values.numpy(), best.values.numpy()))
        records.append(record)
    for record in records:
        print(json.dumps(record), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
