"""The right-hand side of the GBE at one state, over a block of inputs — the part every step
kernel and the rollout share:

    minimise(...) = (min over u_k in Γ(x, t), k_begin <= k < k_end, of φ_t(x, u_k, V(f(x, u_k, t), t + 1)),
                     the lowest minimising k, or -1 when no input is admissible)

assembled from the plan's pieces: where the inputs take the node (moves.py), the obstacle test
(obstacle_tests.py), the interpolation of V (interpolation.py) and φ_t (`stage`). Input-free
axes are located once, from the block's first input. Why the runs are exact: docs/kernels.md."""

import functools

import warp as wp

from .floats import infinite
from .geometry import wrap_func
from .interpolation import (
    blend_func,
    combine_layers,
    layer_cache_func,
    locate_func,
)
from .loads import load_vec2, load_vec4, load_vec4i
from .moves import axis_mask, move_funcs
from .obstacle_tests import axis_shares, obstacle_test_funcs
from .plan import Game, Interpolation, ObstacleTest, StepPlan
from .regions import candidate_type
from .scene import scene_struct
from .stencil import stencil_search_func
from .types import AxisTables, disturbance_type, index_type, input_type, state_type


@functools.cache
def minimise_func(n: int, m: int, dynamics, stage, plan: StepPlan):
    """`minimise(value_next, base, inputs, k_begin, k_end, x, node, t, in_target, levels, scene,
    tables) -> vec2(best value, best input index or -1)`; V(·, t+1) starts at `base` in
    `value_next`. A game's plan takes the min over u of games.py's outcome over d instead."""
    if plan.game is not Game.NONE:
        from .games import game_funcs

        return game_funcs(n, m, dynamics, stage, plan).minimise
    vec = state_type(n)
    dvec = disturbance_type(plan.disturbance_dim)
    ivec = index_type(n)
    uvec = input_type(m)
    Scene = scene_struct(n)
    cvec = candidate_type()
    wrap = wrap_func(n)
    locate = locate_func(n)
    blend = blend_func(n, plan.slab)
    next_state, next_cell = move_funcs(n, m, dynamics, plan.free_axes, plan.table_axes)
    prepare, blocked = obstacle_test_funcs(plan.obstacles, n, m, dynamics, plan.free_axes, plan.table_axes,
                                           plan.meshes, plan.input_points, plan.node_flags)
    FREE = axis_mask(plan.free_axes)
    TABLE = axis_mask(plan.table_axes) & ~FREE
    MOVING = [a for a in range(n) if (FREE >> a) & 1 == 0]
    # The stencil's nodes whose window is too wide take the layer cache.
    LAYERS = plan.interpolation in (Interpolation.LAYERS, Interpolation.RUNS, Interpolation.STENCIL) and len(MOVING) >= 1
    RUNS = plan.interpolation is Interpolation.RUNS
    SPLIT = plan.split
    STENCIL = plan.interpolation is Interpolation.STENCIL
    AXIS = MOVING[-1] if LAYERS else 0
    OTHERS = axis_mask(MOVING[:-1]) if LAYERS else 0
    empty_cache, cached_layer, lookup = layer_cache_func(n, AXIS, OTHERS, plan.slab)
    HOIST = plan.obstacles is ObstacleTest.HOIST
    HOISTED = plan.obstacles in (ObstacleTest.HOIST, ObstacleTest.NONE)
    PREPASS = FREE != 0 or plan.obstacles is ObstacleTest.HOIST
    # y itself is needed for a test at y, or for an axis neither input-free nor tabulated.
    NEED_Y = plan.obstacles in (ObstacleTest.CULL, ObstacleTest.EACH) or (FREE | TABLE) != (1 << n) - 1
    if RUNS and not (LAYERS and OTHERS == 0 and (TABLE >> AXIS) & 1 and HOISTED and not NEED_Y):
        raise ValueError(f"input runs need one tabulated moving axis and no per-input obstacle test: {plan}")

    @wp.func
    def input_runs(value_next: wp.array(dtype=wp.float32), base: int, inputs: wp.array(dtype=uvec), k_begin: int,
                   k_end: int, x: vec, node: ivec, t: int, in_target: int, levels: wp.vec3, scene: Scene,
                   tables: AxisTables, low: ivec, high: ivec, frac: vec) -> wp.vec2:
        """The inputs of a node fall into runs sharing the moving axis's cell with non-decreasing
        weights (`gbe_input_runs`); V along a run is monotone in the weight, so φ over a run is
        smallest at its first or its last input. Which input of the best run first takes its
        value is found once a node, after the runs (not once for every run that betters the
        best: 0.88× the CPU step's time, docs/kernels.md)."""
        grid = scene.grid
        best = float(wp.inf)
        best_input = int(-1)
        walk_first = int(-1)  # the best run's first input that reads a value (the walk's end)
        walk_low = wp.vec2()
        walk_high = wp.vec2()
        cache = empty_cache()
        count = inputs.shape[0]
        j = node[AXIS]
        cells_at = (AXIS * count) * tables.points + j
        for r in range(tables.run_counts[j]):
            run = load_vec4i(tables.runs, r * tables.points + j)
            ends = load_vec2(tables.run_weights, r * tables.points + j)
            k0 = run[0]
            k1 = run[1]
            f0 = ends[0]
            f1 = ends[1]
            if wp.static(SPLIT):  # a block of the inputs: the runs that overlap it, cut to it
                if run[0] >= k_end:  # the runs are in input order: none after this is the block's
                    break
                k0 = wp.max(run[0], k_begin)
                k1 = wp.min(run[1], k_end - 1)
                if k0 > k1:
                    continue
                if k1 != run[1]:
                    f1 = load_vec4(tables.cells, cells_at + k1 * tables.points)[3]
                if k0 != run[0]:
                    f0 = load_vec4(tables.cells, cells_at + k0 * tables.points)[3]
            low_layer = cached_layer(value_next, base, grid, low, high, frac, run[2], cache.index_a, cache.value_a,
                                     cache.index_b, cache.value_b)
            cache.index_a = run[2]
            cache.value_a = low_layer
            high_layer = wp.vec2(0.0, 0.0)
            if f1 > 0.0:
                high_layer = cached_layer(value_next, base, grid, low, high, frac, run[3], cache.index_b,
                                          cache.value_b, cache.index_a, cache.value_a)
                cache.index_b = run[3]
                cache.value_b = high_layer
            # The inputs of the run that read a value form one stretch of it, ending at its last
            # input (a run's weights are below 1 and non-decreasing); V is monotone in the weight
            # over it, so the best is at one of its ends. Every input reads one where the low
            # layer holds a value (the usual case); else those weighting the high layer, if it does.
            k = k0
            if low_layer[1] <= 0.0:
                if high_layer[1] <= 0.0:
                    continue
                while f0 <= 0.0:
                    k = k + 1
                    f0 = load_vec4(tables.cells, cells_at + k * tables.points)[3]
            c = stage(x, inputs[k], dvec(), t,
                      combine_layers(low_layer, high_layer, f0),
                      in_target, levels, scene.objective_params)
            k_best = k
            if k1 > k:
                c_last = stage(x, inputs[k1], dvec(), t, combine_layers(low_layer, high_layer, f1),
                               in_target, levels, scene.objective_params)
                if c_last < c:  # the run's least is its last input's: the inputs before it may take it too
                    c = c_last
                    k_best = k1
            if c < best:
                best = c
                best_input = k_best
                walk_first = k
                walk_low = low_layer
                walk_high = high_layer
        # Ties keep the lowest input: the best run's inputs before its last that take the same
        # value (a stretch ending at the last: V is monotone along the run), walked once a node.
        while best_input > walk_first:
            f_prev = load_vec4(tables.cells, cells_at + (best_input - 1) * tables.points)[3]
            c_prev = stage(x, inputs[best_input - 1], dvec(), t, combine_layers(walk_low, walk_high, f_prev),
                           in_target, levels, scene.objective_params)
            if c_prev != best:
                break
            best_input = best_input - 1
        return wp.vec2(best, float(best_input))

    @wp.func
    def consider(best: wp.vec2, k: int, z: float, x: vec, y0: vec, node: ivec, t: int, in_target: int,
                 levels: wp.vec3, scene: Scene, tables: AxisTables, inputs: wp.array(dtype=uvec), cand: cvec,
                 test: int) -> wp.vec2:
        """The stencil's per-input part: input k, whose next state reads V = z, if admissible and
        better; `test` 0: the stencil has tested its next state against the obstacles already."""
        if test != 0:
            y = y0
            if wp.static(NEED_Y):
                y = next_state(x, y0, node, k, t, inputs, scene, tables)
            if blocked(cand, k, y, t, scene, tables) != 0:
                return best
        c = stage(x, inputs[k], dvec(), t, z, in_target, levels, scene.objective_params)
        if c < best[0]:
            return wp.vec2(c, float(k))
        return best

    shares = axis_shares(n, m, plan.input_points, plan.meshes) \
        if STENCIL and plan.obstacles is ObstacleTest.CULL else None
    stencil_search = stencil_search_func(n, plan.input_points, plan.slab, consider, shares,
                                         plan.obstacles is ObstacleTest.MASK) if STENCIL else None

    @wp.func
    def minimise(value_next: wp.array(dtype=wp.float32), base: int, inputs: wp.array(dtype=uvec), k_begin: int,
                 k_end: int, x: vec, node: ivec, t: int, in_target: int, levels: wp.vec3, scene: Scene,
                 tables: AxisTables) -> wp.vec2:
        grid = scene.grid
        low = ivec()
        high = ivec()
        frac = vec()
        best = float(wp.inf)
        best_input = int(-1)
        y0 = x
        if wp.static(PREPASS):
            y0 = wrap(grid, dynamics(x, inputs[k_begin], t, scene.dynamics_params))
            for a in range(n):
                if (FREE >> a) & 1 != 0:
                    cell = locate(grid, a, y0[a])
                    if cell[0] == 0.0:
                        return wp.vec2(best, -1.0)
                    low[a] = int(cell[1])
                    high[a] = int(cell[2])
                    frac[a] = cell[3]
        cand = prepare(x, y0, node, k_begin, k_end, t, inputs, scene, tables)
        if wp.static(HOIST):
            if cand[0] != 0:
                return wp.vec2(best, -1.0)
        if wp.static(RUNS):
            return input_runs(value_next, base, inputs, k_begin, k_end, x, node, t, in_target, levels, scene,
                              tables, low, high, frac)
        if wp.static(STENCIL):
            found = stencil_search(value_next, base, inputs, k_begin, k_end, x, y0, node, t, in_target, levels, scene,
                                   tables, cand)
            if found[0] != 0.0:
                return wp.vec2(found[1], found[2])
        cache = empty_cache()
        for k in range(k_begin, k_end):
            y = y0
            if wp.static(NEED_Y):
                y = next_state(x, y0, node, k, t, inputs, scene, tables)
            if blocked(cand, k, y, t, scene, tables) != 0:
                continue
            inside = int(1)
            for a in range(n):
                if (FREE >> a) & 1 == 0:
                    cell = next_cell(a, k, y, node, inputs, grid, tables)
                    if cell[0] == 0.0:
                        inside = 0
                    low[a] = int(cell[1])
                    high[a] = int(cell[2])
                    frac[a] = cell[3]
            if inside == 0:
                continue
            z = float(0.0)
            if wp.static(LAYERS):
                cache = lookup(cache, value_next, base, grid, low, high, frac)
                z = cache.z
            else:
                z = blend(value_next, base, grid, low, high, frac)
            if infinite(z):
                continue
            c = stage(x, inputs[k], dvec(), t, z, in_target, levels, scene.objective_params)
            if c < best:
                best = c
                best_input = k
        return wp.vec2(best, float(best_input))

    return minimise
