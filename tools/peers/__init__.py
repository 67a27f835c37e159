"""Benchmark peers: the GBE sweep of docs/semantics.md written the way a strong user of another
framework would write it, for the benchmark harness (tools/benchmarks; `gbe-warp bench`) to time
against the engine.

Not part of the package and never imported by it at import time: the harness loads this folder
from the source checkout. Every peer module has the same small interface:

    NAME: str                                  the solver's name in the tables
    unavailable() -> str | None                why it cannot run here (framework missing), or None
    memory_check(problem, device) -> str|None  "needs X GiB, Y GiB free" when it cannot fit, else None
    Peer(problem, device)                      set-up (precomputation, compilation hooks); .setup_s
        .sweep() -> array                      the whole backward sweep; returns V(·, 0) on the device,
                                               as reported (min(V, T): past the horizon is the cap T)
        .synchronize()                         wait for the device
        .to_numpy(array) -> np.ndarray         V(·, 0) as float32, shaped like the grid
        .reset_peak() / .peak_bytes()          peak device memory (None where unknown)

`problem` is a `common.PeerProblem` (plain float32 numpy data made from a `gbe_warp.Problem`).
Only the `min_time` objective with the `dubins`, `integrator` and `linear` models is implemented:
that is what the benchmark workloads need. Inside a sweep obstacle nodes hold no value (+inf),
which the interpolation leaves out, renormalising the other corners' weights, and a dead end (no
admissible input, off the target) holds 2^30 steps (docs/semantics.md); only the returned
V(·, 0) reports every arrival past the horizon as the cap T, as `Solution.value(0)` does."""

PEERS = ("torch_eager", "torch_compile", "torch_sparse", "jax_scan")
