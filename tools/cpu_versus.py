#!/usr/bin/env python3
"""The engine against one peer in alternating rounds (issue 16, item 4): the ratio of their sweep
times when the machine's speed drifts.

tools/bench.py times each solver's runs back to back, so on a shared machine whose speed moves by
±35 % within minutes (BENCHMARKS.md) the engine and the peer may be timed in different hours of
it. Here both are set up and warmed up once, then timed in turns — engine, peer, engine, peer, … —
so every round's pair saw the same machine; the ratio is given per round (its median) and as the
lowest sweep of each over the rounds. V(·, 0) of the two is compared as tools/bench.py does.

    python3 tools/cpu_versus.py [--device cpu] [--peer jax_scan] [--workloads paper] [--rounds 7]
                                [--horizon T] [--smoke]

One JSON line per workload. Imports numpy, warp, gbe_warp and the peer's framework only."""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import gbe_warp as gbe  # noqa: E402
from benchmarks import WORKLOAD_GROUPS, WORKLOADS, agreement, load_peer, parse_list  # noqa: E402


def versus(name: str, peer_name: str, device: str, rounds: int, horizon: int | None = None,
           smoke: bool = False) -> dict:
    """One workload's rounds (`smoke`: its tiny size, for the tests)."""
    if rounds < 1:
        raise SystemExit(f"cpu_versus: --rounds must be at least 1, got {rounds}")
    import warp as wp

    wp.config.quiet = True
    problem = WORKLOADS[name].problem(smoke, horizon=horizon)
    plan = gbe.plan_step(problem, device)
    gbe.solve(problem.with_horizon(1), device=device, keep="final", plan=plan)  # compile
    module = load_peer(peer_name)
    reason = module.unavailable()
    if reason:
        raise SystemExit(f"cpu_versus: {peer_name} is unavailable: {reason}")
    peer = module.Peer(load_peer("common").PeerProblem.from_problem(problem), device)
    peer.sweep()
    peer.synchronize()  # the warm-up: the peer's compile
    engine_s, peer_s, value, peer_value = [], [], None, None
    for _ in range(rounds):
        solution = gbe.solve(problem, device=device, keep="final", plan=plan)
        engine_s.append(solution.timings["sweep_s"])
        value = solution.value(0)
        peer.synchronize()
        started = time.perf_counter()
        peer_value = peer.sweep()
        peer.synchronize()
        peer_s.append(time.perf_counter() - started)
    dv, mismatches = agreement(peer.to_numpy(peer_value).reshape(problem.grid.shape), value,
                               problem.objective.infeasible_value(problem.horizon))
    ratios = [p / e for e, p in zip(engine_s, peer_s)]
    return {"workload": name, "peer": peer_name, "device": device, "horizon": problem.horizon, "rounds": rounds,
            "threads": solution.timings.get("threads", 1), "plan": plan.describe(),
            "engine_s": [round(s, 4) for s in engine_s], "peer_s": [round(s, 4) for s in peer_s],
            "ratio_median": round(statistics.median(ratios), 2), "ratio_range": [round(min(ratios), 2),
                                                                                round(max(ratios), 2)],
            "ratio_of_lowest": round(min(peer_s) / min(engine_s), 2), "max_abs_dv": dv, "mask_mismatches": mismatches}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--peer", default="jax_scan")
    ap.add_argument("--workloads", default="paper")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--horizon", type=int, default=None, help="default: each workload's own")
    ap.add_argument("--smoke", action="store_true", help="the workloads' tiny sizes (a check, not a timing)")
    args = ap.parse_args()
    for name in parse_list(args.workloads, list(WORKLOADS), WORKLOAD_GROUPS, "workload"):
        print(json.dumps(versus(name, args.peer, args.device, args.rounds, args.horizon, args.smoke)), flush=True)


if __name__ == "__main__":
    main()
