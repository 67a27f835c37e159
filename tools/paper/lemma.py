"""Paper §4, Lemma 4.1: J = Σ_s c_s(u_s) + max_s d(x_s) is not monotonically backward separable.

T = 3, c0(u) = −u, c1(u) = u, c2(u) = −u/2, d(x) = x, f(x, u) = x + u, X_t = [0, h],
U = {−h, 0, h}, x(0) = 0. We

* enumerate the 27 input sequences: which are feasible, their costs, the unique optimum;
* show the principle of optimality fails: the optimum's tail from (x(2), 2) is not optimal there;
* force a backward decomposition on J, φ_t(x, u, z) = c_t(u) + max(d(x), z), φ_T(x) = d(x),
  and solve *that* GBE (NumPy and gbe-warp, which agree): it minimises a different function
  and returns an input sequence whose true cost is worse than the optimum;
* solve J correctly by state augmentation (x, m = running max), which is additive in the
  augmented state, again with gbe-warp.

Everything is linear in h; we use h = 1 and report multiples of h."""

from __future__ import annotations

import itertools
from typing import Callable

import numpy as np

H = 1.0
T = 3
COEFFICIENTS = (-1.0, 1.0, -0.5)  # c_t(u) = COEFFICIENTS[t] · u
U = (-H, 0.0, H)


def states_of(inputs) -> list[float]:
    x = [0.0]
    for u in inputs:
        x.append(x[-1] + u)
    return x


def feasible(inputs, x0: float = 0.0) -> bool:
    x = x0
    for u in inputs:
        x += u
        if not (0.0 <= x <= H):
            return False
    return 0.0 <= x0 <= H


def true_cost(inputs, x0: float = 0.0, t0: int = 0) -> float:
    """J_{t0} = Σ_{s ≥ t0} c_s(u_s) + max_{s ≥ t0} d(x_s)."""
    xs = [x0]
    for u in inputs:
        xs.append(xs[-1] + u)
    return sum(COEFFICIENTS[t0 + k] * u for k, u in enumerate(inputs)) + max(xs)


def forced_cost(inputs, x0: float = 0.0, t0: int = 0) -> float:
    """The composition of the forced maps: c_t0 + max(x_t0, c_t0+1 + max(x_t0+1, ... max(x_T-1, x_T)))."""
    xs = [x0]
    for u in inputs:
        xs.append(xs[-1] + u)
    z = xs[-1]
    for k in range(len(inputs) - 1, -1, -1):
        z = COEFFICIENTS[t0 + k] * inputs[k] + max(xs[k], z)
    return z


def enumerate_sequences(x0: float = 0.0, t0: int = 0) -> list[dict]:
    rows = []
    for seq in itertools.product(U, repeat=T - t0):
        ok = feasible(seq, x0)
        rows.append({"inputs": seq, "states": states_of(seq) if x0 == 0 else None, "feasible": ok,
                     "cost": true_cost(seq, x0, t0) if ok else None,
                     "forced": forced_cost(seq, x0, t0) if ok else None})
    return rows


def forced_gbe_numpy() -> dict:
    """The forced GBE on the reachable lattice {0, h} (exact; x + u stays on it)."""
    nodes = (0.0, H)
    V = {x: x for x in nodes}
    policy = []
    for t in range(T - 1, -1, -1):
        new, choice = {}, {}
        for x in nodes:
            best, arg = np.inf, None
            for u in U:
                y = x + u
                if not 0.0 <= y <= H:
                    continue
                c = COEFFICIENTS[t] * u + max(x, V[y])
                if c < best:
                    best, arg = c, u
            new[x], choice[x] = best, arg
        V = new
        policy.append(choice)
    policy.reverse()
    x, seq = 0.0, []
    for t in range(T):
        seq.append(policy[t][x])
        x += seq[-1]
    return {"value": V[0.0], "inputs": tuple(seq)}


def forced_gbe_warp(device: str = "cpu") -> dict:
    import gbe_warp as gbe

    from .funcs import lemma_forced_stage, lemma_forced_terminal

    problem = gbe.Problem(
        grid=gbe.Grid(lower=(0.0,), upper=(H,), points=(2,)),
        inputs=np.array(U)[:, None],
        dynamics=gbe.dynamics.integrator(1),
        objective=gbe.objectives.custom(lemma_forced_stage, lemma_forced_terminal, params=COEFFICIENTS),
        horizon=T,
        name="lemma-forced",
    )
    sol = gbe.solve(problem, device=device)
    tr = sol.rollout([[0.0]])[0]
    return {"value": float(sol.value(0)[0]), "inputs": tuple(float(u) for u in tr.inputs[:, 0])}


def augmented_warp(device: str = "cpu") -> dict:
    """J solved right: the state (x, m) with m the running max makes the cost additive."""
    import gbe_warp as gbe

    from .funcs import lemma_augmented_dynamics, lemma_augmented_stage, lemma_augmented_terminal

    problem = gbe.Problem(
        grid=gbe.Grid(lower=(0.0, 0.0), upper=(H, H), points=(2, 2)),
        inputs=np.array(U)[:, None],
        dynamics=gbe.dynamics.custom(lemma_augmented_dynamics, 2, 1, name="lemma_augmented"),
        objective=gbe.objectives.custom(lemma_augmented_stage, lemma_augmented_terminal, params=COEFFICIENTS),
        horizon=T,
        name="lemma-augmented",
    )
    sol = gbe.solve(problem, device=device)
    tr = sol.rollout([[0.0, 0.0]])[0]
    return {"value": float(sol.value(0)[0, 0]), "inputs": tuple(float(u) for u in tr.inputs[:, 0])}


def run(quick: bool = False, device: str = "cpu", log: Callable[[str], None] = print) -> dict:
    rows = enumerate_sequences()
    good = [r for r in rows if r["feasible"]]
    best_cost = min(r["cost"] for r in good)
    optima = [r for r in good if r["cost"] == best_cost]
    optimum = optima[0]
    # The principle of optimality at t = 2 along the optimum.
    x2, t2 = optimum["states"][2], 2
    tail_rows = enumerate_sequences(x2, t2)
    tail_good = [r for r in tail_rows if r["feasible"]]
    tail_best = min(r["cost"] for r in tail_good)
    tail_of_optimum = true_cost(optimum["inputs"][t2:], x2, t2)
    forced_np = forced_gbe_numpy()
    forced_engine = forced_gbe_warp(device)
    forced_min = min(r["forced"] for r in good)
    augmented = augmented_warp(device)
    out = {
        "h": H,
        "sequences": len(rows),
        "feasible": len(good),
        "table": [{"inputs": r["inputs"], "states": r["states"], "cost": r["cost"], "forced": r["forced"]} for r in good],
        "optimum": {"inputs": optimum["inputs"], "states": optimum["states"], "cost": best_cost},
        "unique": len(optima) == 1,
        "tail": {"x": x2, "t": t2, "candidates": [{"inputs": r["inputs"], "cost": r["cost"]} for r in tail_good],
                 "best": tail_best, "optimum_tail_cost": tail_of_optimum,
                 "violated": tail_of_optimum > tail_best},
        "forced_numpy": forced_np,
        "forced_warp": forced_engine,
        "forced_enumerated_min": forced_min,
        "forced_true_cost": true_cost(forced_engine["inputs"]),
        "augmented_warp": augmented,
    }
    log(f"  lemma: optimum {optimum['inputs']} cost {best_cost:g}h; forced GBE returns {forced_engine['inputs']} "
        f"(its value {forced_engine['value']:g}h, true cost {out['forced_true_cost']:g}h); augmented GBE "
        f"{augmented['inputs']} cost {augmented['value']:g}h")
    return out
