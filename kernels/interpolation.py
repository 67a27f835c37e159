"""Multilinear interpolation of V(·, t+1) at an off-grid state y (GUIDE §1).

The value is read from the 2^n surrounding nodes; periodic axes wrap; y outside a
non-periodic axis is infeasible (returns +inf). A corner with zero weight is skipped and an
infinite corner with nonzero weight makes the result +inf, so no NaN can appear.

`locate` (one axis) and `blend` (the corners) are separate so the sweep kernel can locate
input-independent axes once per node instead of once per input."""

import functools

import warp as wp

from .types import SNAP, grid_struct, index_type, state_type


@functools.cache
def locate_func(n: int):
    """(in_bounds, low, high, frac) of coordinate yk on axis k, as a vec4 (indices exact below 2^24)."""
    Grid = grid_struct(n)

    @wp.func
    def locate(grid: Grid, k: int, yk: float) -> wp.vec4:
        s = (yk - grid.lower[k]) * grid.inv_spacing[k]
        last = grid.points[k] - 1
        if grid.periodic[k] == 0:
            if s < -SNAP or s > float(last) + SNAP:
                return wp.vec4(0.0, 0.0, 0.0, 0.0)
        fl = wp.floor(s)
        f = s - fl
        j = int(fl)
        if f < SNAP:
            f = 0.0
        elif f > 1.0 - SNAP:
            f = 0.0
            j = j + 1
        hi = int(0)
        if grid.periodic[k] == 0:
            if j < 0:
                j = 0
                f = 0.0
            if j >= last:
                j = last - 1
                f = 1.0
            hi = j + 1
        else:
            # y is wrapped into [lower, upper) first, so j is in [-1, p]: no integer modulo needed.
            p = grid.points[k]
            if j >= p:
                j = j - p
            if j < 0:
                j = j + p
            hi = j + 1
            if hi >= p:
                hi = 0
        return wp.vec4(1.0, float(j), float(hi), f)

    return locate


@functools.cache
def blend_func(n: int):
    """Σ over the 2^n corners of weight · value, skipping zero weights, +inf if a weighted corner is."""
    return _corner_sum_func(n, -1)


@functools.cache
def layer_func(n: int, axis: int):
    """`layer(value, offset, grid, low, high, frac)`: the interpolated value on one grid layer of
    `axis` (its index already in `offset`), blending the 2^(n-1) corners of the other axes.

    The sweep's layer cache uses it when only `axis` moves between consecutive inputs: the other
    axes' corners and weights stay the same, so a layer read for one input serves every
    following input whose next state falls in the same cell of `axis`."""
    return _corner_sum_func(n, axis)


@functools.cache
def _corner_sum_func(n: int, axis: int):
    """The weighted corner sum over every axis but `axis` (-1: over all axes)."""
    vec = state_type(n)
    ivec = index_type(n)
    Grid = grid_struct(n)
    corners = 2**n
    AXIS = int(axis)
    SKIP = 0 if AXIS < 0 else 1 << AXIS

    @wp.func
    def corner_sum(value: wp.array(dtype=wp.float32), base: int, grid: Grid, low: ivec, high: ivec, frac: vec) -> float:
        total = float(0.0)
        for c in range(corners):
            if c & SKIP == 0:
                w = float(1.0)
                idx = base
                for k in range(n):
                    if k != AXIS:
                        if (c >> k) & 1 != 0:
                            w = w * frac[k]
                            idx = idx + high[k] * grid.strides[k]
                        else:
                            w = w * (1.0 - frac[k])
                            idx = idx + low[k] * grid.strides[k]
                if w > 0.0:
                    v = value[idx]
                    if wp.isinf(v):
                        return wp.inf
                    total = total + w * v
        return total

    return corner_sum
