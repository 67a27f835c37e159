"""Grid geometry as `wp.func`s: node indices and coordinates, periodic wrapping and clamping.
(Region shapes are in regions.py, built from gbe_warp/shapes.)"""


import functools

import warp as wp

from .fastdiv import fast_div
from .types import SNAP, grid_struct, index_type, state_type


@functools.cache
def node_index_func(n: int):
    """Per-axis indices of the device's node `i` (flat, row-major). In a slab's window its local
    layer is grid layer + grid.window_start (wrapped round a periodic axis 0): the indices stay
    within int32 however many nodes the whole grid has. Each axis's division is fastdiv.py's."""
    ivec = index_type(n)
    Grid = grid_struct(n)

    @wp.func
    def node_index(grid: Grid, i: int) -> ivec:
        j = ivec()
        rest = i
        for kk in range(n):
            k = n - 1 - kk
            q = fast_div(rest, grid.points_magic[k], grid.points_shift[k])
            j[k] = rest - q * grid.points[k]
            rest = q
        layer = j[0] + grid.window_start
        if layer >= grid.points[0]:
            layer = layer - grid.points[0]
        elif layer < 0:
            layer = layer + grid.points[0]
        j[0] = layer
        return j

    return node_index


@functools.cache
def window_layer_func(n: int):
    """`window_layer(grid, j)`: where grid layer j of axis 0 is in a slab's window of layers
    (gbe_warp/slabs.py), the one index a distributed step reads V through: j - window_start,
    wrapped once around a periodic axis 0 (the window holds every layer the step reads)."""
    Grid = grid_struct(n)

    @wp.func
    def window_layer(grid: Grid, j: int) -> int:
        local = j - grid.window_start
        if grid.periodic[0] != 0:
            if local < 0:
                local = local + grid.points[0]
            elif local >= grid.points[0]:
                local = local - grid.points[0]
        return local

    return window_layer


@functools.cache
def index_state_func(n: int):
    """x of the grid node with per-axis indices `j`: the indices scaled onto the grid."""
    vec = state_type(n)
    ivec = index_type(n)
    Grid = grid_struct(n)

    @wp.func
    def index_state(grid: Grid, j: ivec) -> vec:
        x = vec()
        for k in range(n):
            x[k] = grid.lower[k] + float(j[k]) * grid.spacing[k]
        return x

    return index_state


@functools.cache
def node_state_func(n: int):
    """x of grid node `i` (flat, row-major): its per-axis indices scaled onto the grid."""
    vec = state_type(n)
    Grid = grid_struct(n)
    node_index = node_index_func(n)
    index_state = index_state_func(n)

    @wp.func
    def node_state(grid: Grid, i: int) -> vec:
        return index_state(grid, node_index(grid, i))

    return node_state


@functools.cache
def wrap_func(n: int):
    """Periodic coordinates mapped into [lower, upper), clamped axes into [lower, upper]."""
    vec = state_type(n)
    Grid = grid_struct(n)

    @wp.func
    def wrap(grid: Grid, y: vec) -> vec:
        out = y
        for k in range(n):
            if grid.periodic[k] != 0:
                period = grid.upper[k] - grid.lower[k]
                r = y[k] - grid.lower[k]
                r = r - period * wp.floor(r / period)
                if r >= period:
                    r = r - period
                out[k] = grid.lower[k] + r
            elif grid.clamped[k] != 0:
                out[k] = wp.clamp(y[k], grid.lower[k], grid.upper[k])
        return out

    return wrap


@functools.cache
def inside_bounds_func(n: int):
    """1 when x is inside the grid's bounds on every non-periodic axis (to the locate rule's
    snap of 1e-4 cells): a state outside them is not in X_t."""
    vec = state_type(n)
    Grid = grid_struct(n)

    @wp.func
    def inside_bounds(grid: Grid, x: vec) -> int:
        for k in range(n):
            if grid.periodic[k] == 0:
                s = (x[k] - grid.lower[k]) * grid.inv_spacing[k]
                if s < -SNAP or s > float(grid.points[k] - 1) + SNAP:
                    return 0
        return 1

    return inside_bounds


@functools.cache
def node_lookup_funcs(n: int):
    """`nearest_node(grid, x)`: the per-axis indices of the grid node nearest x (rounded, wrapped
    on periodic axes, clamped on the others); `local_index(grid, j)`: node j's flat index in the
    device's nodes — in a slab's window its place there (axis 0 through window_layer)."""
    vec = state_type(n)
    ivec = index_type(n)
    Grid = grid_struct(n)
    window_layer = window_layer_func(n)

    @wp.func
    def nearest_node(grid: Grid, x: vec) -> ivec:
        j = ivec()
        for k in range(n):
            i = int(wp.round((x[k] - grid.lower[k]) * grid.inv_spacing[k]))
            if grid.periodic[k] != 0:
                i = ((i % grid.points[k]) + grid.points[k]) % grid.points[k]
            else:
                i = wp.clamp(i, 0, grid.points[k] - 1)
            j[k] = i
        return j

    @wp.func
    def local_index(grid: Grid, j: ivec) -> int:
        idx = window_layer(grid, j[0]) * grid.strides[0]
        for k in range(1, n):
            idx += j[k] * grid.strides[k]
        return idx

    return nearest_node, local_index
