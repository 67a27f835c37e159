"""Paper §7.1: the finite-time-horizon maximal invariant set (FTHMIS) of the switched system.

    A_t = {x : g_t(x) < 0},  g_t(x) = (x1 − (t−1)/4)² + (x2 − (t+1)/4)² − 1.5,
    X_t = [−1, 1]²,  U = [−0.1, 0.1] (discretised),  T = 4,
    R = {x : V(x, 0) < 0}  with  V from φ_t = max(g_t(x), z), φ_T = g_T(x)   (Theorem 7.1)

g_t is a keep-in sphere with center (−0.25, 0.25) + t·(0.25, 0.25) and radius sqrt(1.5).

The engine computes V on a grid with multilinear interpolation of V(·, t+1) between nodes, so
its set is an approximation. The reference is a brute force over all |U|^T input sequences of
the *exact* continuous dynamics (float64) from each node: a node is in the (discrete-U)
FTHMIS iff some sequence keeps every x(t) in [−1, 1]² and every g_t(x(t)) < 0."""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

HORIZON = 4
CENTER = (-0.25, 0.25)
VELOCITY = (0.25, 0.25)
RADIUS = math.sqrt(1.5)
BOUND = 1.0


def inputs(count: int) -> np.ndarray:
    return np.linspace(-0.1, 0.1, count)


def problem(points: int, input_count: int = 5, horizon: int = HORIZON):
    import gbe_warp as gbe

    return gbe.Problem(
        grid=gbe.Grid(lower=(-BOUND, -BOUND), upper=(BOUND, BOUND), points=(points, points)),
        inputs=inputs(input_count)[:, None],
        dynamics=gbe.dynamics.switched(),
        objective=gbe.objectives.max_invariant(),
        keep_in=gbe.Region(spheres=(gbe.Sphere(center=CENTER, radius=RADIUS, velocity=VELOCITY),)),
        horizon=horizon,
        name="paper-invariant-set",
    )


def g(x: np.ndarray, t: int) -> np.ndarray:
    """g_t(x) of the paper (float64), x with shape (..., 2)."""
    return (x[..., 0] - (t - 1) / 4.0) ** 2 + (x[..., 1] - (t + 1) / 4.0) ** 2 - 1.5


def switched(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The paper's switched system (eqn. nex: inv 1), exact, float64, broadcasting x (...,2) with u (...)."""
    x1, x2 = x[..., 0], x[..., 1]
    first = 1.0 - (x1 - 1.0) ** 2 - x2**2 <= 0.0
    y1 = np.where(first, x1, x2)
    y2 = np.where(first, (0.5 + u) * x1 - 0.1 * x2, 0.2 * x1 - (0.1 + u) * x2 + x2**2)
    y1, y2 = np.broadcast_arrays(y1, y2)
    return np.stack([y1, y2], axis=-1)


def brute_force_value(starts: np.ndarray, us: np.ndarray, horizon: int = HORIZON, chunk: int = 1 << 20) -> np.ndarray:
    """min over u ∈ U^T of max_t g_t(x(t)) along the exact dynamics (+inf if every sequence
    leaves [−1, 1]²). Its sign decides membership of the FTHMIS."""
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    us = np.asarray(us, dtype=np.float64)
    out = np.empty(starts.shape[0])
    per = max(1, chunk // max(1, us.size**horizon))
    for a in range(0, starts.shape[0], per):
        x = starts[a : a + per][:, None, :]  # (N, 1, 2): one branch per sequence so far
        worst = g(x, 0)
        ok = np.all(np.abs(x) <= BOUND, axis=-1)
        for t in range(horizon):
            y = switched(x[:, :, None, :], us[None, None, :])  # (N, S, K, 2)
            x = y.reshape(y.shape[0], -1, 2)
            worst = np.maximum(np.repeat(worst, us.size, axis=1), g(x, t + 1))
            ok = np.repeat(ok, us.size, axis=1) & np.all(np.abs(x) <= BOUND, axis=-1)
        out[a : a + per] = np.min(np.where(ok, worst, np.inf), axis=1)
    return out


def solve(points: int, input_count: int = 5, device: str = "cpu"):
    import gbe_warp as gbe

    return gbe.solve(problem(points, input_count), device=device)


def area(in_set: np.ndarray) -> float:
    """Area of {V(·,0) < 0} estimated as the fraction of nodes inside times the area of X (4)."""
    return float(np.mean(in_set)) * (2 * BOUND) ** 2


def check_trajectory(states: np.ndarray) -> dict:
    """Does a trajectory stay in A_t and X_t for t = 0..T? (float64 re-evaluation)."""
    gs = [float(g(states[t], t)) for t in range(states.shape[0])]
    return {"g": gs, "in_A": all(v < 0 for v in gs), "in_X": bool(np.all(np.abs(states) <= BOUND + 1e-6))}


def exact_trajectory(start: Sequence[float], inputs_used: np.ndarray) -> np.ndarray:
    """Re-simulate the engine's chosen inputs with the float64 dynamics."""
    x = [np.asarray(start, dtype=np.float64)]
    for u in np.asarray(inputs_used, dtype=np.float64).reshape(-1):
        x.append(switched(x[-1], np.asarray(u)))
    return np.stack(x)


def _max_abs_diff(a: np.ndarray, b: np.ndarray) -> float:
    both = np.isfinite(a) & np.isfinite(b)
    return float(np.max(np.abs(a[both] - b[both]), initial=0.0))


def _pick_starts(nodes: np.ndarray, value: np.ndarray, count: int = 3) -> np.ndarray:
    """The deepest node of the set, then the nodes of the set farthest from those chosen."""
    inside = nodes[value < 0]
    chosen = [inside[np.argmin(value[value < 0])]]
    while len(chosen) < count and len(chosen) < len(inside):
        d = np.min(np.linalg.norm(inside[:, None, :] - np.asarray(chosen)[None], axis=-1), axis=1)
        chosen.append(inside[np.argmax(d)])
    return np.asarray(chosen)


def scene_check(device: str, log: Callable[[str], None]) -> dict | None:
    """scenes/invariant_set.toml (the paper's 5×5 grid, its own input count): membership at the
    25 nodes against brute force with the same inputs, and its rollouts checked against A_t."""
    import gbe_warp as gbe

    from . import scenes

    try:
        prob = scenes.load("invariant_set")
    except Exception as exc:  # noqa: BLE001 — report, don't fail, if the scene is not usable
        log(f"  scenes/invariant_set.toml not usable: {exc}")
        return {"error": str(exc)}
    sol = gbe.solve(prob, device=device)
    value = sol.value(0).astype(np.float64)
    bv = brute_force_value(prob.grid.nodes(), prob.inputs[:, 0], prob.horizon).reshape(value.shape)
    rollouts = []
    for start, tr in zip(prob.starts, sol.rollout(prob.starts) if prob.starts else []):
        exact = exact_trajectory(start, tr.inputs)
        rollouts.append({"start": list(start), "start_value": float(brute_force_value(np.asarray([start]),
                         prob.inputs[:, 0], prob.horizon)[0]), **check_trajectory(exact)})
    out = {"points": list(prob.grid.points), "inputs": prob.input_count, "inside_nodes": int(np.sum(value < 0)),
           "brute_inside_nodes": int(np.sum(bv < 0)), "agree": int(np.sum((value < 0) == (bv < 0))),
           "nodes": int(value.size), "rollouts": rollouts}
    log(f"  scenes/invariant_set.toml: {out['inside_nodes']} of {out['nodes']} nodes inside "
        f"(brute force {out['brute_inside_nodes']}); rollouts stay in A_t: {[r['in_A'] for r in rollouts]}")
    return out


def run(quick: bool, device: str = "cpu", log: Callable[[str], None] = print) -> dict:
    us = inputs(5)
    resolutions = [5, 9, 17, 33, 65] if quick else [5, 9, 17, 33, 65, 129, 257, 513]
    brute_up_to = 33 if quick else 129
    reference_points = 81 if quick else 201
    grids = []
    fields = {}
    for points in resolutions:
        sol = solve(points, 5, device)
        value = sol.value(0).astype(np.float64)
        nodes = sol.problem.grid.nodes()
        row = {"points": points, "nodes": int(value.size), "inside_nodes": int(np.sum(value < 0)),
               "area": area(value < 0), "solve_s": sol.timings["sweep_s"]}
        if points <= brute_up_to:
            bv = brute_force_value(nodes, us).reshape(value.shape)
            engine_in, brute_in = value < 0, bv < 0
            row.update({
                "brute_inside_nodes": int(np.sum(brute_in)),
                "agree": int(np.sum(engine_in == brute_in)),
                "engine_only": int(np.sum(engine_in & ~brute_in)),
                "brute_only": int(np.sum(~engine_in & brute_in)),
                "value_max_abs_diff_finite": _max_abs_diff(value, bv),
                "both_infinite": int(np.sum(np.isinf(value) & np.isinf(bv))),
                "infinite_mismatch": int(np.sum(np.isinf(value) != np.isinf(bv))),
            })
            if points == 5:
                row["engine_signs"] = np.where(value < 0, "in", "out").tolist()
                row["brute_signs"] = np.where(brute_in, "in", "out").tolist()
                row["engine_value"] = value.tolist()
                row["brute_value"] = bv.tolist()
        grids.append(row)
        fields[points] = value
        log(f"  invariant set {points}x{points}: area {row['area']:.4f}"
            + (f", agrees with brute force at {row['agree']}/{row['nodes']} nodes" if "agree" in row else ""))
    # A reference area: brute force (exact dynamics, same U) on a fine sample of start states.
    ref_axis = np.linspace(-BOUND, BOUND, reference_points)
    ref_nodes = np.stack(np.meshgrid(ref_axis, ref_axis, indexing="ij"), axis=-1).reshape(-1, 2)
    ref_value = brute_force_value(ref_nodes, us).reshape(reference_points, reference_points)
    reference_area = area(ref_value < 0)
    log(f"  brute-force reference area ({reference_points}x{reference_points} starts): {reference_area:.4f}")
    # Input discretisation: how much the set grows with a finer U (brute force, reference sample).
    input_sensitivity = []
    coarse_axis = np.linspace(-BOUND, BOUND, 41)
    coarse_nodes = np.stack(np.meshgrid(coarse_axis, coarse_axis, indexing="ij"), axis=-1).reshape(-1, 2)
    for k in (2, 3, 5, 9):
        bv = brute_force_value(coarse_nodes, inputs(k))
        input_sensitivity.append({"inputs": k, "area": area(bv < 0)})
    # Sample trajectories from the finest engine grid that stay in A_t.
    finest = resolutions[-1] if quick else 65
    sol = solve(finest, 5, device)
    value = sol.value(0).astype(np.float64).reshape(-1)
    starts = _pick_starts(sol.problem.grid.nodes(), value)
    trajectories = []
    for start, tr in zip(starts, sol.rollout(starts)):
        exact = exact_trajectory(start, tr.inputs)
        check = check_trajectory(exact)
        trajectories.append({"start": start.tolist(), "states": tr.states.tolist(), "inputs": tr.inputs[:, 0].tolist(),
                             "exact_states": exact.tolist(), "steps": tr.steps, **check})
    scene = scene_check(device, log)
    return {"scene": scene, "grids": grids, "fields": {k: v.tolist() for k, v in fields.items()}, "reference_points": reference_points,
            "reference_area": reference_area, "reference_value": ref_value.tolist(),
            "input_sensitivity": input_sensitivity, "trajectories": trajectories, "trajectory_grid": finest,
            "inputs": us.tolist()}
