"""Exact float64 NumPy references for games (a finite disturbance set D), independent of the engine.

(a) `backward_induction`: the GBE with disturbances on an *aligned* grid — every next state
    f(x, u, d) lands exactly on a node (asserted), so V(·, t+1) is read at a node and no
    interpolation is involved: the value is a game on a finite graph. The rule it implements
    (docs/semantics.md and the Disturbance docstring):

        worst:    V(x, t) = min_u max_d        φ_t(x, u, d, V(f(x, u, d), t+1))
        expected: V(x, t) = min_u Σ_j p_j      φ_t(x, u, d_j, V(f(x, u, d_j), t+1))

    An input u is admissible at x only if for EVERY d (with p_j > 0 in expected mode) the next
    state is inside the grid bounds, outside every hard obstacle at t+1 (strict insideness) and
    reads a finite value. No admissible input: the objective's `empty` value (min_time: t in the
    target, else 2^30 steps = "never", reported as the cap T; every other objective +inf).
    Nodes inside a hard obstacle at t hold +inf (min_time reports them as T).

(b) `brute_force_level_set`: no grid at all — from one continuous start state, the minimax
    value min_u max_d over every input and disturbance sequence of length T, by recursion on
    the exact dynamics, for reach / avoid / reach_avoid with analytic l and g. Leaving the
    state box [lower, upper] is inadmissible as on the grid. On an aligned problem it must equal
    the grid value at that node.

Plus analytic signed distances of spheres and boxes (NumPy, written out here rather than taken
from gbe_warp.shapes) and the level functions l (target) and g (avoid set).

Layout: values are (T+1, N) over the N nodes in row-major order (axis 0 slowest, the last axis
fastest), which is `grid.nodes()`'s order and `solution.value(t).reshape(-1)`'s.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import numpy as np

DEAD_END_STEPS = float(2**30)  # what a min_time dead end holds (never arrives); reported as T
ON_NODE = 1e-9  # how far (in cells) a next state may be from a node: "exactly" up to float64 rounding


# ---- the aligned grid ------------------------------------------------------------------------

class AlignedGrid:
    """Nodes lower + j·h, j = 0..points-1 per axis (non-periodic, both ends included), in
    row-major order (last axis fastest)."""

    def __init__(self, lower: Sequence[float], spacing: Sequence[float], points: Sequence[int]):
        self.lower = np.asarray(lower, dtype=np.float64)
        self.spacing = np.asarray(spacing, dtype=np.float64)
        self.points = tuple(int(p) for p in points)
        self.ndim = len(self.points)
        self.upper = self.lower + self.spacing * (np.asarray(self.points) - 1)
        strides = [1] * self.ndim
        for k in range(self.ndim - 2, -1, -1):
            strides[k] = strides[k + 1] * self.points[k + 1]
        self.strides = np.asarray(strides, dtype=np.int64)
        axes = [self.lower[k] + self.spacing[k] * np.arange(self.points[k]) for k in range(self.ndim)]
        mesh = np.meshgrid(*axes, indexing="ij")
        self.nodes = np.stack([m.reshape(-1) for m in mesh], axis=1)

    @property
    def size(self) -> int:
        return int(np.prod(self.points))

    def locate(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(flat node index, in bounds) of states y (N, n); asserts in-bound states lie on nodes."""
        s = (np.asarray(y, dtype=np.float64) - self.lower) / self.spacing
        j = np.rint(s)
        inside = np.all((j >= 0) & (j <= np.asarray(self.points) - 1), axis=1)
        off = np.abs(s - j).max(axis=1)
        assert np.all(off[inside] < ON_NODE), f"a next state is off the nodes by {off[inside].max():.3g} cells"
        # A state beyond the bounds must be beyond by (about) whole cells too, or the grid is not aligned.
        assert np.all(off < ON_NODE), "a next state is off the aligned lattice"
        idx = (np.clip(j, 0, np.asarray(self.points) - 1).astype(np.int64) * self.strides).sum(axis=1)
        return idx, inside

    def index(self, x: Sequence[float]) -> int:
        idx, inside = self.locate(np.asarray(x, dtype=np.float64)[None])
        assert inside[0], f"{x} is not a node"
        return int(idx[0])

    def multi_index(self, x: Sequence[float]) -> tuple[int, ...]:
        return tuple(int(i) for i in np.unravel_index(self.index(x), self.points))


# ---- signed distances (negative inside) --------------------------------------------------------

def sphere_distance(x: np.ndarray, center: Sequence[float], radius: float) -> np.ndarray:
    """|x − c| − r over the sphere's k = len(center) leading axes."""
    c = np.asarray(center, dtype=np.float64)
    d = np.asarray(x, dtype=np.float64)[..., : c.size] - c
    return np.sqrt(np.sum(d * d, axis=-1)) - float(radius)


def box_distance(x: np.ndarray, lower: Sequence[float], upper: Sequence[float]) -> np.ndarray:
    """The exact Euclidean signed distance to the box over its k leading axes. Per axis,
    q = max(lo − x, x − hi) is how far x is beyond that slab (negative: inside it, −q the
    distance to its nearer face). Outside the box: the distance to its nearest point,
    sqrt(Σ max(q, 0)²) (to a corner where x is beyond several slabs, to a face where beyond one);
    inside (every q < 0): minus the distance to the nearest face, max_k q_k."""
    lo, hi = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    y = np.asarray(x, dtype=np.float64)[..., : lo.size]
    q = np.maximum(lo - y, y - hi)
    outside = np.sqrt(np.sum(np.maximum(q, 0.0) ** 2, axis=-1))
    return np.where(np.any(q > 0.0, axis=-1), outside, np.max(q, axis=-1))


def union_distance(x: np.ndarray, spheres=(), boxes=()) -> np.ndarray:
    """min over the shapes of their signed distances: (center, radius) and (lower, upper) pairs."""
    x = np.asarray(x, dtype=np.float64)
    out = np.full(x.shape[:-1], np.inf)
    for c, r in spheres:
        out = np.minimum(out, sphere_distance(x, c, r))
    for lo, hi in boxes:
        out = np.minimum(out, box_distance(x, lo, hi))
    return out


def union_contains(x: np.ndarray, spheres=(), boxes=()) -> np.ndarray:
    """Strict insideness in the union (|x − c| < r; lo < x < hi on every tested axis)."""
    x = np.asarray(x, dtype=np.float64)
    inside = np.zeros(x.shape[:-1], dtype=bool)
    for c, r in spheres:
        c = np.asarray(c, dtype=np.float64)
        inside |= np.sum((x[..., : c.size] - c) ** 2, axis=-1) < float(r) ** 2
    for lo, hi in boxes:
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        y = x[..., : lo.size]
        inside |= np.all((y > lo) & (y < hi), axis=-1)
    return inside


# ---- objectives as (stage, terminal, empty) maps -------------------------------------------------
# stage(x (N, n), u (m,), d (q,), t, z (N,)) -> (N,); terminal(x) -> (N,); empty(x, t) -> (N,)

def min_time_maps(in_target: Callable[[np.ndarray, int], np.ndarray], T: int):
    """φ_t = t in the target (strictly inside), else z; V(·, T) = T; a dead end holds t in the
    target, else 2^30 (never arrives)."""
    return (lambda x, u, d, t, z: np.where(in_target(x, t), float(t), z),
            lambda x: np.full(len(x), float(T)),
            lambda x, t: np.where(in_target(x, t), float(t), DEAD_END_STEPS))


def max_maps(g: Callable[[np.ndarray], np.ndarray]):
    """φ_t = max(g(x), z), V(·, T) = g (the invariant-set objective)."""
    return (lambda x, u, d, t, z: np.maximum(g(x), z), lambda x: g(x), lambda x, t: np.full(len(x), np.inf))


def level_set_maps(kind: str, l: Callable[[np.ndarray], np.ndarray] | None = None,
                   g: Callable[[np.ndarray], np.ndarray] | None = None):
    """reach: min(l, z) / l; avoid: max(g, z) / g; reach_avoid: max(g, min(l, z)) / max(l, g);
    no admissible input: +inf."""
    inf = lambda x, t: np.full(len(x), np.inf)
    if kind == "reach":
        return lambda x, u, d, t, z: np.minimum(l(x), z), lambda x: l(x), inf
    if kind == "avoid":
        return lambda x, u, d, t, z: np.maximum(g(x), z), lambda x: g(x), inf
    if kind == "reach_avoid":
        return (lambda x, u, d, t, z: np.maximum(g(x), np.minimum(l(x), z)),
                lambda x: np.maximum(l(x), g(x)), inf)
    raise KeyError(kind)


def quadratic_cost(n: int, m: int, step_cost=1.0, state_weight=0.0, input_weight=0.0, terminal_weight=0.0,
                   reference=0.0):
    """(ℓ(x, u), ℓ_T(x)): ℓ = step + Σ q_i (x_i − r_i)² + Σ ρ_j u_j², ℓ_T = Σ qf_i (x_i − r_i)²."""
    def vec(v, size):
        a = np.atleast_1d(np.asarray(v, dtype=np.float64))
        return np.full(size, a[0]) if a.size == 1 else a

    q, rho = vec(state_weight, n), vec(input_weight, m)
    qf, r = vec(terminal_weight, n), vec(reference, n)
    running = lambda x, u: float(step_cost) + ((x - r) ** 2 * q).sum(-1) + (np.asarray(u) ** 2 * rho).sum(-1)
    terminal = lambda x: ((x - r) ** 2 * qf).sum(-1)
    return running, terminal


def additive_maps(n: int, m: int, discount: float = 1.0, **quadratic):
    """φ_t = ℓ(x, u) + γ z, V(·, T) = ℓ_T (d enters through f only)."""
    running, terminal = quadratic_cost(n, m, **quadratic)
    return (lambda x, u, d, t, z: running(x, u) + discount * z, terminal, lambda x, t: np.full(len(x), np.inf))


def expectation_formula_maps(n: int, m: int, w: Sequence[float], p: Sequence[float], **quadratic):
    """The `expectation` objective written out, with no disturbance set: φ_t = z Σ_w p(w)
    exp(ℓ(x, u)(1 + w)), V(·, T) = Σ_w p(w) exp(ℓ_T(x)(1 + w)). Use with D = [[0]]."""
    running, terminal = quadratic_cost(n, m, **quadratic)
    w, p = np.asarray(w, dtype=np.float64), np.asarray(p, dtype=np.float64)
    mix = lambda ell: sum(pk * np.exp(ell * (1.0 + wk)) for wk, pk in zip(w, p))
    return (lambda x, u, d, t, z: z * mix(running(x, u)), lambda x: mix(terminal(x)),
            lambda x, t: np.full(len(x), np.inf))


def expectation_game_maps(n: int, m: int, w: Sequence[float], p: Sequence[float], **quadratic):
    """The same objective as a game stage that reads d = w: φ_t(x, u, d, z) = z exp(ℓ(x, u)(1 + d)),
    averaged by the expected mode over D = w with probabilities p (the terminal is the mean)."""
    running, terminal = quadratic_cost(n, m, **quadratic)
    w, p = np.asarray(w, dtype=np.float64), np.asarray(p, dtype=np.float64)
    return (lambda x, u, d, t, z: z * np.exp(running(x, u) * (1.0 + d[0])),
            lambda x: sum(pk * np.exp(terminal(x) * (1.0 + wk)) for wk, pk in zip(w, p)),
            lambda x, t: np.full(len(x), np.inf))


# ---- (a) backward induction on the aligned grid ------------------------------------------------

def backward_induction(grid: AlignedGrid, f, inputs, disturbances, horizon: int, maps, *, mode: str = "worst",
                       probabilities=None, obstacles: Callable[[np.ndarray, int], np.ndarray] | None = None):
    """V (T+1, N) and the minimand Q (T, N, K) of the game on an aligned grid.

    `f(x (N, n), u (m,), d (q,), t) -> (N, n)` in float64; `inputs` (K, m); `disturbances` (J, q);
    `maps` = (stage, terminal, empty) as above; `obstacles(x, t) -> bool (N,)` the hard obstacles
    (strict insideness; None for the level-set objectives, whose obstacles only enter g).
    Q[t, i, k] = max_d φ (worst) or Σ_j p_j φ_j (expected) where input k is admissible at node i,
    +inf elsewhere (and at obstacle nodes); V(i, t) = min_k Q[t, i, k], or `empty` when every Q
    is +inf, +inf inside an obstacle. Raw values: min_time's 2^30 is not capped (see `reported`)."""
    stage, terminal, empty = maps
    x = grid.nodes
    N = grid.size
    U = np.atleast_2d(np.asarray(inputs, dtype=np.float64))
    D = np.asarray(disturbances, dtype=np.float64)
    if D.ndim == 1:
        D = D[:, None]
    J = D.shape[0]
    if mode == "worst":
        assert probabilities is None
        p = np.ones(J)
        counted = np.ones(J, dtype=bool)
    elif mode == "expected":
        p = np.full(J, 1.0 / J) if probabilities is None else np.asarray(probabilities, dtype=np.float64)
        assert p.shape == (J,) and np.all(p >= 0) and abs(p.sum() - 1.0) < 1e-12
        counted = p > 0
    else:
        raise KeyError(mode)
    no_obstacle = lambda y, t: np.zeros(len(y), dtype=bool)
    obstacles = obstacles or no_obstacle
    T = int(horizon)
    V = np.empty((T + 1, N))
    Q = np.full((T, N, U.shape[0]), np.inf)
    V[T] = terminal(x)
    V[T][obstacles(x, T)] = np.inf
    for t in range(T - 1, -1, -1):
        for k, u in enumerate(U):
            ok = np.ones(N, dtype=bool)
            total = np.zeros(N)
            worst = np.full(N, -np.inf)
            for j, d in enumerate(D):
                if not counted[j]:
                    continue
                y = f(x, u, d, t)
                idx, inside = grid.locate(y)
                z = np.where(inside, V[t + 1][idx], np.inf)
                ok &= inside & ~obstacles(y, t + 1) & np.isfinite(z)
                with np.errstate(invalid="ignore"):
                    c = stage(x, u, d, t, np.where(ok, z, 0.0))
                total += np.where(ok, p[j] * c, 0.0)
                worst = np.maximum(worst, np.where(ok, c, -np.inf))
            Q[t, :, k] = np.where(ok, worst if mode == "worst" else total, np.inf)
        best = Q[t].min(axis=1)
        none = ~np.isfinite(best)
        best[none] = empty(x, t)[none]
        blocked = obstacles(x, t)
        best[blocked] = np.inf
        Q[t][blocked] = np.inf
        V[t] = best
    return V, Q


def reported_min_time(V: np.ndarray, horizon: int) -> np.ndarray:
    """What min_time reports: arrival times past the horizon (2^30, obstacle nodes: +inf) are T."""
    return np.minimum(V, float(horizon))


def worst_disturbance(grid: AlignedGrid, f, x, u, disturbances, t: int, stage, next_values) -> int:
    """The lowest index maximising φ_t(x, u, d, V(f(x, u, d), t+1)) over D (admissible u assumed)."""
    x = np.asarray(x, dtype=np.float64)[None]
    scores = []
    for d in np.atleast_2d(np.asarray(disturbances, dtype=np.float64)):
        idx, inside = grid.locate(f(x, u, d, t))
        assert inside[0], "the input is not admissible for every disturbance"
        scores.append(float(stage(x, u, d, t, next_values[idx])[0]))
    return int(np.argmax(scores))  # argmax: the first of equal maxima


# ---- (b) brute force over input and disturbance sequences from one continuous state ------------

def brute_force_level_set(start, f, inputs, disturbances, horizon: int, kind: str, l=None, g=None,
                          lower=None, upper=None) -> float:
    """min_u max_d over all sequences (feedback: the input at each step may depend on the
    disturbances so far — the recursion, not an open-loop min max), of the level-set objective

        J(x, T) = terminal(x);  J(x, t) = combine(x, min_u max_d J(f(x, u, d, t), t+1)),

    reach: combine = min(l, ·), terminal l; avoid: max(g, ·), g; reach_avoid: max(g, min(l, ·)),
    max(l, g). A (u, d) whose next state leaves [lower, upper] (when given) makes u inadmissible;
    no admissible input: +inf. Enumerates (|U||D|)^T leaves, vectorised level by level."""
    U = np.atleast_2d(np.asarray(inputs, dtype=np.float64))
    D = np.asarray(disturbances, dtype=np.float64)
    if D.ndim == 1:
        D = D[:, None]
    K, J = U.shape[0], D.shape[0]
    stage, terminal, _ = level_set_maps(kind, l, g)
    levels = [np.asarray(start, dtype=np.float64)[None]]
    for t in range(horizon):
        X = levels[-1]
        Y = np.empty((X.shape[0], K, J, X.shape[1]))
        for k, j in itertools.product(range(K), range(J)):
            Y[:, k, j] = f(X, U[k], D[j], t)
        levels.append(Y.reshape(-1, X.shape[1]))
    value = terminal(levels[horizon])
    for t in range(horizon - 1, -1, -1):
        X, Y = levels[t], levels[t + 1]
        z = value.reshape(X.shape[0], K, J)
        if lower is not None:
            inside = np.all((Y >= np.asarray(lower)) & (Y <= np.asarray(upper)), axis=1).reshape(X.shape[0], K, J)
            z = np.where(inside, z, np.inf)
        q = z.max(axis=2)  # any disturbance with no value makes the input inadmissible
        m = q.min(axis=1)
        with np.errstate(invalid="ignore"):
            value = np.where(np.isfinite(m), stage(X, None, None, t, np.where(np.isfinite(m), m, 0.0)), np.inf)
    return float(value[0])


# ---- models ------------------------------------------------------------------------------------

def linear_game_model(A, B, E):
    """x(t+1) = A x + B u + E d in float64."""
    A, B, E = (np.asarray(M, dtype=np.float64) for M in (A, B, E))
    return lambda x, u, d, t: x @ A.T + np.asarray(u) @ B.T + np.asarray(d) @ E.T


def integrator_game(x, u, d, t):
    """x + u + d (A = B = E = I)."""
    return x + np.asarray(u) + np.asarray(d)
