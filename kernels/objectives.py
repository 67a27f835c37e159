"""Representation maps φ_t (paper §3.3) as `wp.func`s with the common signatures

    stage(x, u, t, z, in_target, keep_in, params) -> φ_t(x, u, z)
    terminal(x, t, in_target, keep_in, params)    -> φ_T(x)          (t = T)
    empty(x, t, in_target, keep_in, params)       -> V(x, t) when Γ(x, t) is empty

`in_target` (0/1) and `keep_in` (g_t(x)) are computed by the kernel from the scene's target
and keep-in regions, once per node and not per input. The running cost ℓ of the additive
family is ℓ(x,u) = step + Σ q_i (x_i − r_i)² + Σ ρ_j u_j², ℓ_T(x) = Σ qf_i (x_i − r_i)², with
params = [step, q(n), ρ(m), qf(n), r(n), extra...]."""


import functools

import warp as wp

from .types import input_type, state_type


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


@functools.cache
def objective_funcs(kind: str, n: int, m: int):
    """(stage, terminal, empty) for a built-in objective kind."""
    vec = state_type(n)
    uvec = input_type(m)
    running_cost, terminal_cost = _quadratic_costs(n, m)
    extra = quadratic_param_count(n, m)
    P = wp.array(dtype=wp.float32)

    @wp.func
    def unbounded(x: vec, t: int, in_target: int, keep_in: float, params: P) -> float:
        return wp.inf

    if kind == "additive":

        @wp.func
        def stage(x: vec, u: uvec, t: int, z: float, in_target: int, keep_in: float, params: P) -> float:
            """Classic Bellman with a discount γ (params[extra], 1 by default): φ_t = c_t(x, u) + γ z."""
            return running_cost(x, u, params) + params[extra] * z

        @wp.func
        def terminal(x: vec, t: int, in_target: int, keep_in: float, params: P) -> float:
            return terminal_cost(x, params)

        return stage, terminal, unbounded

    if kind == "max":

        @wp.func
        def stage(x: vec, u: uvec, t: int, z: float, in_target: int, keep_in: float, params: P) -> float:
            """Pointwise maximum: φ_t = max(g_t(x), z); V(x,0) < 0 is the invariant set."""
            return wp.max(keep_in, z)

        @wp.func
        def terminal(x: vec, t: int, in_target: int, keep_in: float, params: P) -> float:
            return keep_in

        return stage, terminal, unbounded

    if kind == "min_time":

        @wp.func
        def stage(x: vec, u: uvec, t: int, z: float, in_target: int, keep_in: float, params: P) -> float:
            """Minimum-time target entry: φ_t = t if x ∈ S else z."""
            if in_target != 0:
                return float(t)
            return z

        @wp.func
        def terminal(x: vec, t: int, in_target: int, keep_in: float, params: P) -> float:
            return float(t)

        @wp.func
        def empty(x: vec, t: int, in_target: int, keep_in: float, params: P) -> float:
            """No admissible input: arrived if in S, else a dead end (reported as the cap T)."""
            if in_target != 0:
                return float(t)
            return wp.static(DEAD_END_STEPS)

        return stage, terminal, empty

    if kind == "min_time_to_go":

        @wp.func
        def stage(x: vec, u: uvec, t: int, z: float, in_target: int, keep_in: float, params: P) -> float:
            """Steps to the target, for the fixed point of min_time (convergence.py): 0 in S, else
            one more than at the next state, capped at params[0] ("not reached")."""
            if in_target != 0:
                return 0.0
            return wp.min(params[0], 1.0 + z)

        @wp.func
        def terminal(x: vec, t: int, in_target: int, keep_in: float, params: P) -> float:
            return params[0]

        @wp.func
        def empty(x: vec, t: int, in_target: int, keep_in: float, params: P) -> float:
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
        def stage(x: vec, u: uvec, t: int, z: float, in_target: int, keep_in: float, params: P) -> float:
            """Stochastically stopped additive cost: φ_t = c_t + (1 − p_t) z."""
            return running_cost(x, u, params) + (1.0 - stop_probability(in_target, params)) * z

        @wp.func
        def terminal(x: vec, t: int, in_target: int, keep_in: float, params: P) -> float:
            return terminal_cost(x, params) * params[extra + 2]

        return stage, terminal, unbounded

    if kind == "expectation":

        @wp.func
        def stage(x: vec, u: uvec, t: int, z: float, in_target: int, keep_in: float, params: P) -> float:
            """Multiplicative cost under a discrete disturbance: φ_t = Σ_w p(w) c_t(x,u,w) z,
            c_t = exp(ℓ(x,u)(1 + w))."""
            ell = running_cost(x, u, params)
            count = int(params[extra])
            acc = float(0.0)
            for k in range(count):
                acc += params[extra + 1 + count + k] * wp.exp(ell * (1.0 + params[extra + 1 + k]))
            return acc * z

        @wp.func
        def terminal(x: vec, t: int, in_target: int, keep_in: float, params: P) -> float:
            ell = terminal_cost(x, params)
            count = int(params[extra])
            acc = float(0.0)
            for k in range(count):
                acc += params[extra + 1 + count + k] * wp.exp(ell * (1.0 + params[extra + 1 + k]))
            return acc

        return stage, terminal, unbounded

    if kind == "sqrt":

        @wp.func
        def stage(x: vec, u: uvec, t: int, z: float, in_target: int, keep_in: float, params: P) -> float:
            """The paper's §5 map φ_t = sqrt(x + u + z) (sums over coordinates; clamped at 0)."""
            s = z
            for i in range(n):
                s += x[i]
            for j in range(m):
                s += u[j]
            return wp.sqrt(wp.max(s, 0.0))

        @wp.func
        def terminal(x: vec, t: int, in_target: int, keep_in: float, params: P) -> float:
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
    def unbounded(x: vec, t: int, in_target: int, keep_in: float, params: wp.array(dtype=wp.float32)) -> float:
        return wp.inf

    return unbounded
