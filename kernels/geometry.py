"""Grid geometry as `wp.func`s: node indices and coordinates, periodic wrapping and clamping.
(Region shapes are in regions.py, built from gbe_warp/shapes.)"""


import functools

import warp as wp

from .types import SNAP, grid_struct, index_type, state_type


@functools.cache
def node_index_func(n: int):
    """Per-axis indices of the device's node `i` (flat, row-major): grid node i + grid.offset, which
    wraps around the grid only for a slab's window over a periodic axis 0."""
    ivec = index_type(n)
    Grid = grid_struct(n)

    @wp.func
    def node_index(grid: Grid, i: int) -> ivec:
        j = ivec()
        rest = i + grid.offset
        size = grid.points[0] * grid.strides[0]
        if rest >= size:
            rest = rest - size
        elif rest < 0:
            rest = rest + size
        for kk in range(n):
            k = n - 1 - kk
            j[k] = rest % grid.points[k]
            rest = rest / grid.points[k]
        return j

    return node_index


@functools.cache
def node_state_func(n: int):
    """x of grid node `i` (flat, row-major): its per-axis indices scaled onto the grid."""
    vec = state_type(n)
    Grid = grid_struct(n)
    node_index = node_index_func(n)

    @wp.func
    def node_state(grid: Grid, i: int) -> vec:
        j = node_index(grid, i)
        x = vec()
        for k in range(n):
            x[k] = grid.lower[k] + float(j[k]) * grid.spacing[k]
        return x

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
