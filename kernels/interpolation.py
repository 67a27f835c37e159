"""Multilinear interpolation of V(·, t+1) at an off-grid state y (GUIDE §1).

The value is read from the 2^n surrounding nodes; periodic axes wrap; y outside a
non-periodic axis is infeasible (returns +inf). A corner with zero weight is skipped and an
infinite corner with nonzero weight makes the result +inf, so no NaN can appear."""


import functools

import warp as wp

from .types import SNAP, grid_struct, index_type, state_type


@functools.cache
def interpolate_func(n: int):
    vec = state_type(n)
    ivec = index_type(n)
    Grid = grid_struct(n)
    corners = 2**n

    @wp.func
    def interpolate(value: wp.array(dtype=wp.float32), base: int, grid: Grid, y: vec) -> float:
        low = ivec()
        high = ivec()
        frac = vec()
        for k in range(n):
            s = (y[k] - grid.lower[k]) * grid.inv_spacing[k]
            last = grid.points[k] - 1
            if grid.periodic[k] == 0:
                if s < -SNAP or s > float(last) + SNAP:
                    return wp.inf
            fl = wp.floor(s)
            f = s - fl
            j = int(fl)
            if f < SNAP:
                f = 0.0
            elif f > 1.0 - SNAP:
                f = 0.0
                j = j + 1
            if grid.periodic[k] == 0:
                if j < 0:
                    j = 0
                    f = 0.0
                if j >= last:
                    j = last - 1
                    f = 1.0
                low[k] = j
                high[k] = j + 1
            else:
                p = grid.points[k]
                j = ((j % p) + p) % p
                low[k] = j
                high[k] = (j + 1) % p
            frac[k] = f
        total = float(0.0)
        for c in range(corners):
            w = float(1.0)
            idx = base
            for k in range(n):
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

    return interpolate
