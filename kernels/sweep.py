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
from .interpolation import blend_func, locate_func
from .types import Regions, grid_struct, index_type, input_type, state_type

_OPTIONS = {"enable_backward": False, "module": "unique"}


def _module_options(n: int) -> dict:
    return {"max_unroll": max(2**n, 64)}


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
):
    """`minimise(...) -> vec2(best value, best input index or -1)` over inputs k_begin <= k < k_end:
    the right-hand side of the GBE at state x (V(·, t+1) starts at `base` in `value_next`), the
    part every step kernel and the rollout share.

    `table_axes` (a bitmask, for grid nodes only) are separable axes — y_a depends on x_a and u
    alone — whose next coordinate and grid cell were tabulated per (node index, input) by
    `gbe_axis_table` this step, so the inner loop reads them instead of evaluating f."""
    vec = state_type(n)
    ivec = index_type(n)
    uvec = input_type(m)
    Grid = grid_struct(n)
    wrap = wrap_func(n)
    contains, _ = region_funcs(n)
    candidates, in_candidates = obstacle_candidate_funcs(n)
    Candidates = candidate_type()
    locate = locate_func(n)
    blend = blend_func(n)
    P = wp.array(dtype=wp.float32)
    FREE = int(free_axes)
    TABLE = int(table_axes) & ~FREE
    HOIST = bool(hoist_obstacles)
    CULL = bool(cull_obstacles) and not HOIST
    PREPASS = FREE != 0 or HOIST
    # y is built from the prepass and the tables when every axis is input-free or tabulated.
    Y_FROM_TABLES = TABLE != 0 and (FREE | TABLE) == (1 << n) - 1
    NEED_Y = not HOIST or (FREE | TABLE) != (1 << n) - 1

    @wp.func
    def next_state(
        x: vec, y0: vec, node: ivec, k: int, t: int, grid: Grid, inputs: wp.array(dtype=uvec),
        dynamics_params: P, axis_states: wp.array(dtype=wp.float32), table_points: int,
    ) -> vec:
        if wp.static(Y_FROM_TABLES):
            y = y0
            for a in range(n):
                if (TABLE >> a) & 1 != 0:
                    y[a] = axis_states[(a * table_points + node[a]) * inputs.shape[0] + k]
            return y
        return wrap(grid, dynamics(x, inputs[k], t, dynamics_params))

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
        grid: Grid,
        obstacles: Regions,
        dynamics_params: P,
        objective_params: P,
        axis_cells: wp.array(dtype=wp.vec4),
        axis_states: wp.array(dtype=wp.float32),
        table_points: int,
    ) -> wp.vec2:
        later = float(t + 1)
        low = ivec()
        high = ivec()
        frac = vec()
        best = float(wp.inf)
        best_input = int(-1)
        y0 = x
        if wp.static(PREPASS):
            y0 = wrap(grid, dynamics(x, inputs[k_begin], t, dynamics_params))
            for a in range(n):
                if (FREE >> a) & 1 != 0:
                    cell = locate(grid, a, y0[a])
                    if cell[0] == 0.0:
                        return wp.vec2(best, -1.0)
                    low[a] = int(cell[1])
                    high[a] = int(cell[2])
                    frac[a] = cell[3]
            if wp.static(HOIST):
                if contains(obstacles, y0, later) != 0:
                    return wp.vec2(best, -1.0)
        cand = Candidates()
        if wp.static(CULL):
            lo = vec()
            hi = vec()
            for a in range(n):
                lo[a] = wp.inf
                hi[a] = -wp.inf
            for k in range(k_begin, k_end):
                y = next_state(x, y0, node, k, t, grid, inputs, dynamics_params, axis_states, table_points)
                for a in range(n):
                    lo[a] = wp.min(lo[a], y[a])
                    hi[a] = wp.max(hi[a], y[a])
            cand = candidates(obstacles, lo, hi, later)
        for k in range(k_begin, k_end):
            u = inputs[k]
            y = y0
            if wp.static(NEED_Y):
                y = next_state(x, y0, node, k, t, grid, inputs, dynamics_params, axis_states, table_points)
            if wp.static(CULL):
                if in_candidates(obstacles, cand, y, later) != 0:
                    continue
            elif wp.static(not HOIST):
                if contains(obstacles, y, later) != 0:
                    continue
            inside = int(1)
            for a in range(n):
                if (FREE >> a) & 1 == 0:
                    cell = wp.vec4()
                    if (TABLE >> a) & 1 != 0:
                        cell = axis_cells[(a * table_points + node[a]) * inputs.shape[0] + k]
                    else:
                        cell = locate(grid, a, y[a])
                    if cell[0] == 0.0:
                        inside = 0
                    low[a] = int(cell[1])
                    high[a] = int(cell[2])
                    frac[a] = cell[3]
            if inside == 0:
                continue
            z = blend(value_next, base, grid, low, high, frac)
            if wp.isinf(z):
                continue
            c = stage(x, u, t, z, in_target, g, objective_params)
            if c < best:
                best = c
                best_input = k
        return wp.vec2(best, float(best_input))

    return minimise


@functools.cache
def build_axis_table_kernel(n: int, m: int, dynamics):
    """Kernel `gbe_axis_table`: for each tabulated axis a, node index j on it and input k, the next
    coordinate y_a = f(x, u_k, t)_a at x_a = node j (other coordinates at `lower`: a separable
    axis does not read them) and its grid cell, laid out [(a · table_points + j) · K + k]."""
    vec = state_type(n)
    uvec = input_type(m)
    Grid = grid_struct(n)
    wrap = wrap_func(n)
    locate = locate_func(n)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_axis_table(
        table_axes: int,
        table_points: int,
        inputs: wp.array(dtype=uvec),
        t: int,
        grid: Grid,
        dynamics_params: wp.array(dtype=wp.float32),
        axis_cells: wp.array(dtype=wp.vec4),
        axis_states: wp.array(dtype=wp.float32),
    ):
        tid = wp.tid()
        count = inputs.shape[0]
        a = tid / (table_points * count)
        rest = tid - a * table_points * count
        j = rest / count
        k = rest - j * count
        if (table_axes >> a) & 1 == 0 or j >= grid.points[a]:
            return
        x = grid.lower
        x[a] = grid.lower[a] + float(j) * grid.spacing[a]
        y = wrap(grid, dynamics(x, inputs[k], t, dynamics_params))
        axis_cells[tid] = locate(grid, a, y[a])
        axis_states[tid] = y[a]

    return gbe_axis_table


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
):
    """Kernel `gbe_step` (one thread per node, all inputs) for state dimension n, input
    dimension m, the given `wp.func`s and flags."""
    uvec = input_type(m)
    Grid = grid_struct(n)
    node_state = node_state_func(n)
    node_index = node_index_func(n)
    contains, keep_in_value = region_funcs(n)
    minimise = minimise_func(n, m, dynamics, stage, free_axes, hoist_obstacles, cull_obstacles, table_axes)
    P = wp.array(dtype=wp.float32)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_step(
        value_next: wp.array(dtype=wp.float32),
        value_out: wp.array(dtype=wp.float32),
        policy_out: wp.array(dtype=policy_dtype),
        inputs: wp.array(dtype=uvec),
        t: int,
        grid: Grid,
        obstacles: Regions,
        target: Regions,
        keep_in: Regions,
        dynamics_params: P,
        objective_params: P,
        infeasible_value: float,
        no_input: int,
        axis_cells: wp.array(dtype=wp.vec4),
        axis_states: wp.array(dtype=wp.float32),
        table_points: int,
    ):
        i = wp.tid()
        x = node_state(grid, i)
        now = float(t)
        if contains(obstacles, x, now) != 0:
            value_out[i] = infeasible_value
            policy_out[i] = policy_dtype(no_input)
            return
        in_target = contains(target, x, now)
        g = keep_in_value(keep_in, x, now)
        r = minimise(value_next, 0, inputs, 0, inputs.shape[0], x, node_index(grid, i), t, in_target, g, grid,
                     obstacles, dynamics_params, objective_params, axis_cells, axis_states, table_points)
        if r[1] < 0.0:
            value_out[i] = empty(x, t, in_target, g, objective_params)
            policy_out[i] = policy_dtype(no_input)
        else:
            value_out[i] = r[0]
            policy_out[i] = policy_dtype(int(r[1]))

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
):
    """(`gbe_step_partial`, `gbe_step_combine`): the same step with the inputs split into
    `slices` contiguous blocks, one thread per (block, node), so small grids fill the GPU.
    The combine pass takes the first block holding the minimum: ties still go to the lowest index."""
    uvec = input_type(m)
    Grid = grid_struct(n)
    node_state = node_state_func(n)
    node_index = node_index_func(n)
    contains, keep_in_value = region_funcs(n)
    minimise = minimise_func(n, m, dynamics, stage, free_axes, hoist_obstacles, cull_obstacles, table_axes)
    P = wp.array(dtype=wp.float32)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_step_partial(
        value_next: wp.array(dtype=wp.float32),
        partial_out: wp.array(dtype=wp.vec2),
        inputs: wp.array(dtype=uvec),
        block: int,
        nodes: int,
        t: int,
        grid: Grid,
        obstacles: Regions,
        target: Regions,
        keep_in: Regions,
        dynamics_params: P,
        objective_params: P,
        axis_cells: wp.array(dtype=wp.vec4),
        axis_states: wp.array(dtype=wp.float32),
        table_points: int,
    ):
        tid = wp.tid()
        s = tid / nodes
        i = tid - s * nodes
        x = node_state(grid, i)
        now = float(t)
        if contains(obstacles, x, now) != 0:
            partial_out[tid] = wp.vec2(wp.inf, -1.0)
            return
        k_begin = s * block
        k_end = wp.min(k_begin + block, inputs.shape[0])
        partial_out[tid] = minimise(value_next, 0, inputs, k_begin, k_end, x, node_index(grid, i), t,
                                    contains(target, x, now), keep_in_value(keep_in, x, now), grid, obstacles,
                                    dynamics_params, objective_params, axis_cells, axis_states, table_points)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_step_combine(
        partial: wp.array(dtype=wp.vec2),
        value_out: wp.array(dtype=wp.float32),
        policy_out: wp.array(dtype=policy_dtype),
        slices: int,
        nodes: int,
        t: int,
        grid: Grid,
        obstacles: Regions,
        target: Regions,
        keep_in: Regions,
        objective_params: P,
        infeasible_value: float,
        no_input: int,
    ):
        i = wp.tid()
        x = node_state(grid, i)
        now = float(t)
        if contains(obstacles, x, now) != 0:
            value_out[i] = infeasible_value
            policy_out[i] = policy_dtype(no_input)
            return
        best = float(wp.inf)
        best_input = int(-1)
        for s in range(slices):
            r = partial[s * nodes + i]
            if r[1] >= 0.0 and (best_input < 0 or r[0] < best):
                best = r[0]
                best_input = int(r[1])
        if best_input < 0:
            value_out[i] = empty(x, t, contains(target, x, now), keep_in_value(keep_in, x, now), objective_params)
            policy_out[i] = policy_dtype(no_input)
        else:
            value_out[i] = best
            policy_out[i] = policy_dtype(best_input)

    return gbe_step_partial, gbe_step_combine


@functools.cache
def build_terminal_kernel(n: int, terminal):
    """Kernel `gbe_terminal`: V(x, T) = φ_T(x), infeasible inside obstacles at T."""
    Grid = grid_struct(n)
    node_state = node_state_func(n)
    contains, keep_in_value = region_funcs(n)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_terminal(
        value_out: wp.array(dtype=wp.float32),
        horizon: int,
        grid: Grid,
        obstacles: Regions,
        target: Regions,
        keep_in: Regions,
        objective_params: wp.array(dtype=wp.float32),
        infeasible_value: float,
    ):
        i = wp.tid()
        x = node_state(grid, i)
        now = float(horizon)
        if contains(obstacles, x, now) != 0:
            value_out[i] = infeasible_value
            return
        value_out[i] = terminal(
            x, horizon, contains(target, x, now), keep_in_value(keep_in, x, now), objective_params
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
