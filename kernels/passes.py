"""One GBE step for separable dynamics whose inputs are a product of per-axis moves (the 3-D
point mass: u_x moves x, u_y moves y, u_z moves z), interpolating V(·, t+1) one axis at a time.

With y_a = f_a(x_a, u_{c_a}), the value of input (s_0, …, s_{n-1}) (s_a: which of the S_a moves
of axis a) at node x is a multilinear blend that factors axis by axis:

    A_{n-1}[s_{n-1}](x)        = V(·, t+1) interpolated along axis n-1 at y_{n-1}(x, s_{n-1})
    A_a[s_a, …, s_{n-1}](x)    = A_{a+1}[s_{a+1}, …](·) interpolated along axis a at y_a(x, s_a)

and the last axis (0) is interpolated inside the minimisation. For the point mass that is
5 + 25 + 125 one-axis lerps a node instead of 125 blends over 8 corners, each of whose
passes reads neighbouring values (`gbe_axis_pass`), then `gbe_pass_step` takes the minimum
over the inputs, and the split kernels' `gbe_step_combine` stores it.

Every lerp is `between_layers` (exact at weights 0 and 1, +inf where a corner with a non-zero
weight is +inf), so a corner that does not count is never read, as in the direct blend; the
values differ from it only by float32 rounding (the order of the sums)."""

import functools

import warp as wp

from .geometry import candidate_type, node_index_func, node_state_func, obstacle_candidate_funcs, region_funcs
from .sweep import _OPTIONS, _module_options, between_layers
from .types import AxisTables, grid_struct, input_type, scene_struct, state_type


@wp.func
def _lerp_cell(src: wp.array(dtype=wp.float32), at: int, stride: int, cell: wp.vec4) -> float:
    """src interpolated in one axis cell (in_bounds, low, high, f); `at` is the flat index of the
    node's line at index 0 of that axis. +inf outside the grid or where a used corner is +inf."""
    if cell[0] == 0.0:
        return wp.inf
    f = cell[3]
    z_low = float(0.0)
    z_high = float(0.0)
    if f < 1.0:
        z_low = src[at + int(cell[1]) * stride]
        if wp.isinf(z_low):
            return wp.inf
    if f > 0.0:
        z_high = src[at + int(cell[2]) * stride]
        if wp.isinf(z_high):
            return wp.inf
    return between_layers(z_low, z_high, f)


@functools.cache
def build_axis_pass_kernel(n: int):
    """Kernel `gbe_axis_pass`, one thread per (move s of `axis`, group g, node i):
    dst[(s · groups + g) · N + i] = src[g · N + ·] interpolated along `axis` at the next
    coordinate of move s (read from the axis tables at its representative input)."""
    Grid = grid_struct(n)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_axis_pass(
        axis: int,
        groups: int,
        moves: wp.array(dtype=wp.int32),
        count: int,
        src: wp.array(dtype=wp.float32),
        dst: wp.array(dtype=wp.float32),
        grid: Grid,
        tables: AxisTables,
    ):
        tid = wp.tid()
        nodes = grid.nodes
        s = tid / (groups * nodes)
        rest = tid - s * groups * nodes
        g = rest / nodes
        i = rest - g * nodes
        stride = grid.strides[axis]
        j = (i / stride) % grid.points[axis]
        cell = tables.cells[(axis * count + moves[s]) * tables.points + j]
        dst[tid] = _lerp_cell(src, g * nodes + i - j * stride, stride, cell)

    return gbe_axis_pass


@functools.cache
def build_pass_step_kernel(n: int, m: int, stage, cull_obstacles: bool = False, feasible_mask: bool = False):
    """Kernel `gbe_pass_step`, one thread per (block of groups, node): the minimum over the
    inputs of the groups in its block, interpolating the last level along axis 0, as
    vec2(value, input index or -1) for `gbe_step_combine` (ties: lowest input index)."""
    vec = state_type(n)
    uvec = input_type(m)
    Scene = scene_struct(n)
    node_state = node_state_func(n)
    node_index = node_index_func(n)
    contains, keep_in_value = region_funcs(n)
    candidates, in_candidates = obstacle_candidate_funcs(n)
    Candidates = candidate_type()
    MASK = bool(feasible_mask)
    CULL = bool(cull_obstacles) and not MASK

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_pass_step(
        level: wp.array(dtype=wp.float32),
        partial_out: wp.array(dtype=wp.vec2),
        inputs: wp.array(dtype=uvec),
        input_of: wp.array(dtype=wp.int32),
        moves0: int,
        groups: int,
        block: int,
        t: int,
        scene: Scene,
        tables: AxisTables,
    ):
        tid = wp.tid()
        grid = scene.grid
        nodes = grid.nodes
        b = tid / nodes
        i = tid - b * nodes
        x = node_state(grid, i)
        node = node_index(grid, i)
        now = float(t)
        later = float(t + 1)
        in_target = contains(scene.target, x, now)
        g = keep_in_value(scene.keep_in, x, now)
        count = inputs.shape[0]
        stride0 = grid.strides[0]
        line = i - node[0] * stride0
        cand = Candidates()
        if wp.static(CULL):
            lo = vec()
            hi = vec()
            for a in range(n):
                lo[a] = wp.inf
                hi[a] = -wp.inf
                for k in range(count):
                    ya = tables.states[(a * count + k) * tables.points + node[a]]
                    lo[a] = wp.min(lo[a], ya)
                    hi[a] = wp.max(hi[a], ya)
            cand = candidates(scene.obstacles, lo, hi, later)
        best = float(wp.inf)
        best_input = int(-1)
        first = b * block
        for group in range(first, wp.min(first + block, groups)):
            at = group * nodes + line
            for s in range(moves0):
                k = input_of[s * groups + group]
                if wp.static(MASK):
                    if (tables.feasible[(k / 32) * nodes + i] >> (k & 31)) & 1 == 0:
                        continue
                if wp.static(CULL):
                    y = vec()
                    for a in range(n):
                        y[a] = tables.states[(a * count + k) * tables.points + node[a]]
                    if in_candidates(scene.obstacles, cand, y, later) != 0:
                        continue
                z = _lerp_cell(level, at, stride0, tables.cells[k * tables.points + node[0]])
                if wp.isinf(z):
                    continue
                c = stage(x, inputs[k], t, z, in_target, g, scene.objective_params)
                if c < best or (c == best and k < best_input):
                    best = c
                    best_input = k
        partial_out[tid] = wp.vec2(best, float(best_input))

    return gbe_pass_step
