"""What the kernel labs (tools/gpu_pm_lab.py, tools/gpu_dubins_lab.py) share: the engine's own
step on a bundled scene — V(·, t + 1), V(·, t), its argmin and its µs a step — and the timing
and checking of a lab's variants against it, one JSON line each."""

from __future__ import annotations

import json
import statistics
import time
from typing import Callable

import numpy as np
import warp as wp

import gbe_warp as gbe


def engine_step(problem, device, t: int, repeats: int) -> dict:
    """The engine's V(·, t + 1) and V(·, t) as stored (not as reported: value() reports a node
    without a value as the cap), its argmin at t, and its µs a step (sweep_s / T, keep='final')."""
    solution = gbe.solve(problem, device=str(device), keep="values")
    v_next, v_now = (np.asarray(solution._slice(solution.values, s)).reshape(-1) for s in (t + 1, t))
    policy = gbe.solve(problem, device=str(device), keep="policy").policy(t).reshape(-1).astype(np.int64)
    step_us = [1e6 * gbe.solve(problem, device=str(device), keep="final").timings["sweep_s"] / problem.horizon
               for _ in range(repeats)]
    return {"v_next": v_next, "v_now": v_now, "policy": policy, "step_us": statistics.median(step_us),
            "plan": str(solution.plan.kernel_key)}


def time_and_check(device, variants: list[str], step: Callable[[str], None], value_out, policy_out, engine: dict,
                   searched: Callable[[np.ndarray], np.ndarray], launches: int, repeats: int,
                   extra: Callable[[str], dict] = lambda v: {}) -> None:
    """Each variant: one step (compiles; its V and argmin checked against the engine's and the
    first variant's), then its µs a step — the median of `repeats` replays of a CUDA graph of
    `launches` steps, or on the CPU of `repeats` single steps (for the checks, not for speed).
    `searched(V)`: the nodes whose argmin is compared (those that searched their inputs)."""
    v_engine = engine["v_now"]
    first_policy = None
    for variant in variants:
        try:
            step(variant)
            wp.synchronize_device(device)
        except Exception as exc:  # a variant the card cannot run (shared memory, say): the others still run
            print(json.dumps({"variant": variant, "error": f"{type(exc).__name__}: {exc}"[:300]}), flush=True)
            continue
        got, policy = value_out.numpy(), policy_out.numpy().astype(np.int64)
        both = np.isfinite(got) & np.isfinite(v_engine)
        first_policy = policy if first_policy is None else first_policy
        compared = searched(got)
        times = []
        if device.is_cuda:
            with wp.ScopedCapture(device=device) as capture:
                for _ in range(launches):
                    step(variant)
            for _ in range(repeats + 1):  # the first replay warms up
                started = time.perf_counter()
                wp.capture_launch(capture.graph)
                wp.synchronize_device(device)
                times.append(1e6 * (time.perf_counter() - started) / launches)
            times = times[1:]
        else:
            for _ in range(repeats):
                started = time.perf_counter()
                step(variant)
                wp.synchronize_device(device)
                times.append(1e6 * (time.perf_counter() - started))
        print(json.dumps({"variant": variant, "step_us": round(statistics.median(times), 2),
                          "max_dv_vs_engine": float(np.max(np.abs(got[both] - v_engine[both]), initial=0.0)),
                          "max_relative_dv": float(np.max(np.abs(got[both] - v_engine[both])
                                                          / np.maximum(1.0, np.abs(v_engine[both])), initial=0.0)),
                          "finite_differs": int(np.sum(np.isfinite(got) != np.isfinite(v_engine))),
                          "policy_differs_vs_engine": int(np.sum(policy[compared] != engine["policy"][compared])),
                          "policy_differs_vs_first": int(np.sum(policy != first_policy)), **extra(variant)}),
              flush=True)
