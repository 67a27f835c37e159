"""Representation maps φ_t (paper §3.3) as `wp.func`s with the common signatures

    stage(x, u, d, t, z, in_target, levels, params) -> φ_t(x, u, d, z)
    terminal(x, d, t, in_target, levels, params)    -> φ_T(x, d)       (t = T)
    empty(x, t, in_target, levels, params)          -> V(x, t) when Γ(x, t) is empty

`d` is the disturbance (a zero vector of length 1 without one; games.py folds the maps over
the disturbance set). `in_target` (0/1) and `levels` are computed by the kernel once per node,
not per input: levels = (g_t(x) of the keep-in regions, the signed distance l(x) to the target,
the avoid level −(signed distance to the obstacles)); the last two only for the level-set
objectives, which read them (kernels/levels.py). The running cost ℓ of the additive
family is ℓ(x,u) = step + Σ q_i (x_i − r_i)² + Σ ρ_j u_j², ℓ_T(x) = Σ qf_i (x_i − r_i)², with
params = [step, q(n), ρ(m), qf(n), r(n), extra...]."""


import functools

import warp as wp

from .types import disturbance_type, input_type, state_type


#: What a min_time dead end (off the target, no admissible input) holds: "arrives after 2^30
#: steps", more than any horizon (MAX_HORIZON = 10^7), so a next state read partly from one costs
#: that share of it, and reports as the cap. Not +inf: being read partly from a dead end is a bad
#: move, not an impossible one (docs/semantics.md: +inf would cascade over coarse grids).
DEAD_END_STEPS = float(2**30)


def quadratic_param_count(n: int, m: int) -> int:
    return 1 + 3 * n + m


@functools.cache
def _quadratic_costs(n: int, m: int):
    vec = state_type(n)
    uvec = input_type(m)

    @wp.func
    def running_cost(x: vec, u: uvec, params: wp.array(dtype=wp.float32)) -> float:
        c = params[0]
        for i in range(n):
            d = x[i] - params[1 + 2 * n + m + i]
            c += params[1 + i] * d * d
        for j in range(m):
            c += params[1 + n + j] * u[j] * u[j]
        return c

    @wp.func
    def terminal_cost(x: vec, params: wp.array(dtype=wp.float32)) -> float:
        c = float(0.0)
        for i in range(n):
            d = x[i] - params[1 + 2 * n + m + i]
            c += params[1 + n + m + i] * d * d
        return c

    return running_cost, terminal_cost


#: Where each node term sits in `levels`.
KEEP_IN, TARGET_DISTANCE, AVOID_LEVEL = 0, 1, 2
#: The objectives that read the signed distances of `levels` (their obstacles are the avoid set).
LEVEL_SET_KINDS = ("reach", "avoid", "reach_avoid")


def objective_funcs(kind: str, n: int, m: int, q: int = 0):
    """(stage, terminal, empty) for a built-in objective kind, with disturbances of q coordinates
    (one cached set per (kind, n, m, q), however it is asked for)."""
    return _objective_funcs(kind, int(n), int(m), max(int(q), 1))


@functools.cache
def _objective_funcs(kind: str, n: int, m: int, q: int):
    vec = state_type(n)
    uvec = input_type(m)
    dvec = disturbance_type(q)
    running_cost, terminal_cost = _quadratic_costs(n, m)
    extra = quadratic_param_count(n, m)
    P = wp.array(dtype=wp.float32)

    @wp.func
    def unbounded(x: vec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
        return wp.inf

    if kind == "additive":

        @wp.func
        def stage(x: vec, u: uvec, d: dvec, t: int, z: float, in_target: int, levels: wp.vec3, params: P) -> float:
            """Classic Bellman with a discount γ (params[extra], 1 by default): φ_t = c_t(x, u) + γ z."""
            return running_cost(x, u, params) + params[extra] * z

        @wp.func
        def terminal(x: vec, d: dvec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
            return terminal_cost(x, params)

        return stage, terminal, unbounded

    if kind == "max":

        @wp.func
        def stage(x: vec, u: uvec, d: dvec, t: int, z: float, in_target: int, levels: wp.vec3, params: P) -> float:
            """Pointwise maximum: φ_t = max(g_t(x), z); V(x,0) < 0 is the invariant set."""
            return wp.max(levels[0], z)

        @wp.func
        def terminal(x: vec, d: dvec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
            return levels[0]

        return stage, terminal, unbounded

    if kind == "min_time":

        @wp.func
        def stage(x: vec, u: uvec, d: dvec, t: int, z: float, in_target: int, levels: wp.vec3, params: P) -> float:
            """Minimum-time target entry: φ_t = t if x ∈ S else z."""
            if in_target != 0:
                return float(t)
            return z

        @wp.func
        def terminal(x: vec, d: dvec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
            return float(t)

        @wp.func
        def empty(x: vec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
            """No admissible input: arrived if in S, else a dead end (reported as the cap T)."""
            if in_target != 0:
                return float(t)
            return wp.static(DEAD_END_STEPS)

        return stage, terminal, empty

    if kind == "min_time_to_go":

        @wp.func
        def stage(x: vec, u: uvec, d: dvec, t: int, z: float, in_target: int, levels: wp.vec3, params: P) -> float:
            """Steps to the target, for the fixed point of min_time (convergence.py): 0 in S, else
            one more than at the next state, capped at params[0] ("not reached")."""
            if in_target != 0:
                return 0.0
            return wp.min(params[0], 1.0 + z)

        @wp.func
        def terminal(x: vec, d: dvec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
            return params[0]

        @wp.func
        def empty(x: vec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
            """A dead end never arrives: the cap, like every node not reached."""
            if in_target != 0:
                return 0.0
            return params[0]

        return stage, terminal, empty

    if kind == "stopped_additive":

        @wp.func
        def stop_probability(in_target: int, params: P) -> float:
            if in_target != 0:
                return params[extra]
            return params[extra + 1]

        @wp.func
        def stage(x: vec, u: uvec, d: dvec, t: int, z: float, in_target: int, levels: wp.vec3, params: P) -> float:
            """Stochastically stopped additive cost: φ_t = c_t + (1 − p_t) z."""
            return running_cost(x, u, params) + (1.0 - stop_probability(in_target, params)) * z

        @wp.func
        def terminal(x: vec, d: dvec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
            return terminal_cost(x, params) * params[extra + 2]

        return stage, terminal, unbounded

    if kind == "expectation":

        @wp.func
        def stage(x: vec, u: uvec, d: dvec, t: int, z: float, in_target: int, levels: wp.vec3, params: P) -> float:
            """Multiplicative cost under the disturbance w = d[0] (the expected game averages it):
            φ_t = c_t(x, u, w) z, c_t = exp(ℓ(x, u)(1 + w))."""
            return wp.exp(running_cost(x, u, params) * (1.0 + d[0])) * z

        @wp.func
        def terminal(x: vec, d: dvec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
            return wp.exp(terminal_cost(x, params) * (1.0 + d[0]))

        return stage, terminal, unbounded

    if kind == "reach":

        @wp.func
        def stage(x: vec, u: uvec, d: dvec, t: int, z: float, in_target: int, levels: wp.vec3, params: P) -> float:
            """Reach: φ_t = min(l(x), z); V <= 0 where the target can be reached by T."""
            return wp.min(levels[TARGET_DISTANCE], z)

        @wp.func
        def terminal(x: vec, d: dvec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
            return levels[TARGET_DISTANCE]

        return stage, terminal, unbounded

    if kind == "avoid":

        @wp.func
        def stage(x: vec, u: uvec, d: dvec, t: int, z: float, in_target: int, levels: wp.vec3, params: P) -> float:
            """Avoid: φ_t = max(g(x), z); V <= 0 where the obstacles can be avoided until T."""
            return wp.max(levels[AVOID_LEVEL], z)

        @wp.func
        def terminal(x: vec, d: dvec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
            return levels[AVOID_LEVEL]

        return stage, terminal, unbounded

    if kind == "reach_avoid":

        @wp.func
        def stage(x: vec, u: uvec, d: dvec, t: int, z: float, in_target: int, levels: wp.vec3, params: P) -> float:
            """Reach-avoid: φ_t = max(g(x), min(l(x), z)); V <= 0 where the target can be reached by
            T without touching an obstacle on the way."""
            return wp.max(levels[AVOID_LEVEL], wp.min(levels[TARGET_DISTANCE], z))

        @wp.func
        def terminal(x: vec, d: dvec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
            return wp.max(levels[AVOID_LEVEL], levels[TARGET_DISTANCE])

        return stage, terminal, unbounded

    if kind == "sqrt":

        @wp.func
        def stage(x: vec, u: uvec, d: dvec, t: int, z: float, in_target: int, levels: wp.vec3, params: P) -> float:
            """The paper's §5 map φ_t = sqrt(x + u + z) (sums over coordinates; clamped at 0)."""
            s = z
            for i in range(n):
                s += x[i]
            for j in range(m):
                s += u[j]
            return wp.sqrt(wp.max(s, 0.0))

        @wp.func
        def terminal(x: vec, d: dvec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
            s = float(0.0)
            for i in range(n):
                s += x[i]
            return wp.sqrt(wp.max(s, 0.0))

        return stage, terminal, unbounded

    raise KeyError(kind)


@functools.cache
def default_empty_func(n: int):
    """V = +inf where no input is admissible (user objectives that do not say otherwise)."""
    vec = state_type(n)

    @wp.func
    def unbounded(x: vec, t: int, in_target: int, levels: wp.vec3, params: wp.array(dtype=wp.float32)) -> float:
        return wp.inf

    return unbounded


@functools.cache
def custom_funcs(stage, terminal, empty, n: int, m: int, q: int, stage_reads_d: bool):
    """A user's maps (gbe_warp.objectives.custom: `keep_in` for `levels`, and `d` only in a game's
    stage when `stage_reads_d`) in the common signatures."""
    vec = state_type(n)
    uvec = input_type(m)
    dvec = disturbance_type(q)
    P = wp.array(dtype=wp.float32)

    if stage_reads_d:

        @wp.func
        def common_stage(x: vec, u: uvec, d: dvec, t: int, z: float, in_target: int, levels: wp.vec3,
                         params: P) -> float:
            return stage(x, u, d, t, z, in_target, levels[KEEP_IN], params)
    else:

        @wp.func
        def common_stage(x: vec, u: uvec, d: dvec, t: int, z: float, in_target: int, levels: wp.vec3,
                         params: P) -> float:
            return stage(x, u, t, z, in_target, levels[KEEP_IN], params)

    @wp.func
    def common_terminal(x: vec, d: dvec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
        return terminal(x, t, in_target, levels[KEEP_IN], params)

    if empty is None:
        return common_stage, common_terminal, default_empty_func(n)

    @wp.func
    def common_empty(x: vec, t: int, in_target: int, levels: wp.vec3, params: P) -> float:
        return empty(x, t, in_target, levels[KEEP_IN], params)

    return common_stage, common_terminal, common_empty
