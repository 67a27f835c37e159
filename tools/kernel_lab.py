"""What the kernel labs (tools/gpu_pm_lab.py, tools/gpu_dubins_lab.py) share: the engine's own
step on a bundled scene — V(·, t + 1), V(·, t), its argmin and its µs a step —, the combine of a
split variant's partial results, and the timing and checking of a lab's variants against the
engine, one JSON line each."""

from __future__ import annotations

import functools
import json
import statistics
import time
from typing import Callable

import numpy as np
import warp as wp

import gbe_warp as gbe

wp.set_module_options({"enable_backward": False})

#: kernels/objectives.py: what a min_time node without an admissible input holds.
DEAD_END = float(2**30)


@functools.cache
def combine_kernel(nodes: int):
    """Kernel `lab_combine`, one thread per node: the best of the node's `blocks` partial (value,
    input) pairs — ties to the lowest block, so to the lowest input — stored by the node's flag:
    1 inside an obstacle (no value), 2 in the target (V = t), 3 every next state blocked or no
    input admissible (a dead end), 0 the best."""

    @wp.kernel
    def lab_combine(partial_in: wp.array(dtype=wp.vec2), blocks: int, flags: wp.array(dtype=wp.int32), t: float,
                    value_out: wp.array(dtype=float), policy_out: wp.array(dtype=wp.int32)):
        i = wp.tid()
        best = partial_in[i]
        for b in range(1, blocks):
            p = partial_in[b * nodes + i]
            if p[0] < best[0]:
                best = p
        flag = flags[i]
        if flag == 1:
            value_out[i] = wp.inf
            policy_out[i] = -1
        elif flag == 2:
            value_out[i] = t
            policy_out[i] = -1
        elif flag == 3 or best[1] < 0.0:
            value_out[i] = DEAD_END
            policy_out[i] = -1
        else:
            value_out[i] = best[0]
            policy_out[i] = int(best[1])

    return lab_combine


def engine_step(problem, device, t: int, repeats: int, plan=None) -> dict:
    """The engine's V(·, t + 1) and V(·, t) as stored (not as reported: value() reports a node
    without a value as the cap), its argmin at t, and its µs a step (sweep_s / T, keep='final');
    `plan`: another of the engine's plans for the problem (gbe.plan_step with overrides)."""
    solution = gbe.solve(problem, device=str(device), keep="values", plan=plan)
    stored = solution.values.numpy().reshape(problem.horizon + 1, -1)  # V(·, s) for every s, as stored
    v_next, v_now = stored[t + 1], stored[t]
    policy = gbe.solve(problem, device=str(device), keep="policy", plan=plan).policy(t).reshape(-1).astype(np.int64)
    step_us = [1e6 * gbe.solve(problem, device=str(device), keep="final", plan=plan).timings["sweep_s"]
               / problem.horizon for _ in range(repeats)]
    return {"v_next": v_next, "v_now": v_now, "policy": policy, "step_us": statistics.median(step_us),
            "plan": str(solution.plan.kernel_key)}


def engine_plans(problem, device, t: int, repeats: int, engine: dict, overrides: dict) -> None:
    """The engine's step under each of `overrides` (name -> plan_step keyword arguments), one JSON
    line each: its µs a step and its V(·, t) and argmin against the default plan's (`engine`)."""
    for name, kwargs in overrides.items():
        try:
            other = engine_step(problem, device, t, repeats, gbe.plan_step(problem, str(device), **kwargs))
        except Exception as exc:  # a plan this problem or card refuses: the lab goes on
            print(json.dumps({"variant": name, "error": f"{type(exc).__name__}: {exc}"[:300]}), flush=True)
            continue
        v, v_engine = other["v_now"], engine["v_now"]
        both = np.isfinite(v) & np.isfinite(v_engine)
        print(json.dumps({"variant": name, "step_us": round(other["step_us"], 2), "plan": other["plan"],
                          "v_next_same": bool(np.array_equal(other["v_next"], engine["v_next"])),
                          "max_dv_vs_engine": float(np.max(np.abs(v[both] - v_engine[both]), initial=0.0)),
                          "finite_differs": int(np.sum(np.isfinite(v) != np.isfinite(v_engine))),
                          "policy_differs_vs_engine": int(np.sum(other["policy"] != engine["policy"]))}), flush=True)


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
