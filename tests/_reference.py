"""An independent float64 NumPy implementation of docs/semantics.md, for checking the kernels."""

from __future__ import annotations

import numpy as np

SNAP = 1.0e-4
DEAD_END_STEPS = float(2**30)  # what a min_time dead end holds (kernels/objectives.py)


def interpolate(grid, value: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Multilinear interpolation of grid-shaped `value` at states y (N, n); +inf when outside.
    Corners with no value (+inf: obstacle nodes, no admissible input) are left out and the other
    weights renormalised; +inf when every weighted corner is left out."""
    n = grid.ndim
    N = y.shape[0]
    low = np.zeros((N, n), dtype=np.int64)
    high = np.zeros((N, n), dtype=np.int64)
    frac = np.zeros((N, n))
    out_of_bounds = np.zeros(N, dtype=bool)
    for k in range(n):
        h = grid.spacing[k]
        s = (y[:, k] - grid.lower[k]) / h
        last = grid.points[k] - 1
        if not grid.periodic[k]:
            out_of_bounds |= (s < -SNAP) | (s > last + SNAP)
        fl = np.floor(s)
        f = s - fl
        j = fl.astype(np.int64)
        f = np.where(f < SNAP, 0.0, f)
        up = f > 1.0 - SNAP
        j = np.where(up, j + 1, j)
        f = np.where(up, 0.0, f)
        if grid.periodic[k]:
            p = grid.points[k]
            j = np.mod(j, p)
            low[:, k], high[:, k] = j, np.mod(j + 1, p)
        else:
            neg = j < 0
            j = np.where(neg, 0, j)
            f = np.where(neg, 0.0, f)
            top = j >= last
            f = np.where(top, 1.0, f)
            j = np.where(top, last - 1, j)
            low[:, k], high[:, k] = j, j + 1
        frac[:, k] = f
    flat = value.reshape(-1)
    strides = np.asarray(grid.strides)
    # The 2^n corners' weights and indices as rows (row c's bit k: axis k's high cell), built one
    # axis at a time: the products and sums of a corner-by-corner loop, in its order; in chunks
    # of states small enough for the cache.
    total = np.zeros(N)
    weight = np.zeros(N)
    chunk = max(1, 2**16 >> n)
    for s0 in range(0, N, chunk):
        part = slice(s0, s0 + chunk)
        weights = np.ones((1, len(frac[part])))
        index = np.zeros(weights.shape, dtype=np.int64)
        for k in range(n):
            i_low = np.clip(low[part, k], 0, grid.points[k] - 1) * strides[k]
            i_high = np.clip(high[part, k], 0, grid.points[k] - 1) * strides[k]
            weights = np.concatenate([weights * (1.0 - frac[part, k]), weights * frac[part, k]])
            index = np.concatenate([index + i_low, index + i_high])
        v = flat[index]
        has_value = np.isfinite(v)  # a corner of weight 0 adds 0 to both sums, as one left out
        total[part] = (weights * np.where(has_value, v, 0.0)).sum(axis=0)
        weight[part] = (weights * has_value).sum(axis=0)
    out = np.where(weight > 0, total / np.where(weight > 0, weight, 1.0), np.inf)
    out[out_of_bounds] = np.inf
    return out


def quadratic(o: dict, n: int, m: int):
    def vec(v, size):
        a = np.atleast_1d(np.asarray(v, dtype=np.float64))
        return np.full(size, a[0]) if a.size == 1 else a

    step = float(o.get("step_cost", 1.0))
    q, rho = vec(o.get("state_weight", 0.0), n), vec(o.get("input_weight", 0.0), m)
    qf, ref = vec(o.get("terminal_weight", 0.0), n), vec(o.get("reference", 0.0), n)
    running = lambda x, u: step + ((x - ref) ** 2 * q).sum(-1) + (u**2 * rho).sum(-1)  # noqa: E731
    terminal = lambda x: ((x - ref) ** 2 * qf).sum(-1)  # noqa: E731
    return running, terminal


def objective_maps(objective, n: int, m: int, horizon: int, disturbance=None):
    """(stage(x,u,t,z,in_target,g), terminal(x,t,in_target,g), empty(x,t,in_target,g)) in float64;
    `empty` gives min_time's dead-end value off the target (2^30 steps: reported as the cap).
    The expectation's w and p are the problem's (expected) `disturbance` set."""
    kind, o = objective.kind, objective.options
    inf = lambda x, t, tgt, g: np.full(x.shape[0], np.inf)  # noqa: E731
    if kind == "min_time_to_go":  # convergence.py's steps to the target, capped at `horizon`
        return (lambda x, u, t, z, tgt, g: np.where(tgt, 0.0, np.minimum(float(horizon), 1.0 + z)),
                lambda x, t, tgt, g: np.full(x.shape[0], float(horizon)),
                lambda x, t, tgt, g: np.where(tgt, 0.0, float(horizon)))
    if kind == "min_time":
        return (lambda x, u, t, z, tgt, g: np.where(tgt, float(t), z),
                lambda x, t, tgt, g: np.full(x.shape[0], float(t)),
                lambda x, t, tgt, g: np.where(tgt, float(t), DEAD_END_STEPS))
    if kind == "max":
        return (lambda x, u, t, z, tgt, g: np.maximum(g, z), lambda x, t, tgt, g: g.copy(), inf)
    if kind == "sqrt":
        return (lambda x, u, t, z, tgt, g: np.sqrt(np.maximum(x.sum(-1) + u.sum(-1) + z, 0.0)),
                lambda x, t, tgt, g: np.sqrt(np.maximum(x.sum(-1), 0.0)), inf)
    running, terminal = quadratic(o, n, m)
    if kind == "additive":
        gamma = float(o.get("discount", 1.0))
        return (lambda x, u, t, z, tgt, g: running(x, u) + gamma * z, lambda x, t, tgt, g: terminal(x), inf)
    if kind == "stopped_additive":
        pin, pout, pT = o.get("stop_in_target", 1.0), o.get("stop_elsewhere", 0.0), o.get("terminal_probability", 1.0)
        return (lambda x, u, t, z, tgt, g: running(x, u) + (1.0 - np.where(tgt, pin, pout)) * z,
                lambda x, t, tgt, g: terminal(x) * pT, inf)
    if kind == "expectation":
        w = disturbance.values[:, 0].astype(np.float32).astype(np.float64)
        p = disturbance.probabilities.astype(np.float32).astype(np.float64)
        mix = lambda ell: sum(pk * np.exp(ell * (1.0 + wk)) for wk, pk in zip(w, p))  # noqa: E731
        return (lambda x, u, t, z, tgt, g: mix(running(x, u)) * z, lambda x, t, tgt, g: mix(terminal(x)), inf)
    raise KeyError(kind)


def solve_reference(problem, dynamics, stage=None, terminal=None, empty=None, gaps=False):
    """V(·, t) for every t (shape (T+1, *grid.points)) and the policy (T, *points; -1 = none);
    with `gaps`, also how much the second-best admissible input loses to the best (T, *points;
    +inf with one admissible input): where it is large the minimiser is unique.

    `dynamics(x, u, t) -> y` is the float64 model, vectorised over rows of x and u."""
    grid, T = problem.grid, problem.horizon
    n, m = problem.state_dim, problem.input_dim
    if stage is None:
        stage, terminal, empty = objective_maps(problem.objective, n, m, T, problem.disturbance)
    infeasible = np.inf  # no value (left out when read); reported as the objective's infeasible value
    x = grid.nodes()
    N = x.shape[0]
    inputs = problem.inputs.astype(np.float32).astype(np.float64)
    values = np.empty((T + 1, N))
    policy = np.full((T, N), -1, dtype=np.int64)
    gap = np.full((T, N), np.inf)
    obst = problem.obstacles.contains(x, T)
    values[T] = terminal(x, T, problem.target.contains(x, T), problem.keep_in.keep_in_value(x, T))
    values[T][obst] = infeasible
    for t in range(T - 1, -1, -1):
        tgt = problem.target.contains(x, t)
        g = problem.keep_in.keep_in_value(x, t)
        best = np.full(N, np.inf)
        second = np.full(N, np.inf)
        arg = np.full(N, -1)
        nxt = values[t + 1].reshape(grid.points)
        for k, u in enumerate(inputs):
            uu = np.broadcast_to(u, (N, m))
            y = grid.wrap(dynamics(x, uu, t))
            z = interpolate(grid, nxt, y)
            ok = ~problem.obstacles.contains(y, t + 1) & np.isfinite(z)
            c = stage(x, uu, t, np.where(ok, z, 0.0), tgt, g)
            better = ok & (c < best)
            second = np.where(better, best, np.where(ok, np.minimum(second, c), second))
            best = np.where(better, c, best)
            arg = np.where(better, k, arg)
        none = arg < 0
        best[none] = empty(x, t, tgt, g)[none]
        obst = problem.obstacles.contains(x, t)
        best[obst] = infeasible
        arg[obst] = -1
        values[t] = best
        policy[t] = arg
        with np.errstate(invalid="ignore"):
            gap[t] = second - best
    if problem.objective.kind == "min_time":  # arrival past the horizon reports as the cap
        values = np.minimum(values, float(T))
    shaped = values.reshape((T + 1, *grid.points)), policy.reshape((T, *grid.points))
    return (*shaped, gap.reshape((T, *grid.points))) if gaps else shaped


def linear_model(A, B):
    A, B = np.asarray(A, dtype=np.float64), np.asarray(B, dtype=np.float64)
    return lambda x, u, t: x @ A.T + u @ B.T


def integrator_model(x, u, t):
    return x + u


def dubins_model(speed, wheelbase):
    def f(x, u, t):
        return np.stack([x[:, 0] + speed * np.cos(x[:, 2]), x[:, 1] + speed * np.sin(x[:, 2]),
                         x[:, 2] + speed / wheelbase * np.tan(u[:, 0])], axis=1)
    return f


def switched_model(x, u, t):
    first = 1.0 - (x[:, 0] - 1.0) ** 2 - x[:, 1] ** 2 <= 0.0
    a = np.stack([x[:, 0], (0.5 + u[:, 0]) * x[:, 0] - 0.1 * x[:, 1]], axis=1)
    b = np.stack([x[:, 1], 0.2 * x[:, 0] - (0.1 + u[:, 0]) * x[:, 1] + x[:, 1] ** 2], axis=1)
    return np.where(first[:, None], a, b)
