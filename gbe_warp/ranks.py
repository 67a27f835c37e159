"""`Ranks`: the few things a distributed solve asks of MPI, over an mpi4py communicator — small
objects to every rank, arrays between ranks, an agreement on errors — each with a deadline, so
that a rank that died or hangs ends the job with one line instead of a hang.

Only point-to-point requests are used (mpi4py's `isend`/`irecv` for objects, `Isend`/`Irecv`
for arrays) and polled against the deadline; a blocking collective could not be timed out."""

from __future__ import annotations

import os
import time

import numpy as np

from .errors import GbeError, ProblemError, one_line

#: Seconds any one exchange may wait (a step's halo waits for the slowest rank's step): long
#: enough for a cold compile on another rank, short enough that a hung job ends.
DEFAULT_TIMEOUT_S = 1800.0

_TAG_OBJECTS, _TAG_ARRAYS = 70, 71


class DistributedError(GbeError, RuntimeError):
    """A distributed solve that cannot go on: a rank did not answer in time, or another rank failed."""

    def __init__(self, message: str, agreed: bool = False):
        super().__init__(one_line(message))
        #: Every rank of the job raised it (an error one rank met, reported to all by `agree`).
        self.agreed = agreed


def timeout_s(value: float | None = None) -> float:
    """The exchange deadline: `value`, else $GBE_MPI_TIMEOUT_S, else DEFAULT_TIMEOUT_S."""
    if value is None:
        env = os.environ.get("GBE_MPI_TIMEOUT_S", "").strip()
        try:
            value = float(env) if env else DEFAULT_TIMEOUT_S
        except ValueError:
            raise ProblemError("GBE_MPI_TIMEOUT_S", f"expected a number of seconds, got {env!r}") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
        raise ProblemError("timeout_s", f"must be a positive number of seconds, got {value!r}")
    return float(value)


class Ranks:
    """`comm` (an mpi4py communicator, or anything with its isend/irecv/Isend/Irecv methods) with
    a deadline of `timeout` seconds on every exchange."""

    def __init__(self, comm, timeout: float | None = None):
        for name in ("Get_rank", "Get_size", "isend", "irecv", "Isend", "Irecv"):
            if not callable(getattr(comm, name, None)):
                raise ProblemError("comm", f"expected an mpi4py communicator (e.g. MPI.COMM_WORLD), got "
                                           f"{type(comm).__name__} without {name}()")
        self.comm = comm
        self.rank = int(comm.Get_rank())
        self.size = int(comm.Get_size())
        self.timeout = timeout_s(timeout)
        #: MPI takes device (CUDA) memory as buffers: a GPU's halo goes without host staging.
        self.cuda_aware = cuda_aware(comm)

    def _wait(self, requests: list, what: str, peers: list[int]) -> list:
        """Poll `requests` until all are done, or raise naming the first peer still silent."""
        deadline = time.monotonic() + self.timeout
        results = [None] * len(requests)
        done = [False] * len(requests)
        pause = 1e-5
        while not all(done):
            progressed = False
            for i, request in enumerate(requests):
                if done[i]:
                    continue
                flag, message = request.test()  # (done, the object received or None)
                if flag:
                    done[i], results[i], progressed = True, message, True
            if all(done):
                break
            if time.monotonic() > deadline:
                silent = next(peers[i] for i in range(len(requests)) if not done[i])
                raise DistributedError(f"rank {self.rank}: no {what} from rank {silent} within {self.timeout:g} s "
                                       f"(it may have died or hung; $GBE_MPI_TIMEOUT_S sets the wait)")
            pause = 1e-5 if progressed else min(2e-3, pause * 2)
            time.sleep(pause)
        return results

    def allgather(self, value, what: str = "answer") -> list:
        """Every rank's `value` (small, picklable), in rank order. Each message also says whether
        its rank failed (`agree`): then every rank raises here, whichever gather it was at."""
        return self._gather(("ok", value), what, None)

    def agree(self, error: BaseException | None) -> None:
        """Raise on every rank when any rank met an error (its own, or the first rank's, named)."""
        self._gather(("ok", None) if error is None else ("error", str(error)), "error report", error)

    def _gather(self, message: tuple, what: str, error: BaseException | None) -> list:
        others = [r for r in range(self.size) if r != self.rank]
        sends = [self.comm.isend(message, dest=r, tag=_TAG_OBJECTS) for r in others]
        received = self._wait([self.comm.irecv(source=r, tag=_TAG_OBJECTS) for r in others], what, others)
        self._wait(sends, what + " receipt", others)
        out = dict(zip(others, received))
        out[self.rank] = message
        if error is not None:
            error.agreed = True
            raise error
        for rank in range(self.size):
            status, value = out[rank]
            if status == "error":
                raise DistributedError(f"rank {rank}: {value}", agreed=True)
        return [out[r][1] for r in range(self.size)]

    def root_first(self, build, what: str):
        """`build()` on rank 0, then on the others: Warp kernels compile once, on rank 0, and the
        others load them from Warp's cache; ranks that are threads of one process (tests) never
        build kernels at once (CPython's parser is not safe across threads). An error any rank
        meets is raised on every rank."""
        result = None
        for turn in (0, 1):
            error = None
            if (self.rank == 0) == (turn == 0):
                try:
                    result = build()
                except Exception as exc:  # noqa: BLE001 — reported to every rank by agree
                    error = exc
            self.agree(error)
        return result

    def exchange(self, sends: list[tuple[int, np.ndarray]], receives: list[tuple[int, np.ndarray]],
                 what: str) -> None:
        """Send each (rank, array) and fill each (rank, array) in place; messages between a pair
        match in list order. Arrays are contiguous host memory, or device arrays when
        `cuda_aware` (whose writer has synchronised its device)."""
        self.start_exchange(sends, receives, what)()

    def start_exchange(self, sends: list[tuple[int, np.ndarray]], receives: list[tuple[int, np.ndarray]],
                       what: str):
        """`exchange` posted now, finished by calling what it returns (work may run between:
        the buffers must stay untouched until then)."""
        requests = [self.comm.Irecv(buffer, source=source, tag=_TAG_ARRAYS) for source, buffer in receives]
        requests += [self.comm.Isend(buffer, dest=dest, tag=_TAG_ARRAYS) for dest, buffer in sends]
        peers = [source for source, _ in receives] + [dest for dest, _ in sends]
        return lambda: self._wait(requests, what, peers)

    def abort(self, code: int = 2) -> None:
        """End every rank of the job (after an error this rank reported)."""
        abort = getattr(self.comm, "Abort", None)
        if callable(abort):
            abort(code)


def cuda_aware(comm) -> bool:
    """Whether `comm` takes CUDA device memory as buffers: $GBE_MPI_CUDA_AWARE (1 or 0) if set,
    else a stand-in communicator's own `cuda_aware`, else what the MPI library in this process
    says (`MPIX_Query_cuda_support`, which MPICH and Open MPI export; False without it)."""
    env = os.environ.get("GBE_MPI_CUDA_AWARE", "").strip()
    if env:
        if env not in ("0", "1"):
            raise ProblemError("GBE_MPI_CUDA_AWARE", f"expected 1 or 0, got {env!r}")
        return env == "1"
    if hasattr(comm, "cuda_aware"):
        return bool(comm.cuda_aware)
    return bool(_mpi_cuda_support())


def _mpi_cuda_support() -> bool | None:
    """MPIX_Query_cuda_support() of the MPI library mpi4py loaded (mpi4py does not wrap it);
    None when no loaded MPI library exports it."""
    import ctypes

    try:
        with open("/proc/self/maps") as maps:
            libraries = sorted({line.split()[-1] for line in maps if "/libmpi" in line and ".so" in line})
        for path in libraries:
            query = getattr(ctypes.CDLL(path), "MPIX_Query_cuda_support", None)
            if query is not None:
                return bool(query())
    except (OSError, ValueError):  # no /proc (not Linux) or an unloadable library: stage through the host
        pass
    return None


def world():
    """mpi4py's COMM_WORLD when this process was started by mpiexec with more than one rank, else
    None (one process solves alone). Raises when mpiexec started several ranks but mpi4py is
    missing: each would otherwise solve the whole grid on its own."""
    size = launched_ranks()
    if size <= 1:
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        raise ProblemError("mpi", f"started by mpiexec with {size} ranks but mpi4py is not installed "
                                  "(pip install mpi4py mpich)") from None
    return MPI.COMM_WORLD if MPI.COMM_WORLD.Get_size() > 1 else None


def launched_ranks() -> int:
    """How many ranks mpiexec says this job has (MPICH, Open MPI, Slurm's PMI), 1 when none."""
    for key in ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE"):
        value = os.environ.get(key, "").strip()
        if value.isdigit():
            return int(value)
    return 1


def launched_rank() -> int:
    """This process's rank as mpiexec says (0 when it did not start this process)."""
    for key in ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK"):
        value = os.environ.get(key, "").strip()
        if value.isdigit():
            return int(value)
    return 0


def host_share(ranks: Ranks) -> tuple[int, int]:
    """(this rank's index among the ranks on its host, how many ranks its host runs): which GPU
    it takes, and how many of the host's cores are its own. From the ranks' host names, so it
    holds for any launcher."""
    import socket

    hosts = ranks.allgather(socket.gethostname(), "host name")
    mine = hosts[ranks.rank]
    return hosts[:ranks.rank].count(mine), hosts.count(mine)
