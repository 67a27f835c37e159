"""Where an input takes a node: the next state y = f(x, u, t) and its grid cell per axis, from
the dynamics or from the per-step axis tables (the plan's `table_axes`)."""

import functools

import warp as wp

from .geometry import wrap_func
from .interpolation import locate_func
from .scene import scene_struct
from .types import AxisTables, grid_struct, index_type, input_type, state_type


def axis_mask(axes) -> int:
    return sum(1 << int(a) for a in axes)


@functools.cache
def move_funcs(n: int, m: int, dynamics, free_axes: tuple, table_axes: tuple):
    """(`next_state(x, y0, node, k, t, inputs, scene, tables) -> y`, `next_cell(a, k, y, node,
    inputs, grid, tables) -> (in_bounds, low, high, frac)`). With every axis input-free or
    tabulated, y is assembled from y0 (the input-free axes, once per node) and the tables."""
    vec = state_type(n)
    ivec = index_type(n)
    uvec = input_type(m)
    Scene = scene_struct(n)
    Grid = grid_struct(n)
    wrap = wrap_func(n)
    locate = locate_func(n)
    FREE = axis_mask(free_axes)
    TABLE = axis_mask(table_axes) & ~FREE
    FROM_TABLES = TABLE != 0 and (FREE | TABLE) == (1 << n) - 1

    @wp.func
    def next_state(x: vec, y0: vec, node: ivec, k: int, t: int, inputs: wp.array(dtype=uvec), scene: Scene,
                   tables: AxisTables) -> vec:
        if wp.static(FROM_TABLES):
            y = y0
            for a in range(n):
                if (TABLE >> a) & 1 != 0:
                    y[a] = tables.states[(a * inputs.shape[0] + k) * tables.points + node[a]]
            return y
        return wrap(scene.grid, dynamics(x, inputs[k], t, scene.dynamics_params))

    @wp.func
    def next_cell(a: int, k: int, y: vec, node: ivec, inputs: wp.array(dtype=uvec), grid: Grid,
                  tables: AxisTables) -> wp.vec4:
        if (TABLE >> a) & 1 != 0:
            return tables.cells[(a * inputs.shape[0] + k) * tables.points + node[a]]
        return locate(grid, a, y[a])

    return next_state, next_cell
