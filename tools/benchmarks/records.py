"""A case's record — one row of the table — its timing rule, and its agreement with the engine.

A record is a plain dict (JSON as it is): times in seconds, memory in bytes."""

from __future__ import annotations

import statistics
from typing import Sequence

import numpy as np

from .workloads import pairs, size_text

#: Words in an exception's text that mean the device (or host) ran out of memory.
OOM_MARKERS = ("RESOURCE_EXHAUSTED", "out of memory", "Out of memory", "OUT_OF_MEMORY", "cudaErrorMemoryAllocation",
               "CUBLAS_STATUS_ALLOC_FAILED", "Failed to allocate")


def new_record(workload: str, solver: str, problem, device: str) -> dict:
    """The record of a case before it runs: sizes filled in, every measurement None."""
    return {
        "workload": workload,
        "solver": solver,
        "status": "ok",
        "message": "",
        "size": size_text(problem),
        "nodes": problem.grid.size,
        "inputs": problem.input_count,
        "horizon": problem.horizon,
        "pairs": pairs(problem),
        "device": device,
        "device_name": None,
        "runs": 0,
        "sweep_s": None,
        "sweep_s_runs": [],
        "step_ms": None,
        "pairs_per_s": None,
        "wall_s": None,
        "setup_s": None,
        "warmup_s": None,
        "peak_bytes": None,
        "peak_source": None,
        "max_abs_dv": None,
        "mask_mismatch": None,
        "speedup": None,
        "plan": None,
        "notes": "",
        "versions": {},
    }


def enough(elapsed: float, runs: Sequence[float], repeats: int, budget_s: float | None) -> bool:
    """Stop after `repeats` runs, or (with a budget) before a run that would end past it."""
    if len(runs) >= repeats:
        return True
    if budget_s is None or not runs:
        return False
    return elapsed + float(np.median(runs)) > budget_s


def finish_timing(record: dict, sweeps: list[float], walls: list[float] | None = None) -> None:
    """Medians of the timed runs into `record`: sweep, per step, pairs per second, wall."""
    record["runs"] = len(sweeps)
    record["sweep_s_runs"] = [float(s) for s in sweeps]
    if sweeps:
        median = float(statistics.median(sweeps))
        record["sweep_s"] = median
        record["step_ms"] = 1e3 * median / record["horizon"]
        record["pairs_per_s"] = record["pairs"] / median if median > 0 else None
        record["wall_s"] = float(statistics.median(walls)) if walls else median


def agreement(value: np.ndarray, reference: np.ndarray, infeasible: float,
              tolerance: float = 1e-4) -> tuple[float | None, int]:
    """(max |ΔV| over entries finite in both, number of infeasible-mask mismatches): nodes where
    one solver holds the infeasible value (±inf, or the cap T of min_time to 1e-6 relative) and
    the other does not, beyond `tolerance` relative to the cap (values a float32 rounding below
    the cap are dense, so an exact comparison at the cap would count rounding as disagreement; and
    rounding is relative: 50 steps of Dubins put JAX's 49.99982 beside the engine's cap 50)."""
    dtype = np.float64 if np.size(value) <= 1 << 26 else np.float32  # float32 differences of 10⁹ values
    value = np.asarray(value, dtype=dtype)
    reference = np.asarray(reference, dtype=dtype)
    if value.shape != reference.shape:
        return None, int(max(value.size, reference.size))

    def at_cap(v):
        out = ~np.isfinite(v)
        if np.isfinite(infeasible):
            out |= v >= infeasible - 1e-6 * max(1.0, abs(infeasible))
        return out

    both = np.isfinite(value) & np.isfinite(reference)
    diff = np.zeros(value.shape, dtype=value.dtype)
    np.subtract(value, reference, out=diff, where=both)
    np.abs(diff, out=diff)
    dv = float(diff.max()) if np.any(both) else 0.0
    scale = max(1.0, abs(infeasible)) if np.isfinite(infeasible) else 1.0
    close = both & (diff <= tolerance * scale)
    return dv, int(np.count_nonzero((at_cap(value) != at_cap(reference)) & ~close))


def is_out_of_memory(exc: BaseException) -> bool:
    """Whether `exc` says that memory ran out (ours, torch's, XLA's or CUDA's words for it)."""
    import gbe_warp as gbe

    if isinstance(exc, (MemoryError, gbe.MemoryBudgetError)):
        return True
    if "OutOfMemory" in type(exc).__name__:
        return True
    text = str(exc)
    return any(marker in text for marker in OOM_MARKERS)


def short_message(exc: BaseException, limit: int = 160) -> str:
    """An exception's text on one line, at most `limit` characters."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    text = text.replace("out of memory: ", "")
    return text if len(text) <= limit else text[: limit - 1] + "…"
