"""`torch.compile` peer: the torch_eager step (tools/peers/torch_eager.py), compiled.

The whole step — next states, obstacle tests, the 2^n-corner gather, the weighted sums
renormalised over the corners that hold a value, the minimum over inputs and the min_time
rules — is one function handed to `torch.compile` (Inductor, default mode, static shapes).
Per-step data (time, obstacle tables at t+1, node masks) are tensor arguments of equal shapes,
so the T calls of a sweep share one compiled graph. The first sweep compiles (reported as the
warm-up time, not in the timed runs)."""

from __future__ import annotations

import time

from .common import PeerProblem
from .torch_eager import TorchMinTime, TorchPeer, plan_chunk
from .torch_eager import memory_check as _eager_memory_check
from .torch_eager import unavailable as _torch_unavailable

NAME = "torch_compile"


def unavailable() -> str | None:
    reason = _torch_unavailable()
    if reason:
        return reason
    import torch

    if not hasattr(torch, "compile"):
        return f"torch {torch.__version__} has no torch.compile"
    return None


def memory_check(problem: PeerProblem, device: str) -> str | None:
    return _eager_memory_check(problem, device)


class Peer(TorchPeer):
    def __init__(self, problem: PeerProblem, device: str, chunk: int | None = None, mode: str | None = None):
        super().__init__(device)
        started = time.perf_counter()
        message = None
        if chunk is None:
            chunk, message = plan_chunk(problem, device)
        if chunk == 0:
            raise MemoryError(f"out of memory: {message}")
        self.problem, self.mode, self.chunk, self.retries = problem, mode, chunk, []
        self._build(chunk)
        self.synchronize()
        self.setup_s = time.perf_counter() - started

    def _build(self, chunk: int) -> None:
        torch = self.torch
        with torch.no_grad():
            self.solver = TorchMinTime(self.problem, self.device, chunk=chunk)
        dynamo = torch._dynamo.config
        for key in ("cache_size_limit", "recompile_limit", "accumulated_cache_size_limit"):
            if hasattr(dynamo, key):  # one compiled step per workload shape, several in one process
                setattr(dynamo, key, max(int(getattr(dynamo, key)), 64))
        self.solver.step_fn = torch.compile(self.solver.step, dynamic=False, fullgraph=True, mode=self.mode)
        self.chunk = chunk
        blocks = len(self.solver.input_blocks)
        self.notes = (f"inductor{'' if self.mode is None else ' ' + self.mode}; inputs in {blocks} "
                      f"block{'s' if blocks > 1 else ''} of {chunk}" + "".join(self.retries))

    def sweep(self):
        """The first sweep compiles. If a compiled kernel fails to launch (Inductor has failed on
        the full Dubins block with 'CUDA driver error: invalid argument'), a user would retry
        with smaller input blocks: so does this peer, and its notes say so."""
        while True:
            try:
                with self.torch.no_grad():
                    return self.solver.sweep()
            except RuntimeError as exc:
                if "CUDA" not in str(exc) or self.chunk <= 1 or len(self.retries) >= 4:
                    raise
                self.retries.append(f"; retried with {max(1, self.chunk // 2)} after: {str(exc).splitlines()[0][:60]}")
                self.torch._dynamo.reset()
                self._build(max(1, self.chunk // 2))
