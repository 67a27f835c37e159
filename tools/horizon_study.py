"""How much a min_time value below the horizon depends on the horizon, for four ways of reading
obstacle nodes and dead ends in the interpolation (issue 13; the table in docs/semantics.md).

A float64 NumPy solve of a 41×41×31 Dubins grid with two discs (radii chosen so that no node lies
on a circle, where float32 and float64 could disagree on "inside") at T = 12 and T = 30 for each
rule, then the engine's own solve (the rule it implements) at both horizons; near the discs,
values against exact step counts (every input sequence of the same map, no grid).

    python3 tools/horizon_study.py          # about two minutes on one core
"""

from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))

from _reference import SNAP, dubins_model  # noqa: E402

import gbe_warp as gbe  # noqa: E402
from gbe_warp import dynamics as dyn  # noqa: E402
from gbe_warp import objectives as obj  # noqa: E402

#: rule -> (obstacle nodes left out, dead ends: "cap" blended as T, "out" left out, "inf" +inf,
#: "penalty" blended as 2^30 steps)
RULES = {"both hold the cap T (before)": (False, "cap"), "obstacles out, dead ends hold T": (True, "cap"),
         "obstacles and dead ends out": (True, "out"), "obstacles out, dead ends make y inadmissible": (True, "inf"),
         "obstacles out, dead ends hold 2^30 (the engine's rule)": (True, "penalty")}


def problem(horizon: int, inputs: int = 21) -> gbe.Problem:
    grid = gbe.Grid(lower=[-1, -1, 0], upper=[1, 1, 2 * np.pi], points=[41, 41, 31], periodic=[False, False, True],
                    clamped=[True, True, False])
    return gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [inputs]), dynamics=dyn.dubins(0.1, 1 / 6),
                       objective=obj.min_time(), horizon=horizon,
                       obstacles=gbe.Region(spheres=(gbe.Sphere([0.0, 0.0], 0.36), gbe.Sphere([0.45, -0.3], 0.21))),
                       target=gbe.Region(boxes=(gbe.Box([0.5, -1], [1, -0.5]),)))


def interpolate(grid, value, y, obstacle_nodes, obstacles_out: bool, dead: str):
    """V at y with `obstacle_nodes` (flat mask) read as the rule says; dead ends hold +inf."""
    n, N = grid.ndim, y.shape[0]
    low, high, frac = np.zeros((N, n), np.int64), np.zeros((N, n), np.int64), np.zeros((N, n))
    outside = np.zeros(N, bool)
    for k in range(n):
        s = (y[:, k] - grid.lower[k]) / grid.spacing[k]
        last = grid.points[k] - 1
        if not grid.periodic[k]:
            outside |= (s < -SNAP) | (s > last + SNAP)
        j = np.floor(s).astype(np.int64)
        f = s - np.floor(s)
        f = np.where(f < SNAP, 0.0, f)
        up = f > 1 - SNAP
        j, f = np.where(up, j + 1, j), np.where(up, 0.0, f)
        if grid.periodic[k]:
            j = np.mod(j, grid.points[k])
            low[:, k], high[:, k] = j, np.mod(j + 1, grid.points[k])
        else:
            f, j = np.where(j < 0, 0.0, f), np.maximum(j, 0)
            top = j >= last
            f, j = np.where(top, 1.0, f), np.where(top, last - 1, j)
            low[:, k], high[:, k] = j, j + 1
        frac[:, k] = f
    flat = value.reshape(-1)
    total, weight, poisoned, renormalise = np.zeros(N), np.zeros(N), np.zeros(N, bool), np.zeros(N, bool)
    for c in range(2**n):
        w, idx = np.ones(N), np.zeros(N, np.int64)
        for k in range(n):
            bit = (c >> k) & 1
            w *= frac[:, k] if bit else 1 - frac[:, k]
            idx += (high if bit else low)[:, k] * grid.strides[k]
        v = flat[idx]
        use = w > 0
        if obstacles_out:
            drop = use & obstacle_nodes[idx]
            renormalise |= drop
            use &= ~drop
        dead_end = use & np.isinf(v)
        if dead == "out":
            renormalise |= dead_end
            use &= ~dead_end
        poisoned |= use & np.isinf(v)
        total += np.where(use & ~np.isinf(v), w * np.where(np.isinf(v), 0, v), 0)
        weight += np.where(use, w, 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(renormalise, np.where(weight > 0, total / weight, np.inf), total)
    out[poisoned | outside] = np.inf
    return out


def solve(p: gbe.Problem, model, obstacles_out: bool, dead: str) -> np.ndarray:
    """V(·, 0) in float64 under one rule, as reported (no value -> T)."""
    grid, T = p.grid, p.horizon
    x = grid.nodes()
    inputs = p.inputs.astype(np.float32).astype(np.float64)
    empty = {"cap": float(T), "penalty": float(2**30)}.get(dead, np.inf)
    value = np.full(len(x), float(T))
    value[p.obstacles.contains(x, T)] = float(T)
    for t in range(T - 1, -1, -1):
        best = np.full(len(x), np.inf)
        obstacle_nodes = p.obstacles.contains(x, t + 1)
        for u in inputs:
            y = grid.wrap(model(x, np.broadcast_to(u, (len(x), 1)), t))
            z = interpolate(grid, value, y, obstacle_nodes, obstacles_out, dead)
            z[p.obstacles.contains(y, t + 1)] = np.inf
            best = np.minimum(best, z)
        best = np.where(np.isinf(best), empty, best)
        best[p.target.contains(x, t)] = float(t)
        best[p.obstacles.contains(x, t)] = float(T)
        value = best
    return np.minimum(value, float(T)).reshape(grid.points)


def exact_steps(p: gbe.Problem, model, start, most: int):
    """Fewest steps into the target over every input sequence of at most `most` steps (None: more)."""
    grid, inputs = p.grid, p.inputs.astype(np.float32).astype(np.float64)
    states = np.asarray(start, float)[None]
    for k in range(1, most + 1):
        y = model(np.repeat(states, len(inputs), 0), np.tile(inputs, (len(states), 1)), k - 1)
        for a in range(grid.ndim):
            if grid.clamped[a]:
                y[:, a] = np.clip(y[:, a], grid.lower[a], grid.upper[a])
        y = grid.wrap(y)
        y = y[~p.obstacles.contains(y, k)]
        if p.target.contains(y, k).any():
            return k
        states = np.unique(np.round(y, 9), axis=0)
    return None


def report(name: str, short: np.ndarray, long: np.ndarray, near, exact, horizons) -> None:
    sel = (short <= 8) | (long <= 8)
    change = np.abs(short - long)[sel]
    errors = [np.abs(v.reshape(-1)[near] - exact) for v in (short, long)]
    print(f"{name:42s} V<=8: {int(sel.sum()):6d}  changed: {int((change > 1e-6).sum()):5d}  by up to {change.max():6.3f}"
          + "".join(f"  T={T}: mean {e.mean():.2f} worst {e.max():.2f}" for T, e in zip(horizons, errors)))


def main() -> None:
    horizons = (12, 30)
    model = dubins_model(np.float32(0.1), np.float32(1 / 6))
    p = problem(horizons[1])
    x = p.grid.nodes()
    clearance = np.min([np.linalg.norm(x[:, :2] - s.center, axis=1) - s.radius for s in p.obstacles.spheres], axis=0)
    candidates = np.random.default_rng(0).choice(np.where((clearance > 0) & (clearance < 0.08))[0], 300, replace=False)
    steps = [exact_steps(p, model, x[i], 4) for i in candidates]
    near = np.array([i for i, s in zip(candidates, steps) if s is not None])
    exact = np.array([s for s in steps if s is not None], float)
    print(f"{len(near)} nodes within 0.08 of a disc with exact step counts <= 4")
    for name, (obstacles_out, dead) in RULES.items():
        short, long = (solve(problem(T), model, obstacles_out, dead) for T in horizons)
        report(name, short, long, near, exact, horizons)
    short, long = (gbe.solve(problem(T), device="cpu").value(0).astype(np.float64) for T in horizons)
    report("the engine (float32)", short, long, near, exact, horizons)


if __name__ == "__main__":
    main()
