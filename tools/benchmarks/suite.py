"""The whole table: every (workload, solver) case, the engine first in each workload so that
the peers are compared with its V(·, 0); speed-ups; the smoke check's failures."""

from __future__ import annotations

import os
import tempfile
import time
from typing import Callable, Sequence

from .cases import ENGINE, SOLVERS, run_case
from .isolation import run_isolated
from .peers import default_peers_dir
from .records import new_record
from .report import format_seconds, status_text
from .workloads import WORKLOAD_GROUPS, WORKLOADS, size_text


def parse_list(text: str | Sequence[str] | None, known: Sequence[str], groups: dict | None = None,
               what: str = "item") -> list[str]:
    """Comma-separated names (or group names, or 'all') to a list without repeats; None: all."""
    if text is None:
        return list(groups["all"] if groups else known)
    items = text.split(",") if isinstance(text, str) else list(text)
    out: list[str] = []
    for item in (i.strip() for i in items):
        if not item:
            continue
        if groups and item in groups:
            out.extend(groups[item])
        elif item == "all":
            out.extend(known)
        elif item in known:
            out.append(item)
        else:
            raise ValueError(f"unknown {what} {item!r}; expected one of {', '.join(list(known) + list(groups or ()))}")
    return list(dict.fromkeys(out))


def run_benchmarks(workloads: Sequence[str] | str | None = None, solvers: Sequence[str] | str | None = None,
                   device: str = "cpu", repeats: int = 5, smoke: bool = False, horizon: int | None = None,
                   isolate: bool | None = None, case_timeout: float | None = None, budget_s: float | None = None,
                   deadline_s: float | None = None, peers_dir=None, progress: Callable[[str], None] | None = None,
                   echo_logs: bool = False, tolerance: float = 1e-4) -> list[dict]:
    """Run every (workload, solver) case and return one record per case (records.new_record
    lists the keys). `isolate` (default: on for CUDA devices) runs each case in its own
    process; `case_timeout` kills a case after that many seconds; `budget_s` stops repeating a
    case once its timed runs took that long (at least one run); `deadline_s` skips the cases
    that would start after that many seconds."""
    workloads = parse_list(workloads, tuple(WORKLOADS), WORKLOAD_GROUPS, "workload")
    solvers = parse_list(solvers, SOLVERS, None, "solver")
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    if isolate is None:
        isolate = str(device).startswith("cuda")
    if not peers_dir:
        peers_dir = default_peers_dir()
    peers_dir = str(peers_dir) if peers_dir else None
    solvers = sorted(solvers, key=SOLVERS.index)
    say = progress or (lambda line: None)
    records: list[dict] = []
    started = time.perf_counter()
    total = len(workloads) * len(solvers)
    with tempfile.TemporaryDirectory(prefix="gbe-bench-") as workdir:
        for w in workloads:
            reference = None
            reference_path = os.path.join(workdir, f"{w}.engine.npy")
            for s in solvers:
                index = len(records) + 1
                problem = WORKLOADS[w].problem(smoke, horizon)
                if deadline_s is not None and time.perf_counter() - started > deadline_s:
                    record = new_record(w, s, problem, device)
                    record["status"], record["message"] = "skipped", f"past the {deadline_s:g} s deadline"
                    records.append(record)
                    say(f"[{index}/{total}] {w} · {s}: skipped (deadline)")
                    continue
                say(f"[{index}/{total}] {w} ({size_text(problem)}) · {s} …")
                case_started = time.perf_counter()
                if isolate:
                    spec = {"workload": w, "solver": s, "device": device, "repeats": repeats, "smoke": smoke,
                            "horizon": horizon, "budget_s": budget_s, "peers_dir": peers_dir, "tolerance": tolerance,
                            "reference": reference_path if s != ENGINE else None,
                            "value_out": reference_path if s == ENGINE and len(solvers) > 1 else None}
                    record = run_isolated(spec, workdir, case_timeout, echo_logs)
                else:
                    record, value = run_case(w, s, device, repeats, smoke, horizon, reference, budget_s, peers_dir,
                                             tolerance=tolerance)
                    if s == ENGINE:
                        reference = value
                record["case_s"] = time.perf_counter() - case_started
                records.append(record)
                say(f"    {status_text(record)}; {format_seconds(record.get('sweep_s'))} per sweep"
                    f" ({record['case_s']:.1f} s in all)")
    fill_speedups(records)
    return records


def fill_speedups(records: list[dict]) -> None:
    """Each peer's `speedup`: its sweep over the engine's on the same workload."""
    engine = {r["workload"]: r["sweep_s"] for r in records if r["solver"] == ENGINE and r.get("sweep_s")}
    for r in records:
        if r["solver"] != ENGINE and r.get("sweep_s") and engine.get(r["workload"]):
            r["speedup"] = r["sweep_s"] / engine[r["workload"]]


def failures(records: Sequence[dict], tolerance: float = 1e-4, allow_missing: bool = False) -> list[str]:
    """Why the smoke check fails: cases that errored, peers whose V(·, 0) disagrees with the
    engine or was compared with nothing, and — unless `allow_missing` — peers that could not run
    (a check that compares nothing must not pass)."""
    out = []
    compared = 0
    for r in records:
        name = f"{r['workload']} · {r['solver']}"
        if r["status"] in ("error", "timeout"):
            out.append(f"{name}: {r['status']}: {r['message']}")
        elif r["status"] == "unavailable" and not allow_missing:
            out.append(f"{name}: not compared, the peer is unavailable ({r['message']}); install it, or pass "
                       "--allow-missing")
        elif r["status"] == "ok" and r["solver"] != ENGINE:
            if r["max_abs_dv"] is None:
                out.append(f"{name}: ran, but there was no engine result to compare it with")
                continue
            compared += 1
            if r["max_abs_dv"] > tolerance or r["mask_mismatch"]:
                out.append(f"{name}: disagrees with the engine: max |ΔV| = {r['max_abs_dv']:.3g}, "
                           f"{r['mask_mismatch']} infeasible-mask mismatches")
    if not compared and not out and any(r["solver"] != ENGINE for r in records) and not allow_missing:
        out.append("no peer was compared with the engine")
    return out
