"""Paper §5: the sqrt problem solved four ways, and how each scales with the horizon T.

    min  sqrt(x0 + u0 + sqrt(x1 + u1 + ... sqrt(x_{T-1} + u_{T-1} + sqrt(x_T))))
    x(t+1) = 2 if u(t) = 0.5 else 1,   x(0) = 2,   u(t) in {0.5, 1}

* GBE with gbe-warp: a 2-node grid on [1, 2], custom `wp.func` dynamics, the built-in
  `sqrt` objective (φ_t = sqrt(x + u + z), φ_T = sqrt(x)), then `Solution.rollout`.
* State augmentation + classical Bellman (the paper's ψ): the augmented state at stage t is
  (x(t), history (x0,u0,...,x_{t-1},u_{t-1})). Since x(s+1) is fixed by u(s), the image of
  ψ_{t-1} has exactly 2^t elements, which we index by the bits of (u0,...,u_{t-1}); the
  terminal cost ψ_T is the whole nested sqrt evaluated from the history, and Bellman's
  equation with zero running cost is a min over the two children of every history node.
* The rollout algorithm (Bertsekas) with the paper's base policy u = 1 if t/4 ∈ ℕ else 0.5,
  (a) naive: every candidate re-simulates the base policy to T (O(T²) in total), and
  (b) with the base policy's tail values computed once by a backward pass (O(T)).
* Brute force over all 2^T input sequences (T ≤ 16 or so).

Input index 0 is u = 0.5 and index 1 is u = 1, so "ties go to the lowest index" means 0.5.
Everything except `gbe_warp_solve` is float64 NumPy/Python."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

INPUTS = (0.5, 1.0)
X0 = 2.0


def next_state(u: float) -> float:
    return 2.0 if u < 0.75 else 1.0


def base_policy(t: int) -> float:
    """The paper's base policy: u = 1 if t/4 ∈ ℕ else 0.5 (t = 0, 4, 8, ... use 1)."""
    return 1.0 if t % 4 == 0 else 0.5


@dataclass
class Answer:
    """An optimal (or heuristic) value and input sequence for horizon T."""

    value: float
    inputs: tuple[float, ...]
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)


def cost(inputs: Sequence[float], x0: float = X0) -> float:
    """J(u, x) of the MSOP, evaluated directly (float64)."""
    states = [x0]
    for u in inputs:
        states.append(next_state(u))
    value = math.sqrt(states[-1])
    for t in range(len(inputs) - 1, -1, -1):
        value = math.sqrt(states[t] + inputs[t] + value)
    return value


def brute_force(T: int) -> Answer:
    """All 2^T sequences, vectorised; ties go to the lexicographically first (0.5 before 1)."""
    if T > 22:
        raise ValueError("brute force beyond T = 22 is too large")
    start = time.perf_counter()
    codes = np.arange(2**T, dtype=np.int64)
    bits = (codes[:, None] >> (T - 1 - np.arange(T))[None, :]) & 1  # t = 0 is the top bit
    u = np.where(bits == 1, 1.0, 0.5)
    x = np.empty((codes.size, T + 1))
    x[:, 0] = X0
    x[:, 1:] = np.where(bits == 1, 1.0, 2.0)
    value = np.sqrt(x[:, T])
    for t in range(T - 1, -1, -1):
        value = np.sqrt(x[:, t] + u[:, t] + value)
    best = int(np.argmin(value))
    return Answer(float(value[best]), tuple(float(v) for v in u[best]), time.perf_counter() - start,
                  {"sequences": int(codes.size)})


def gbe_numpy(T: int) -> Answer:
    """The GBE on the two states in float64 (a reference for the engine's float32)."""
    start = time.perf_counter()
    V = {1.0: 1.0, 2.0: math.sqrt(2.0)}
    policy = []
    for _ in range(T):
        new, choice = {}, {}
        for x in (1.0, 2.0):
            best, arg = math.inf, None
            for u in INPUTS:
                c = math.sqrt(x + u + V[next_state(u)])
                if c < best:
                    best, arg = c, u
            new[x], choice[x] = best, arg
        V = new
        policy.append(choice)
    policy.reverse()
    x, inputs = X0, []
    for t in range(T):
        u = policy[t][x]
        inputs.append(u)
        x = next_state(u)
    return Answer(V[X0], tuple(inputs), time.perf_counter() - start)


def augmentation(T: int) -> Answer:
    """State augmentation + classical Bellman over the 2^T augmented terminal states."""
    start = time.perf_counter()
    codes = np.arange(2**T, dtype=np.int64)
    # ψ_T(x(T), z): the nested sqrt from the history encoded by `codes` (inside out).
    last = codes & 1
    value = np.sqrt(np.where(last == 1, 1.0, 2.0)) if T > 0 else np.array([math.sqrt(X0)])
    for t in range(T - 1, -1, -1):
        bit = (codes >> (T - 1 - t)) & 1
        u_t = np.where(bit == 1, 1.0, 0.5)
        if t == 0:
            x_t = np.full(codes.size, X0)
        else:
            x_t = np.where(((codes >> (T - t)) & 1) == 1, 1.0, 2.0)
        value = np.sqrt(x_t + u_t + value)
    del codes
    # Bellman backwards: V_t(h) = min_u V_{t+1}(child(h, u)); children of h are 2h and 2h + 1.
    policy = []
    for _ in range(T):
        pairs = value.reshape(-1, 2)
        choice = (pairs[:, 1] < pairs[:, 0]).astype(np.uint8)
        value = np.where(choice == 1, pairs[:, 1], pairs[:, 0])
        policy.append(choice)
    policy.reverse()
    h, inputs = 0, []
    for t in range(T):
        c = int(policy[t][h])
        inputs.append(INPUTS[c])
        h = 2 * h + c
    return Answer(float(value[0]), tuple(inputs), time.perf_counter() - start, {"augmented_states": 2**T})


def _base_tail(k: int, x: float, T: int) -> float:
    """Ṽ(x, k): the cost-to-go of the base policy from state x at time k, simulated to T."""
    states, inputs = [x], []
    for s in range(k, T):
        u = base_policy(s)
        inputs.append(u)
        states.append(next_state(u))
    value = math.sqrt(states[-1])
    for i in range(len(inputs) - 1, -1, -1):
        value = math.sqrt(states[i] + inputs[i] + value)
    return value


def rollout_naive(T: int) -> Answer:
    """The rollout algorithm as written: every candidate input re-simulates the base policy."""
    start = time.perf_counter()
    x, inputs = X0, []
    for k in range(T):
        best, arg = math.inf, None
        for u in INPUTS:
            c = math.sqrt(x + u + _base_tail(k + 1, next_state(u), T))
            if c < best:
                best, arg = c, u
        inputs.append(arg)
        x = next_state(arg)
    return Answer(cost(inputs), tuple(inputs), time.perf_counter() - start)


def rollout_cached(T: int) -> Answer:
    """The same rollout with Ṽ(·, k) for both states and all k from one backward pass of the
    base policy's evaluation (policy evaluation is a GBE without the min)."""
    start = time.perf_counter()
    tail = np.empty((T + 1, 2))  # tail[k, j]: Ṽ(x = 1 + j, k)
    tail[T] = (1.0, math.sqrt(2.0))
    sqrt = math.sqrt
    for k in range(T - 1, -1, -1):
        u = base_policy(k)
        z = tail[k + 1, 1 if u < 0.75 else 0]
        tail[k, 0] = sqrt(1.0 + u + z)
        tail[k, 1] = sqrt(2.0 + u + z)
    x, inputs = X0, []
    for k in range(T):
        a = sqrt(x + 0.5 + tail[k + 1, 1])
        b = sqrt(x + 1.0 + tail[k + 1, 0])
        u = 0.5 if a <= b else 1.0
        inputs.append(u)
        x = next_state(u)
    seconds = time.perf_counter() - start
    return Answer(cost(inputs), tuple(inputs), seconds)


def base_policy_cost(T: int) -> float:
    return cost([base_policy(t) for t in range(T)])


def sqrt_problem(T: int):
    """The §5 MSOP as a gbe-warp Problem (2-node grid on [1, 2], custom dynamics, built-in sqrt)."""
    import gbe_warp as gbe

    from .funcs import sqrt_dynamics

    return gbe.Problem(
        grid=gbe.Grid(lower=(1.0,), upper=(2.0,), points=(2,)),
        inputs=np.array([[0.5], [1.0]]),
        dynamics=gbe.dynamics.custom(sqrt_dynamics, 1, 1, name="paper_sqrt"),
        objective=gbe.objectives.sqrt(),
        horizon=T,
        starts=((X0,),),
        name="paper-sqrt",
    )


def gbe_warp_solve(T: int, device: str = "cpu") -> Answer:
    """Solve with the engine; the input sequence is the closed-loop rollout from x0 = 2."""
    import gbe_warp as gbe

    problem = sqrt_problem(T)
    start = time.perf_counter()
    solution = gbe.solve(problem, device=device)
    value = float(solution.value(0)[1])  # node 1 is x = 2
    trajectory = solution.rollout([[X0]])[0]
    seconds = time.perf_counter() - start
    inputs = tuple(float(u) for u in trajectory.inputs[:, 0])
    return Answer(value, inputs, seconds, {"timings": solution.timings, "steps": trajectory.steps})


# ---------------------------------------------------------------- experiments

def _timed(fn: Callable[[], Answer], min_seconds: float = 0.05, max_repeats: int = 5) -> Answer:
    """Run fn, repeating short runs and keeping the fastest (timer noise at small T)."""
    best = fn()
    total, repeats = best.seconds, 1
    while total < min_seconds and repeats < max_repeats:
        again = fn()
        total += again.seconds
        repeats += 1
        if again.seconds < best.seconds:
            best = again
    return best


def check_small(T_values: Sequence[int], device: str = "cpu") -> list[dict]:
    """Values and input sequences of every method against brute force for small T."""
    rows = []
    for T in T_values:
        brute = brute_force(T)
        gbe = gbe_warp_solve(T, device)
        ref = gbe_numpy(T)
        aug = augmentation(T)
        naive = rollout_naive(T)
        cached = rollout_cached(T)
        rows.append({
            "T": T,
            "brute_force": brute.value,
            "brute_inputs": brute.inputs,
            "gbe_warp": gbe.value,
            "gbe_warp_inputs": gbe.inputs,
            "gbe_warp_inputs_cost": cost(gbe.inputs),
            "gbe_numpy": ref.value,
            "gbe_numpy_inputs": ref.inputs,
            "augmentation": aug.value,
            "augmentation_inputs": aug.inputs,
            "rollout": naive.value,
            "rollout_inputs": naive.inputs,
            "rollout_cached_same": cached.inputs == naive.inputs,
            "base_policy": base_policy_cost(T),
        })
    return rows


def growth(T: Sequence[float], seconds: Sequence[float], fit_from: float = 0.0) -> dict:
    """Least-squares log-log slope (time ∝ T^p) and exponential base (time ∝ b^T) over T ≥ fit_from."""
    T = np.asarray(T, dtype=np.float64)
    s = np.asarray(seconds, dtype=np.float64)
    keep = (T >= fit_from) & (s > 0)
    if keep.sum() < 2:
        return {"slope": float("nan"), "base": float("nan"), "fit_from": fit_from, "points": int(keep.sum())}
    slope = np.polyfit(np.log(T[keep]), np.log(s[keep]), 1)[0]
    base = np.exp(np.polyfit(T[keep], np.log(s[keep]), 1)[0])
    return {"slope": float(slope), "base": float(base), "fit_from": float(fit_from), "points": int(keep.sum())}


def log_horizons(top: int) -> list[int]:
    """8, 30, 100, 300, ... up to top (inclusive)."""
    out, k = [8], 1
    while True:
        for m in (1, 3):
            T = m * 10**k
            if T > top:
                return out
            out.append(T)
        k += 1


def timing(quick: bool, device: str = "cpu", limit_s: float = 10.0, log: Callable[[str], None] = print) -> dict:
    """Computation time against T for every method (each until one run exceeds limit_s)."""
    gbe_top = 10**3 if quick else 10**6
    rollout_top = 10**4 if quick else 10**6
    naive_top = 10**3 if quick else 10**6
    aug_top = 14 if quick else 24
    gbe_warp_solve(8, device)  # compile / load the kernels outside the timings

    def series(name, horizons, run):
        out = {"T": [], "seconds": [], "stopped": "planned maximum", "planned_max": max(horizons)}
        for T in horizons:
            a = _timed(lambda: run(T))
            out["T"].append(T)
            out["seconds"].append(a.seconds)
            log(f"  {name:16s} T = {T:>8d}: {a.seconds:.4g} s")
            if a.seconds > limit_s:
                if T != max(horizons):
                    out["stopped"] = "time limit"
                break
        return out

    results = {
        "gbe_warp": series("GBE (gbe-warp)", log_horizons(gbe_top), lambda T: gbe_warp_solve(T, device)),
        "gbe_numpy": series("GBE (NumPy)", log_horizons(gbe_top), gbe_numpy),
        "augmentation": series("augmentation", range(2, aug_top + 1), augmentation),
        "rollout_naive": series("rollout (naive)", log_horizons(naive_top), rollout_naive),
        "rollout_cached": series("rollout (cached)", log_horizons(rollout_top), rollout_cached),
    }
    fits = {
        "gbe_warp": growth(results["gbe_warp"]["T"], results["gbe_warp"]["seconds"], fit_from=1000 if not quick else 100),
        "gbe_numpy": growth(results["gbe_numpy"]["T"], results["gbe_numpy"]["seconds"], fit_from=100),
        "augmentation": growth(results["augmentation"]["T"], results["augmentation"]["seconds"], fit_from=12),
        "rollout_naive": growth(results["rollout_naive"]["T"], results["rollout_naive"]["seconds"], fit_from=100),
        "rollout_cached": growth(results["rollout_cached"]["T"], results["rollout_cached"]["seconds"], fit_from=1000),
    }
    return {"series": results, "fits": fits, "device": device, "limit_s": limit_s}


def long_horizon(T_values: Sequence[int], device: str = "cpu") -> list[dict]:
    """Optimal (GBE) vs rollout vs base-policy values at horizons too long for brute force."""
    rows = []
    for T in T_values:
        g = gbe_warp_solve(T, device)
        ref = gbe_numpy(T)
        r = rollout_cached(T)
        rows.append({"T": T, "gbe_warp": g.value, "gbe_numpy": ref.value, "gbe_inputs_cost": cost(g.inputs),
                     "rollout": r.value, "base_policy": base_policy_cost(T),
                     "gbe_inputs_head": g.inputs[:12], "rollout_inputs_head": r.inputs[:12],
                     "same_inputs": g.inputs == ref.inputs})
    return rows


def run(quick: bool, device: str = "cpu", log: Callable[[str], None] = print) -> dict:
    small = list(range(1, 13)) if quick else list(range(1, 17))
    log("sqrt problem: small-T checks against brute force")
    checks = check_small(small, device)
    log("sqrt problem: long horizons")
    longer = long_horizon([20, 100, 1000] if quick else [20, 100, 1000, 10000], device)
    log("sqrt problem: timings")
    times = timing(quick, device, log=log)
    return {"checks": checks, "long": longer, "timing": times}
