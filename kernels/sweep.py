"""One step of the Generalized Bellman Equation as one fused kernel (paper eqn. generalize Bellman):

    V(x, t) = min over u in Γ(x,t) of φ_t(x, u, V(f(x, u, t), t + 1))

one thread per grid node, all inputs in a loop; Γ is tested at the exact next state
y = f(x, u, t): inside the non-periodic bounds, outside every obstacle at t + 1, and with a
finite interpolated value. Ties go to the lowest input index.

Work that does not depend on the input is done once per node, not once per input:
- axes of y that the dynamics declare input-free (`free_axes`, a bitmask; Dubins: x1, x2) are
  located on the grid once;
- if every obstacle tests only input-free axes (`hoist_obstacles`), the obstacle test is done
  once (Dubins: the circles);
- otherwise (`cull_obstacles`) a first pass bounds all next states by a box, lists the few
  shapes that meet it, and the exact test at each next state checks only those.

Small grids do not fill a GPU with one thread per node: `build_split_step_kernels` splits the
inputs into blocks, one thread per (block, node), and a combine pass takes the minimum."""

import functools

import warp as wp

from .geometry import (
    candidate_type,
    node_index_func,
    node_state_func,
    obstacle_candidate_funcs,
    region_funcs,
    wrap_func,
)
from .interpolation import blend_func, layer_func, locate_func
from .types import AxisTables, Regions, grid_struct, index_type, input_type, scene_struct, state_type

_OPTIONS = {"enable_backward": False, "module": "unique"}


def _module_options(n: int) -> dict:
    return {"max_unroll": max(2**n, 64)}


@wp.func
def between_layers(z_low: float, z_high: float, f: float) -> float:
    """V between two layers of the moving axis at weight f. Written z_low + f (z_high - z_low) so
    that it is monotone in f (the input runs rely on it) and exact at f = 0 and f = 1."""
    if f <= 0.0:
        return z_low
    if f >= 1.0:
        return z_high
    return z_low + f * (z_high - z_low)


@functools.cache
def minimise_func(
    n: int,
    m: int,
    dynamics,
    stage,
    free_axes: int,
    hoist_obstacles: bool,
    cull_obstacles: bool,
    table_axes: int = 0,
    layer_cache: bool = False,
    feasible_mask: bool = False,
    input_runs: bool = False,
):
    """`minimise(...) -> vec2(best value, best input index or -1)` over inputs k_begin <= k < k_end:
    the right-hand side of the GBE at state x (V(·, t+1) starts at `base` in `value_next`), the
    part every step kernel and the rollout share.

    `table_axes` (a bitmask, for grid nodes only) are separable axes — y_a depends on x_a and u
    alone — whose next coordinate and grid cell were tabulated per (node index, input) by
    `gbe_axis_table` this step, so the inner loop reads them instead of evaluating f.

    `feasible_mask` (grid nodes, static obstacles, time-invariant dynamics): the obstacle test
    of each (node, input) was done once per solve by `gbe_feasible_mask`; the loop reads a bit.

    `layer_cache` picks the last axis of y that moves with the input (Dubins: the heading; the
    point mass: z, moved by the fastest-varying input) and blends V over the other axes once per
    layer of that axis, keeping the last two layers: while the other axes' cells and weights stay
    the same (always, for Dubins; over each run of inputs that differ only in u_z for the point
    mass), an input whose next state falls in a layer already read costs one lerp instead of
    2^n loads. A miss costs what the plain blend does.

    `input_runs` (one moving axis, tabulated once per solve, obstacles hoisted, φ_t ignoring u and
    non-decreasing in z): the inputs of a node fall into runs (`gbe_input_runs`) that share the
    moving axis's cell, with weights f non-decreasing along the run. There z = z_low + f (z_high -
    z_low) is monotone in f even in float32 (every rounding is monotone), so φ over the run is
    smallest at its first input (z_high >= z_low) or its last (then the lowest input with that
    same φ is found by stepping back). Two evaluations a run replace one per input, and the
    result — value, and input index, ties included — is the one the input-by-input loop gives."""
    vec = state_type(n)
    ivec = index_type(n)
    uvec = input_type(m)
    Scene = scene_struct(n)
    wrap = wrap_func(n)
    contains, _ = region_funcs(n)
    candidates, in_candidates = obstacle_candidate_funcs(n)
    Candidates = candidate_type()
    locate = locate_func(n)
    blend = blend_func(n)
    FREE = int(free_axes)
    MOVING = [a for a in range(n) if (FREE >> a) & 1 == 0]
    LAYERS = bool(layer_cache) and len(MOVING) >= 1
    AXIS = MOVING[-1] if LAYERS else 0
    # The other moving axes: the cached layers are valid while their cells and weights repeat.
    OTHERS = sum(1 << a for a in MOVING[:-1]) if LAYERS else 0
    layer = layer_func(n, AXIS)
    Grid = grid_struct(n)

    @wp.func
    def cached_layer(
        value_next: wp.array(dtype=wp.float32), base: int, grid: Grid, low: ivec, high: ivec, frac: vec, j: int,
        index_a: int, value_a: float, index_b: int, value_b: float,
    ) -> float:
        """V blended over the other axes on layer j of AXIS: from the two cached layers when one
        of them is j, else read from V (the caller then caches it)."""
        if j == index_a:
            return value_a
        if j == index_b:
            return value_b
        return layer(value_next, base + j * grid.strides[AXIS], grid, low, high, frac)
    TABLE = int(table_axes) & ~FREE
    HOIST = bool(hoist_obstacles)
    MASK = bool(feasible_mask) and not HOIST
    CULL = bool(cull_obstacles) and not HOIST and not MASK
    PREPASS = FREE != 0 or HOIST
    # y is built from the prepass and the tables when every axis is input-free or tabulated.
    Y_FROM_TABLES = TABLE != 0 and (FREE | TABLE) == (1 << n) - 1
    NEED_Y = (not HOIST and not MASK) or (FREE | TABLE) != (1 << n) - 1
    RUNS = bool(input_runs)
    if RUNS and not (LAYERS and OTHERS == 0 and (TABLE >> AXIS) & 1 and HOIST and not NEED_Y):
        raise ValueError("input runs need one tabulated moving axis, the layer cache and hoisted obstacles")

    @wp.func
    def next_state(
        x: vec, y0: vec, node: ivec, k: int, t: int, inputs: wp.array(dtype=uvec), scene: Scene, tables: AxisTables
    ) -> vec:
        if wp.static(Y_FROM_TABLES):
            y = y0
            for a in range(n):
                if (TABLE >> a) & 1 != 0:
                    y[a] = tables.states[(a * inputs.shape[0] + k) * tables.points + node[a]]
            return y
        return wrap(scene.grid, dynamics(x, inputs[k], t, scene.dynamics_params))

    @wp.func
    def minimise(
        value_next: wp.array(dtype=wp.float32),
        base: int,
        inputs: wp.array(dtype=uvec),
        k_begin: int,
        k_end: int,
        x: vec,
        node: ivec,
        t: int,
        in_target: int,
        g: float,
        scene: Scene,
        tables: AxisTables,
    ) -> wp.vec2:
        grid = scene.grid
        later = float(t + 1)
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
            if wp.static(HOIST):
                if contains(scene.obstacles, y0, later) != 0:
                    return wp.vec2(best, -1.0)
        # The layer cache: grid index and value of the last two layers of AXIS read (-1: none).
        cached_a = int(-1)
        cached_b = int(-1)
        value_a = float(0.0)
        value_b = float(0.0)
        layer_low = ivec()
        layer_frac = vec()
        mask_base = int(0)
        if wp.static(MASK):
            for a in range(n):
                mask_base = mask_base + node[a] * grid.strides[a]
        cand = Candidates()
        if wp.static(CULL):
            lo = vec()
            hi = vec()
            for a in range(n):
                lo[a] = wp.inf
                hi[a] = -wp.inf
            for k in range(k_begin, k_end):
                y = next_state(x, y0, node, k, t, inputs, scene, tables)
                for a in range(n):
                    lo[a] = wp.min(lo[a], y[a])
                    hi[a] = wp.max(hi[a], y[a])
            cand = candidates(scene.obstacles, lo, hi, later)
        if wp.static(RUNS):
            count = inputs.shape[0]
            j = node[AXIS]
            cells_at = (AXIS * count) * tables.points + j
            for r in range(tables.run_counts[j]):
                run = tables.runs[r * tables.points + j]
                k0 = wp.max(run[0], k_begin)
                k1 = wp.min(run[1], k_end - 1)
                if k0 > k1:
                    continue
                j_low = run[2]
                j_high = run[3]
                f0 = tables.cells[cells_at + k0 * tables.points][3]
                f1 = tables.cells[cells_at + k1 * tables.points][3]
                z_low = cached_layer(value_next, base, grid, low, high, frac, j_low, cached_a, value_a, cached_b,
                                     value_b)
                cached_a = j_low
                value_a = z_low
                if wp.isinf(z_low):
                    continue
                z_high = float(0.0)
                if f1 > 0.0:
                    z_high = cached_layer(value_next, base, grid, low, high, frac, j_high, cached_b, value_b, cached_a,
                                          value_a)
                    cached_b = j_high
                    value_b = z_high
                k = k0
                c = float(0.0)
                if f1 > 0.0 and wp.isinf(z_high):
                    if f0 > 0.0:
                        continue  # only inputs with f = 0 (at the run's start) avoid the +inf layer
                    c = stage(x, inputs[k0], t, z_low, in_target, g, scene.objective_params)
                elif f1 <= 0.0 or z_high >= z_low:
                    c = stage(x, inputs[k0], t, between_layers(z_low, z_high, f0), in_target, g,
                              scene.objective_params)
                else:
                    k = k1
                    c = stage(x, inputs[k1], t, between_layers(z_low, z_high, f1), in_target, g,
                              scene.objective_params)
                    while k > k0:
                        f_prev = tables.cells[cells_at + (k - 1) * tables.points][3]
                        c_prev = stage(x, inputs[k - 1], t, between_layers(z_low, z_high, f_prev), in_target, g,
                                       scene.objective_params)
                        if c_prev != c:
                            break
                        k = k - 1
                if c < best:
                    best = c
                    best_input = k
            return wp.vec2(best, float(best_input))
        for k in range(k_begin, k_end):
            u = inputs[k]
            y = y0
            if wp.static(NEED_Y):
                y = next_state(x, y0, node, k, t, inputs, scene, tables)
            if wp.static(MASK):
                if (tables.feasible[(k / 32) * grid.nodes + mask_base] >> (k & 31)) & 1 == 0:
                    continue
            elif wp.static(CULL):
                if in_candidates(scene.obstacles, cand, y, later) != 0:
                    continue
            elif wp.static(not HOIST):
                if contains(scene.obstacles, y, later) != 0:
                    continue
            inside = int(1)
            for a in range(n):
                if (FREE >> a) & 1 == 0:
                    cell = wp.vec4()
                    if (TABLE >> a) & 1 != 0:
                        cell = tables.cells[(a * inputs.shape[0] + k) * tables.points + node[a]]
                    else:
                        cell = locate(grid, a, y[a])
                    if cell[0] == 0.0:
                        inside = 0
                    low[a] = int(cell[1])
                    high[a] = int(cell[2])
                    frac[a] = cell[3]
            if inside == 0:
                continue
            z = float(0.0)
            if wp.static(LAYERS):
                if wp.static(OTHERS != 0):
                    same = int(1)
                    for a in range(n):
                        if (OTHERS >> a) & 1 != 0:
                            if low[a] != layer_low[a] or frac[a] != layer_frac[a]:
                                same = 0
                    if same == 0:
                        cached_a = -1
                        cached_b = -1
                        layer_low = low
                        layer_frac = frac
                f = frac[AXIS]
                j_low = low[AXIS]
                j_high = high[AXIS]
                z_low = float(0.0)
                z_high = float(0.0)
                if f < 1.0:
                    z_low = cached_layer(value_next, base, grid, low, high, frac, j_low, cached_a, value_a, cached_b,
                                         value_b)
                if f > 0.0:
                    z_high = cached_layer(value_next, base, grid, low, high, frac, j_high, cached_b, value_b, cached_a,
                                          value_a)
                if f < 1.0:
                    cached_a = j_low
                    value_a = z_low
                if f > 0.0:
                    cached_b = j_high
                    value_b = z_high
                if (f < 1.0 and wp.isinf(z_low)) or (f > 0.0 and wp.isinf(z_high)):
                    continue
                z = between_layers(z_low, z_high, f)
            else:
                z = blend(value_next, base, grid, low, high, frac)
                if wp.isinf(z):
                    continue
            c = stage(x, u, t, z, in_target, g, scene.objective_params)
            if c < best:
                best = c
                best_input = k
        return wp.vec2(best, float(best_input))

    return minimise


@functools.cache
def build_axis_table_kernel(n: int, m: int, dynamics):
    """Kernel `gbe_axis_table`: for each tabulated axis a, node index j on it and input k, the next
    coordinate y_a = f(x, u_k, t)_a at x_a = node j (other coordinates at `lower`: a separable
    axis does not read them) and its grid cell, laid out [(a · K + k) · points + j] so that
    neighbouring threads (neighbouring nodes) read neighbouring entries."""
    uvec = input_type(m)
    Scene = scene_struct(n)
    wrap = wrap_func(n)
    locate = locate_func(n)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_axis_table(table_axes: int, inputs: wp.array(dtype=uvec), t: int, scene: Scene, tables: AxisTables):
        tid = wp.tid()
        grid = scene.grid
        count = inputs.shape[0]
        a = tid / (tables.points * count)
        rest = tid - a * tables.points * count
        k = rest / tables.points
        j = rest - k * tables.points
        if (table_axes >> a) & 1 == 0 or j >= grid.points[a]:
            return
        x = grid.lower
        x[a] = grid.lower[a] + float(j) * grid.spacing[a]
        y = wrap(grid, dynamics(x, inputs[k], t, scene.dynamics_params))
        tables.cells[tid] = locate(grid, a, y[a])
        tables.states[tid] = y[a]

    return gbe_axis_table


@functools.cache
def build_input_runs_kernel():
    """Kernel `gbe_input_runs`, one thread per node index j of the moving axis: splits the inputs
    (in index order) into runs that share that axis's cell, with non-decreasing weights, from the
    axis tables. An input outside the grid ends a run and joins none; one at weight 1 (the last
    cell of a bounded axis) is a run of its own whose low and high layers are both its node."""

    @wp.kernel(**_OPTIONS)
    def gbe_input_runs(axis: int, count: int, tables: AxisTables):
        j = wp.tid()
        r = int(0)
        open_run = int(0)
        first = int(0)
        low = int(0)
        high = int(0)
        last_f = float(0.0)
        for k in range(count):
            cell = tables.cells[(axis * count + k) * tables.points + j]
            lo = int(cell[1])
            hi = int(cell[2])
            f = cell[3]
            if open_run != 0 and (cell[0] == 0.0 or f >= 1.0 or lo != low or hi != high or f < last_f):
                tables.runs[r * tables.points + j] = wp.vec4i(first, k - 1, low, high)
                r = r + 1
                open_run = 0
            if cell[0] == 0.0:
                continue
            if f >= 1.0:
                tables.runs[r * tables.points + j] = wp.vec4i(k, k, hi, hi)
                r = r + 1
                continue
            if open_run == 0:
                open_run = 1
                first = k
                low = lo
                high = hi
            last_f = f
        if open_run != 0:
            tables.runs[r * tables.points + j] = wp.vec4i(first, count - 1, low, high)
            r = r + 1
        tables.run_counts[j] = r

    return gbe_input_runs


@functools.cache
def build_feasible_mask_kernel(n: int, m: int, dynamics):
    """Kernel `gbe_feasible_mask`, one thread per (node, 32 inputs): bit k of the node's mask is 1
    when f(x, u_k) lies outside every obstacle, and the node's `blocked` flag is 1 when it lies
    inside one. Valid for every step when the obstacles are static and f ignores t (the solver
    checks both)."""
    uvec = input_type(m)
    Scene = scene_struct(n)
    node_state = node_state_func(n)
    wrap = wrap_func(n)
    contains, _ = region_funcs(n)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_feasible_mask(inputs: wp.array(dtype=uvec), scene: Scene, tables: AxisTables):
        tid = wp.tid()
        word = tid / scene.grid.nodes
        i = tid - word * scene.grid.nodes
        x = node_state(scene.grid, i)
        bits = int(0)
        for b in range(32):
            k = word * 32 + b
            if k < inputs.shape[0]:
                y = wrap(scene.grid, dynamics(x, inputs[k], 0, scene.dynamics_params))
                if contains(scene.obstacles, y, 1.0) == 0:
                    bits = bits | (1 << b)
        tables.feasible[tid] = bits
        if word == 0:
            tables.blocked[i] = wp.uint8(contains(scene.obstacles, x, 0.0))

    return gbe_feasible_mask


@functools.cache
def _node_funcs(n: int, empty, policy_dtype, feasible_mask: bool = False):
    """What every step kernel does at a node before and after the minimisation."""
    vec = state_type(n)
    Scene = scene_struct(n)
    contains, _ = region_funcs(n)
    MASK = bool(feasible_mask)

    @wp.func
    def blocked(i: int, x: vec, t: int, scene: Scene, tables: AxisTables) -> int:
        """1 when node i is inside an obstacle at t: from the solve's mask when there is one."""
        if wp.static(MASK):
            return int(tables.blocked[i])
        return contains(scene.obstacles, x, float(t))

    @wp.func
    def store(
        value_out: wp.array(dtype=wp.float32), policy_out: wp.array(dtype=policy_dtype), i: int, x: vec, t: int,
        in_target: int, g: float, best: wp.vec2, scene: Scene,
    ):
        """V(x, t) and the argmin; where Γ(x, t) is empty, the objective's empty value."""
        if best[1] < 0.0:
            value_out[i] = empty(x, t, in_target, g, scene.objective_params)
            policy_out[i] = policy_dtype(scene.no_input)
        else:
            value_out[i] = best[0]
            policy_out[i] = policy_dtype(int(best[1]))

    @wp.func
    def store_infeasible(
        value_out: wp.array(dtype=wp.float32), policy_out: wp.array(dtype=policy_dtype), i: int, scene: Scene
    ):
        """A node outside X_t: the infeasible value and no input."""
        value_out[i] = scene.infeasible_value
        policy_out[i] = policy_dtype(scene.no_input)

    return blocked, store, store_infeasible


@functools.cache
def build_step_kernel(
    n: int,
    m: int,
    dynamics,
    stage,
    empty,
    policy_dtype=wp.int32,
    free_axes: int = 0,
    hoist_obstacles: bool = False,
    cull_obstacles: bool = False,
    table_axes: int = 0,
    layer_cache: bool = False,
    feasible_mask: bool = False,
    input_runs: bool = False,
):
    """Kernel `gbe_step` (one thread per node, all inputs) for state dimension n, input
    dimension m, the given `wp.func`s and flags."""
    uvec = input_type(m)
    Scene = scene_struct(n)
    node_state = node_state_func(n)
    node_index = node_index_func(n)
    contains, keep_in_value = region_funcs(n)
    minimise = minimise_func(n, m, dynamics, stage, free_axes, hoist_obstacles, cull_obstacles, table_axes,
                             layer_cache, feasible_mask, input_runs)
    blocked, store, store_infeasible = _node_funcs(n, empty, policy_dtype, feasible_mask)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_step(
        value_next: wp.array(dtype=wp.float32),
        value_out: wp.array(dtype=wp.float32),
        policy_out: wp.array(dtype=policy_dtype),
        inputs: wp.array(dtype=uvec),
        t: int,
        scene: Scene,
        tables: AxisTables,
    ):
        i = wp.tid()
        x = node_state(scene.grid, i)
        now = float(t)
        if blocked(i, x, t, scene, tables) != 0:
            store_infeasible(value_out, policy_out, i, scene)
            return
        in_target = contains(scene.target, x, now)
        g = keep_in_value(scene.keep_in, x, now)
        best = minimise(value_next, 0, inputs, 0, inputs.shape[0], x, node_index(scene.grid, i), t, in_target, g,
                        scene, tables)
        store(value_out, policy_out, i, x, t, in_target, g, best, scene)

    return gbe_step


@functools.cache
def build_split_step_kernels(
    n: int,
    m: int,
    dynamics,
    stage,
    empty,
    policy_dtype=wp.int32,
    free_axes: int = 0,
    hoist_obstacles: bool = False,
    cull_obstacles: bool = False,
    table_axes: int = 0,
    layer_cache: bool = False,
    feasible_mask: bool = False,
    input_runs: bool = False,
):
    """(`gbe_step_partial`, `gbe_step_combine`): the same step with the inputs split into
    contiguous blocks, one thread per (block, node), so small grids fill the GPU.
    The combine pass takes the first block holding the minimum: ties still go to the lowest index,
    and it alone tests whether the node itself is inside an obstacle."""
    uvec = input_type(m)
    Scene = scene_struct(n)
    node_state = node_state_func(n)
    node_index = node_index_func(n)
    contains, keep_in_value = region_funcs(n)
    minimise = minimise_func(n, m, dynamics, stage, free_axes, hoist_obstacles, cull_obstacles, table_axes,
                             layer_cache, feasible_mask, input_runs)
    blocked, store, store_infeasible = _node_funcs(n, empty, policy_dtype, feasible_mask)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_step_partial(
        value_next: wp.array(dtype=wp.float32),
        partial_out: wp.array(dtype=wp.vec2),
        inputs: wp.array(dtype=uvec),
        block: int,
        t: int,
        scene: Scene,
        tables: AxisTables,
    ):
        tid = wp.tid()
        nodes = scene.grid.nodes
        s = tid / nodes
        i = tid - s * nodes
        x = node_state(scene.grid, i)
        now = float(t)
        # No obstacle test at the node here: the combine pass makes it once per node, not once
        # per block (with 35 spheres and 8 inputs a block, it cost as much as the inputs).
        k_begin = s * block
        k_end = wp.min(k_begin + block, inputs.shape[0])
        partial_out[tid] = minimise(value_next, 0, inputs, k_begin, k_end, x, node_index(scene.grid, i), t,
                                    contains(scene.target, x, now), keep_in_value(scene.keep_in, x, now), scene,
                                    tables)

    return gbe_step_partial, build_combine_kernel(n, empty, policy_dtype, feasible_mask)


@functools.cache
def build_combine_kernel(n: int, empty, policy_dtype=wp.int32, feasible_mask: bool = False):
    """Kernel `gbe_step_combine`: the minimum over the partial results (value, input index) of a
    node's input blocks, ties to the lowest index, stored with the node's own obstacle test
    (made here once per node, not once per block)."""
    Scene = scene_struct(n)
    node_state = node_state_func(n)
    contains, keep_in_value = region_funcs(n)
    blocked, store, store_infeasible = _node_funcs(n, empty, policy_dtype, feasible_mask)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_step_combine(
        partial: wp.array(dtype=wp.vec2),
        value_out: wp.array(dtype=wp.float32),
        policy_out: wp.array(dtype=policy_dtype),
        slices: int,
        t: int,
        scene: Scene,
        tables: AxisTables,
    ):
        i = wp.tid()
        x = node_state(scene.grid, i)
        now = float(t)
        if blocked(i, x, t, scene, tables) != 0:
            store_infeasible(value_out, policy_out, i, scene)
            return
        best = wp.vec2(wp.inf, -1.0)
        for s in range(slices):
            r = partial[s * scene.grid.nodes + i]
            if r[1] >= 0.0 and (best[1] < 0.0 or r[0] < best[0] or (r[0] == best[0] and r[1] < best[1])):
                best = r
        store(value_out, policy_out, i, x, t, contains(scene.target, x, now), keep_in_value(scene.keep_in, x, now),
              best, scene)

    return gbe_step_combine


@functools.cache
def build_terminal_kernel(n: int, terminal):
    """Kernel `gbe_terminal`: V(x, T) = φ_T(x), infeasible inside obstacles at T."""
    Scene = scene_struct(n)
    node_state = node_state_func(n)
    contains, keep_in_value = region_funcs(n)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_terminal(value_out: wp.array(dtype=wp.float32), horizon: int, scene: Scene):
        i = wp.tid()
        x = node_state(scene.grid, i)
        now = float(horizon)
        if contains(scene.obstacles, x, now) != 0:
            value_out[i] = scene.infeasible_value
            return
        value_out[i] = terminal(
            x, horizon, contains(scene.target, x, now), keep_in_value(scene.keep_in, x, now), scene.objective_params
        )

    return gbe_terminal


@functools.cache
def build_node_mask_kernel(n: int):
    """Kernel `region_mask`: 1 on grid nodes inside a region at time t (for masks and viewers)."""
    Grid = grid_struct(n)
    node_state = node_state_func(n)
    contains, _ = region_funcs(n)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def region_mask(mask_out: wp.array(dtype=wp.uint8), t: int, grid: Grid, region: Regions):
        i = wp.tid()
        mask_out[i] = wp.uint8(contains(region, node_state(grid, i), float(t)))

    return region_mask
