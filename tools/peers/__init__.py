"""Benchmark peers: the GBE sweep of docs/semantics.md written the way a strong user of another
framework would write it, for the benchmark harness (tools/benchmarks; `gbe-warp bench`) to time
against the engine.

Not part of the package and never imported by it at import time: the harness loads this folder
from the source checkout. Every peer module has the same small interface:

    NAME: str                                  the solver's name in the tables
    unavailable() -> str | None                why it cannot run here (framework missing), or None
    memory_check(problem, device) -> str|None  "needs X GiB, Y GiB free" when it cannot fit, else None
    Peer(problem, device)                      set-up (precomputation, compilation hooks); .setup_s
        .sweep() -> array                      the whole backward sweep; returns V(·, 0) on the device
        .synchronize()                         wait for the device
        .to_numpy(array) -> np.ndarray         V(·, 0) as float32, shaped like the grid
        .reset_peak() / .peak_bytes()          peak device memory (None where unknown)

`problem` is a `common.PeerProblem` (plain float32 numpy data made from a `gbe_warp.Problem`).
Only the `min_time` objective with the `dubins`, `integrator` and `linear` models is implemented:
that is what the benchmark workloads need."""

PEERS = ("torch_eager", "torch_compile", "torch_sparse", "jax_scan")
