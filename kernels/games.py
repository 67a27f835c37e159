"""The GBE's right-hand side against a finite disturbance set D — a plan piece in place of
input_search.py's minimise when the problem has one (`StepPlan.game`):

    outcome(x, u)  = max over d in D   of φ_t(x, u, d, V(f(x, u, d, t), t + 1))      (worst)
                   = Σ_j p_j φ_t(x, u, d_j, V(f(x, u, d_j, t), t + 1))              (expected)
    minimise(...)  = min over admissible u_k, k_begin <= k < k_end, of outcome(x, u_k)

An input is admissible only if every d (of positive weight) leads inside the grid, outside the
obstacles at t + 1, to a next state that reads a value; a single d that does not makes the
outcome +inf. When f does not read d (it enters φ only) the next state and its value are
computed once per input. The interpolation is the corner blend (interpolation.py), so the rule
of what obstacle nodes contribute is the same as in every other plan."""

import functools

import warp as wp

from .floats import infinite
from .geometry import wrap_func
from .interpolation import blend_func, locate_func
from .plan import Game, ObstacleTest, StepPlan
from .regions import region_funcs
from .scene import scene_struct
from .types import AxisTables, disturbance_type, index_type, input_type, state_type


@functools.cache
def disturbance_func(n: int, q: int):
    """`disturbance(scene, j) -> d`: row j of the scene's disturbance set D (q coordinates)."""
    dvec = disturbance_type(q)
    Scene = scene_struct(n)
    Q = int(q)

    @wp.func
    def disturbance(scene: Scene, j: int) -> dvec:
        d = dvec()
        for c in range(Q):
            d[c] = scene.disturbances[j * Q + c]
        return d

    return disturbance


class GameFuncs:
    """`minimise` (the signature of input_search.minimise_func's) and `outcome(value_next, base,
    x, u, t, in_target, levels, scene) -> vec2(outcome or +inf, the index of the worst d)`,
    `disturbance(scene, j) -> d`, `next_state(x, u, d, t, scene) -> y` for the rollout."""

    def __init__(self, minimise, outcome, disturbance, next_state):
        self.minimise = minimise
        self.outcome = outcome
        self.disturbance = disturbance
        self.next_state = next_state


@functools.cache
def game_funcs(n: int, m: int, dynamics, stage, plan: StepPlan) -> GameFuncs:
    if plan.game is Game.NONE or plan.obstacles not in (ObstacleTest.NONE, ObstacleTest.EACH):
        raise ValueError(f"a game's plan tests obstacles at every next state or has none: {plan}")
    vec = state_type(n)
    ivec = index_type(n)
    uvec = input_type(m)
    Q = plan.disturbance_dim
    dvec = disturbance_type(Q)
    Scene = scene_struct(n)
    wrap = wrap_func(n)
    locate = locate_func(n)
    blend = blend_func(n, plan.slab)
    contains = region_funcs(n, plan.meshes).contains
    WORST = plan.game is Game.WORST
    EACH = plan.obstacles is ObstacleTest.EACH
    DISTURBED = bool(plan.disturbed_dynamics)
    disturbance = disturbance_func(n, Q)

    @wp.func
    def next_state(x: vec, u: uvec, d: dvec, t: int, scene: Scene) -> vec:
        if wp.static(DISTURBED):
            return wrap(scene.grid, dynamics(x, u, d, t, scene.dynamics_params))
        else:
            return wrap(scene.grid, dynamics(x, u, t, scene.dynamics_params))

    @wp.func
    def value_at(value_next: wp.array(dtype=wp.float32), base: int, y: vec, t: int, scene: Scene) -> float:
        """V(y, t + 1), or +inf where y is outside the grid, inside an obstacle or reads no value."""
        if wp.static(EACH):
            if contains(scene.obstacles, y, float(t + 1)) != 0:
                return wp.inf
        low = ivec()
        high = ivec()
        frac = vec()
        for a in range(n):
            cell = locate(scene.grid, a, y[a])
            if cell[0] == 0.0:
                return wp.inf
            low[a] = int(cell[1])
            high[a] = int(cell[2])
            frac[a] = cell[3]
        return blend(value_next, base, scene.grid, low, high, frac)

    @wp.func
    def outcome(value_next: wp.array(dtype=wp.float32), base: int, x: vec, u: uvec, t: int, in_target: int,
                levels: wp.vec3, scene: Scene) -> wp.vec2:
        total = float(0.0)
        worst = float(-wp.inf)
        worst_j = int(-1)
        z = float(0.0)
        if wp.static(not DISTURBED):
            z = value_at(value_next, base, next_state(x, u, dvec(), t, scene), t, scene)
            if infinite(z):
                return wp.vec2(wp.inf, 0.0)
        for j in range(scene.disturbance_count):
            w = scene.disturbance_weights[j]
            if w == 0.0:
                continue
            d = disturbance(scene, j)
            if wp.static(DISTURBED):
                z = value_at(value_next, base, next_state(x, u, d, t, scene), t, scene)
                if infinite(z):
                    return wp.vec2(wp.inf, float(j))
            c = stage(x, u, d, t, z, in_target, levels, scene.objective_params)
            if c > worst or worst_j < 0:
                worst = c
                worst_j = j
            total += w * c
        if wp.static(WORST):
            return wp.vec2(worst, float(worst_j))
        else:
            return wp.vec2(total, float(worst_j))

    @wp.func
    def minimise(value_next: wp.array(dtype=wp.float32), base: int, inputs: wp.array(dtype=uvec), k_begin: int,
                 k_end: int, x: vec, node: ivec, t: int, in_target: int, levels: wp.vec3, scene: Scene,
                 tables: AxisTables) -> wp.vec2:
        best = float(wp.inf)
        best_input = int(-1)
        for k in range(k_begin, k_end):
            c = outcome(value_next, base, x, inputs[k], t, in_target, levels, scene)[0]
            if c < best:
                best = c
                best_input = k
        return wp.vec2(best, float(best_input))

    return GameFuncs(minimise, outcome, disturbance, next_state)
