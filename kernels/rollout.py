"""Closed-loop rollout: from continuous start states, re-optimise the GBE's right-hand side at
the true state each step (not at the nearest node), one thread per start, all steps in one launch."""


import functools

import warp as wp

from .geometry import inside_bounds_func, node_lookup_funcs, wrap_func
from .games import game_funcs
from .input_search import minimise_func
from .levels import node_levels_func
from .options import KERNEL_OPTIONS, module_options
from .plan import Game, StepPlan
from .regions import region_funcs
from .scene import scene_struct
from .status import NO_ADMISSIBLE_INPUT, RAN_HORIZON, REACHED_TARGET, START_INFEASIBLE
from .types import AxisTables, index_type, input_type, state_type


#: How a game's rollout picks the disturbance of each step.
WORST_DISTURBANCE, RANDOM_DISTURBANCE, GIVEN_DISTURBANCE = 0, 1, 2


@functools.cache
def begin_func(n: int, meshes: bool):
    """`begin(s, t_begin, starts, scene, states_out, length_out, status_out) -> 1 | 0`: whether
    trajectory s takes steps from t_begin — at 0 it starts (its start wrapped into
    states_out[s, 0]; an infeasible one marked and stopped), later it goes on if it is still
    running at t_begin. Its state is then states_out[s, t_begin]."""
    vec = state_type(n)
    Scene = scene_struct(n)
    wrap = wrap_func(n)
    inside_bounds = inside_bounds_func(n)
    contains = region_funcs(n, meshes).contains

    @wp.func
    def begin(s: int, t_begin: int, starts: wp.array(dtype=vec), scene: Scene, states_out: wp.array2d(dtype=vec),
              length_out: wp.array(dtype=wp.int32), status_out: wp.array(dtype=wp.int32)) -> int:
        if t_begin == 0:
            x = wrap(scene.grid, starts[s])
            states_out[s, 0] = x
            length_out[s] = 0
            status_out[s] = RAN_HORIZON
            if contains(scene.obstacles, x, 0.0) != 0 or inside_bounds(scene.grid, x) == 0:
                status_out[s] = START_INFEASIBLE
                return 0
            return 1
        if status_out[s] != RAN_HORIZON or length_out[s] != t_begin:
            return 0
        return 1

    return begin


@functools.cache
def build_rollout_kernel(n: int, m: int, dynamics, stage, plan: StepPlan):
    """Kernel `gbe_rollout`: the sweep's own `minimise` at the true state, step after step, with
    the rollout's plan (`StepPlan.for_rollout`: off the grid, so without per-node tables).
    V(·, t) starts at t · stride in `values` (stride 0: one stationary V, a converged solve).
    In a game, each step's disturbance is the worst for the chosen input (the maximiser of φ,
    lowest index on ties), drawn by the weights with `seed`, or `given[start, t]`.

    One thread per trajectory of `which`, steps t_begin..t_end − 1: t_begin = 0 starts it, a later
    t_begin continues it from its state, status and random state (`rng_io`) — so that a
    distributed rollout hands a trajectory from slab to slab, step by step, with the numbers of
    one launch over every step. `layer_out`: the axis-0 layer of the node nearest its last state."""
    vec = state_type(n)
    ivec = index_type(n)
    uvec = input_type(m)
    Scene = scene_struct(n)
    wrap = wrap_func(n)
    nearest_node, _ = node_lookup_funcs(n)
    plan = plan.for_rollout().kernel_key
    contains = region_funcs(n, plan.meshes).contains
    begin = begin_func(n, plan.meshes)
    node_levels = node_levels_func(n, plan.distances, plan.meshes)
    minimise = minimise_func(n, m, dynamics, stage, plan)
    GAME = plan.game is not Game.NONE
    game = game_funcs(n, m, dynamics, stage, plan) if GAME else None
    outcome = game.outcome if GAME else None
    disturbance = game.disturbance if GAME else None
    game_next_state = game.next_state if GAME else None
    WORST, RANDOM = WORST_DISTURBANCE, RANDOM_DISTURBANCE

    @wp.kernel(module_options=module_options(n), **KERNEL_OPTIONS)
    def gbe_rollout(
        values: wp.array(dtype=wp.float32),
        starts: wp.array(dtype=vec),
        inputs: wp.array(dtype=uvec),
        which: wp.array(dtype=wp.int32),
        t_begin: int,
        t_end: int,
        horizon: int,
        stride: int,
        stop_at_target: int,
        scene: Scene,
        tables: AxisTables,
        disturbance_policy: int,
        seed: int,
        given: wp.array2d(dtype=wp.int32),
        states_out: wp.array2d(dtype=vec),
        inputs_out: wp.array2d(dtype=wp.int32),
        disturbances_out: wp.array2d(dtype=wp.int32),
        length_out: wp.array(dtype=wp.int32),
        status_out: wp.array(dtype=wp.int32),
        rng_io: wp.array(dtype=wp.uint32),
        layer_out: wp.array(dtype=wp.int32),
    ):
        s = which[wp.tid()]
        if begin(s, t_begin, starts, scene, states_out, length_out, status_out) == 0:
            return
        x = states_out[s, t_begin]
        rng = rng_io[s]
        if t_begin == 0:
            rng = wp.rand_init(seed, s)
        off_grid = ivec()
        for t in range(t_begin, t_end):
            now = float(t)
            in_target = contains(scene.target, x, now)
            if stop_at_target != 0 and in_target != 0:
                status_out[s] = REACHED_TARGET
                return
            levels = node_levels(scene, x, now)
            best = minimise(values, (t + 1) * stride, inputs, 0, inputs.shape[0], x, off_grid, t, in_target, levels,
                            scene, tables)
            if best[1] < 0.0:
                status_out[s] = NO_ADMISSIBLE_INPUT
                return
            k = int(best[1])
            if wp.static(GAME):
                j = int(0)
                if disturbance_policy == WORST:
                    j = int(outcome(values, (t + 1) * stride, x, inputs[k], t, in_target, levels, scene)[1])
                elif disturbance_policy == RANDOM:
                    total = float(0.0)
                    for i in range(scene.disturbance_count):
                        total += scene.disturbance_weights[i]
                    r = wp.randf(rng) * total
                    j = scene.disturbance_count - 1
                    for i in range(scene.disturbance_count):
                        r -= scene.disturbance_weights[i]
                        if r < 0.0 and scene.disturbance_weights[i] > 0.0:
                            j = i
                            break
                else:
                    j = given[s, t]
                disturbances_out[s, t] = j
                x = game_next_state(x, inputs[k], disturbance(scene, j), t, scene)
            else:
                x = wrap(scene.grid, dynamics(x, inputs[k], t, scene.dynamics_params))
            inputs_out[s, t] = k
            states_out[s, t + 1] = x
            length_out[s] = t + 1
        rng_io[s] = rng
        layer_out[s] = nearest_node(scene.grid, x)[0]
        if t_end == horizon and stop_at_target != 0 and contains(scene.target, x, float(horizon)) != 0:
            status_out[s] = REACHED_TARGET

    return gbe_rollout


@functools.cache
def build_policy_rollout_kernel(n: int, m: int, dynamics, policy_dtype, meshes: bool = False):
    """Rollout from a stored policy (when V for every t did not fit): the input of the nearest
    grid node at each step. An approximation of the re-optimising rollout, for huge grids.
    Launched as `gbe_rollout` is (`which`, steps t_begin..t_end − 1); in a slab's window the
    nearest node is read at its place there (the slab that owns it advances the trajectory)."""
    vec = state_type(n)
    uvec = input_type(m)
    Scene = scene_struct(n)
    wrap = wrap_func(n)
    nearest_node, local_index = node_lookup_funcs(n)
    contains = region_funcs(n, meshes).contains
    begin = begin_func(n, meshes)

    @wp.kernel(**KERNEL_OPTIONS)
    def gbe_policy_rollout(
        policy: wp.array(dtype=policy_dtype),
        starts: wp.array(dtype=vec),
        inputs: wp.array(dtype=uvec),
        which: wp.array(dtype=wp.int32),
        t_begin: int,
        t_end: int,
        horizon: int,
        stride: int,
        stop_at_target: int,
        scene: Scene,
        states_out: wp.array2d(dtype=vec),
        inputs_out: wp.array2d(dtype=wp.int32),
        length_out: wp.array(dtype=wp.int32),
        status_out: wp.array(dtype=wp.int32),
        layer_out: wp.array(dtype=wp.int32),
    ):
        s = which[wp.tid()]
        grid = scene.grid
        if begin(s, t_begin, starts, scene, states_out, length_out, status_out) == 0:
            return
        x = states_out[s, t_begin]
        for t in range(t_begin, t_end):
            if stop_at_target != 0 and contains(scene.target, x, float(t)) != 0:
                status_out[s] = REACHED_TARGET
                return
            k_best = int(policy[t * stride + local_index(grid, nearest_node(grid, x))])
            if k_best == scene.no_input:
                status_out[s] = NO_ADMISSIBLE_INPUT
                return
            y = wrap(grid, dynamics(x, inputs[k_best], t, scene.dynamics_params))
            if contains(scene.obstacles, y, float(t + 1)) != 0:
                status_out[s] = NO_ADMISSIBLE_INPUT
                return
            x = y
            inputs_out[s, t] = k_best
            states_out[s, t + 1] = x
            length_out[s] = t + 1
        layer_out[s] = nearest_node(grid, x)[0]
        if t_end == horizon and stop_at_target != 0 and contains(scene.target, x, float(horizon)) != 0:
            status_out[s] = REACHED_TARGET

    return gbe_policy_rollout


@functools.cache
def build_input_values_kernel(n: int, m: int, dynamics, stage, plan: StepPlan):
    """Kernel `gbe_input_values`: for each (state, input) pair, the minimand of the GBE at time t —
    φ_t(x, u, V(f(x, u), t + 1)), folded over D in a game — or +inf where u is not admissible
    (the safety filter's query, Solution.safe_inputs): the sweep's `minimise` over one input."""
    vec = state_type(n)
    ivec = index_type(n)
    uvec = input_type(m)
    Scene = scene_struct(n)
    wrap = wrap_func(n)
    plan = plan.for_rollout().kernel_key
    contains = region_funcs(n, plan.meshes).contains
    node_levels = node_levels_func(n, plan.distances, plan.meshes)
    minimise = minimise_func(n, m, dynamics, stage, plan)

    @wp.kernel(module_options=module_options(n), **KERNEL_OPTIONS)
    def gbe_input_values(
        values: wp.array(dtype=wp.float32),
        base: int,
        states: wp.array(dtype=vec),
        inputs: wp.array(dtype=uvec),
        t: int,
        scene: Scene,
        tables: AxisTables,
        values_out: wp.array2d(dtype=wp.float32),
    ):
        s, k = wp.tid()
        x = wrap(scene.grid, states[s])
        now = float(t)
        best = minimise(values, base, inputs, k, k + 1, x, ivec(), t, contains(scene.target, x, now),
                        node_levels(scene, x, now), scene, tables)
        values_out[s, k] = best[0] if best[1] >= 0.0 else wp.inf

    return gbe_input_values
