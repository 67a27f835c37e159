"""One (workload, solver) case, run in this process: a failure is the case's status, never an
exception that stops the table."""

from __future__ import annotations

import traceback

import numpy as np

from . import engine, peers
from .records import agreement, is_out_of_memory, new_record, short_message
from .workloads import WORKLOADS

ENGINE = engine.NAME
SOLVERS = (ENGINE, *peers.PEERS)


def run_case(workload: str, solver: str, device: str = "cpu", repeats: int = 5, smoke: bool = False,
             horizon: int | None = None, reference: np.ndarray | None = None, budget_s: float | None = None,
             peers_dir=None, chunk: int | None = None, tolerance: float = 1e-4) -> tuple[dict, np.ndarray | None]:
    """(record, V(·, 0) or None). `reference` is the engine's V(·, 0) to compare a peer with;
    `chunk` forces a peer's inputs per block."""
    problem = WORKLOADS[workload].problem(smoke, horizon)
    record = new_record(workload, solver, problem, device)
    value = None
    try:
        if solver == ENGINE:
            value = engine.run_engine(record, problem, device, repeats, budget_s)
        else:
            value = peers.run_peer(record, problem, solver, device, repeats, budget_s, peers_dir, chunk)
    except Exception as exc:  # noqa: BLE001 - one failing case must not stop the table
        if is_out_of_memory(exc):
            record["status"], record["message"] = "OOM", short_message(exc)
        else:
            record["status"], record["message"] = "error", f"{type(exc).__name__}: {short_message(exc)}"
            record["traceback"] = traceback.format_exc(limit=8)
        value = None
    finally:
        peers.release(solver)
    if value is not None and reference is not None and solver != ENGINE:
        record["max_abs_dv"], record["mask_mismatch"] = agreement(value, reference, float(problem.horizon), tolerance)
    return record, value
