"""The peers' cases: tools/peers loaded by file path, each peer set up, warmed up and timed.

The peers folder becomes the package `gbe_bench_peers` (a name that clashes with nothing), so
`--peers-dir` can point at any copy of it."""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
import time
from pathlib import Path

from .records import enough, finish_timing

PEERS = ("torch_eager", "torch_compile", "torch_sparse", "jax_scan")
PACKAGE = "gbe_bench_peers"


def default_peers_dir() -> Path | None:
    """$GBE_WARP_PEERS, else tools/peers beside this harness (None when it is not there)."""
    env = os.environ.get("GBE_WARP_PEERS")
    if env:
        return Path(env)
    here = Path(__file__).resolve().parent.parent / "peers"
    return here if (here / "__init__.py").is_file() else None


def load_peers(peers_dir: Path | str | None = None):
    """The peers folder as the package `gbe_bench_peers` (loaded once per process)."""
    if PACKAGE in sys.modules:
        return sys.modules[PACKAGE]
    peers_dir = Path(peers_dir) if peers_dir else default_peers_dir()
    if peers_dir is None or not (peers_dir / "__init__.py").is_file():
        raise ImportError("the peers (tools/peers) were not found: run from a source checkout or pass --peers-dir")
    spec = importlib.util.spec_from_file_location(
        PACKAGE, peers_dir / "__init__.py", submodule_search_locations=[str(peers_dir)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[PACKAGE] = module
    spec.loader.exec_module(module)
    return module


def load_peer(name: str, peers_dir: Path | str | None = None):
    """One module of the peers package (`torch_eager`, `common`, …)."""
    load_peers(peers_dir)
    return importlib.import_module(f"{PACKAGE}.{name}")


def run_peer(record: dict, problem, solver: str, device: str, repeats: int, budget_s: float | None,
             peers_dir=None, chunk: int | None = None):
    """Set up, warm up and time one peer; fill `record`; return V(·, 0) shaped like the grid, or
    None when the peer is unavailable, does not support the problem or would not fit."""
    module = load_peer(solver, peers_dir)
    reason = module.unavailable()
    if reason:
        record["status"], record["message"] = "unavailable", reason
        return None
    common = load_peer("common", peers_dir)
    try:
        peer_problem = common.PeerProblem.from_problem(problem)
    except NotImplementedError as exc:
        record["status"], record["message"] = "unsupported", str(exc)
        return None
    message = module.memory_check(peer_problem, device)
    if message:
        record["status"], record["message"] = "OOM", message
        return None
    record["versions"] = framework_versions(solver)
    record["device_name"] = framework_device_name(solver, device)
    peer = module.Peer(peer_problem, device) if chunk is None else module.Peer(peer_problem, device, chunk=chunk)
    record["setup_s"] = float(peer.setup_s)
    record["notes"] = getattr(peer, "notes", "")
    started = time.perf_counter()
    value = peer.sweep()
    peer.synchronize()
    record["warmup_s"] = time.perf_counter() - started
    sweeps = []
    timed = time.perf_counter()
    while not enough(time.perf_counter() - timed, sweeps, repeats, budget_s):
        value = None
        peer.synchronize()
        started = time.perf_counter()
        value = peer.sweep()
        peer.synchronize()
        sweeps.append(time.perf_counter() - started)
    finish_timing(record, sweeps)
    record["peak_bytes"] = peer.peak_bytes()
    if record["peak_bytes"] is not None:
        record["peak_source"] = "XLA peak_bytes_in_use (process)" if solver == "jax_scan" else "torch max_memory_allocated"
    result = peer.to_numpy(value).reshape(problem.grid.shape)
    del peer, value
    return result


def framework_versions(solver: str) -> dict:
    if solver.startswith("torch"):
        import torch

        return {"torch": torch.__version__}
    if solver.startswith("jax"):
        import jax

        return {"jax": jax.__version__}
    return {}


def framework_device_name(solver: str, device: str) -> str | None:
    """The card's name as the peer's framework reports it (only a label: None on any failure)."""
    try:
        if solver.startswith("torch"):
            import torch

            return torch.cuda.get_device_name(torch.device(device)) if device.startswith("cuda") else "cpu"
        if solver.startswith("jax"):
            return str(load_peer("jax_scan").jax_device(device).device_kind)
    except Exception:  # noqa: BLE001 - a name is only a label
        return None
    return None


def release(solver: str) -> None:
    """Give the memory of a finished case back (torch keeps a cache of its own)."""
    import gc

    gc.collect()
    if solver.startswith("torch") and "torch" in sys.modules:
        torch = sys.modules["torch"]
        if torch.cuda.is_available():
            torch.cuda.empty_cache()
