"""Run by tests/test_mpi.py under `mpiexec -n R`: each case of _distributed_cases.py solved over
the MPI ranks and, on rank 0, by one process; rank 0 prints one JSON line per case with what
differs (nothing, when the solves agree bit for bit). `--hang-rank K`: rank K never joins (the
others must time out and end the job)."""

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _distributed_cases import CASES, same_solution  # noqa: E402
from mpi4py import MPI  # noqa: E402

import gbe_warp as gbe  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("cases", nargs="*")
    parser.add_argument("--hang-rank", type=int)
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    if args.hang_rank is not None:
        if comm.Get_rank() == args.hang_rank:
            time.sleep(600)
            return 0
        return _solve_alone(comm)
    for name in args.cases:
        problem = CASES[name]()
        many = gbe.solve(problem, device="cpu", comm=comm, threads=1)
        if comm.Get_rank() == 0:
            one = gbe.solve(problem, device="cpu", threads=1)
            print(json.dumps({"case": name, "ranks": many.timings["ranks"], "diffs": same_solution(one, many),
                              "halo_layers": many.timings["halo_layers"],
                              "halo_bytes_per_step": many.timings["halo_bytes_per_step"]}), flush=True)
    return 0


def _solve_alone(comm) -> int:
    """The CLI's handling of a distributed error: the timed-out rank says so in one line and aborts."""
    from gbe_warp.cli import _mpi_error

    try:
        gbe.solve(CASES["drift_line"](), device="cpu", comm=comm)
    except gbe.GbeError as exc:
        _mpi_error(exc)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
