"""Multilinear interpolation of V(·, t+1) at an off-grid state y (GUIDE §1).

The value is read from the 2^n surrounding nodes; periodic axes wrap; y outside a
non-periodic axis is infeasible (returns +inf). A corner with zero weight is skipped. A corner
that holds no value (+inf: an obstacle node, or no admissible input there; docs/semantics.md)
is left out and the other corners' weights renormalised, so what such a node reports never
leaks into a value; +inf when every weighted corner is left out. Where none is, the sum is not
divided, so values away from nodes without a value are bit-identical to a plain blend.

`locate` (one axis) and `blend` (the corners) are separate so the step can locate
input-independent axes once per node instead of once per input; `layer_cache_func` is the
`LAYERS` interpolation of the step plan (docs/kernels.md)."""

import functools

import warp as wp

from .floats import infinite
from .loads import load_contiguous, on_cpu
from .geometry import window_layer_func
from .types import SNAP, grid_struct, index_type, state_type


@wp.func
def between_layers(z_low: float, z_high: float, f: float) -> float:
    """V between two layers at weight f. Written z_low + f (z_high - z_low) so that it is monotone
    in f (the input runs rely on it) and exact at f = 0 and f = 1."""
    if f <= 0.0:
        return z_low
    if f >= 1.0:
        return z_high
    return z_low + f * (z_high - z_low)


@wp.func
def renormalised(total: float, weight: float) -> float:
    """Σ w·v over the corners read, divided by their weight Σ w (exactly 1 when no corner was left
    out, and then not divided); +inf when every weighted corner was left out."""
    if weight == 1.0:
        return total
    if weight <= 0.0:
        return wp.inf
    return total / weight


@wp.func
def combine_layers(low: wp.vec2, high: wp.vec2, f: float) -> float:
    """V between two layers at weight f, from each layer's (Σ w·v, Σ w) (`layer`): `between_layers`
    when neither left a corner out, else between the two layers' renormalised values at the
    share λ = f·W_high / ((1 − f)·W_low + f·W_high) of the high one, written 1 / (1 + (1 − f)·W_low /
    (f·W_high)) so that every float operation is monotone: V stays monotone in f (the input runs
    rely on it), from low's value at f = 0 to high's at f = 1."""
    if f <= 0.0:
        return renormalised(low[0], low[1])
    if f >= 1.0:
        return renormalised(high[0], high[1])
    if low[1] == 1.0 and high[1] == 1.0:
        return between_layers(low[0], high[0], f)
    if low[1] <= 0.0:
        return renormalised(high[0], high[1])
    if high[1] <= 0.0:
        return renormalised(low[0], low[1])
    share = 1.0 / (1.0 + ((1.0 - f) * low[1]) / (f * high[1]))
    return between_layers(renormalised(low[0], low[1]), renormalised(high[0], high[1]), share)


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
def blend_func(n: int, slab: bool = False):
    """V at the cell (low, high, frac): Σ over the 2^n corners of weight · value, skipping zero
    weights, renormalised over those that hold a value (module docstring). `slab`: V is a slab's
    window (axis-0 layers read through window_layer)."""
    corner_sum = _corner_sum_func(n, -1, slab)
    ivec = index_type(n)
    vec = state_type(n)
    Grid = grid_struct(n)

    @wp.func
    def blend(value: wp.array(dtype=wp.float32), base: int, grid: Grid, low: ivec, high: ivec, frac: vec) -> float:
        s = corner_sum(value, base, grid, low, high, frac)
        return renormalised(s[0], s[1])

    return blend


@functools.cache
def layer_func(n: int, axis: int, slab: bool = False):
    """`layer(value, offset, grid, low, high, frac) -> vec2(Σ w·v, Σ w)` over the 2^(n-1) corners
    of the other axes on one grid layer of `axis` (its index already in `offset`), as
    `_corner_sum_func` reads them; `combine_layers` mixes two layers.

    The sweep's layer cache uses it when only `axis` moves between consecutive inputs: the other
    axes' corners and weights stay the same, so a layer read for one input serves every
    following input whose next state falls in the same cell of `axis`."""
    return _corner_sum_func(n, axis, slab)


@functools.cache
def _corner_sum_func(n: int, axis: int, slab: bool = False):
    """vec2(Σ w·v, Σ w) over the corners (every axis but `axis`; -1: all axes) with nonzero weight
    that hold a value (not +inf); Σ w is exactly 1.0 when none was left out."""
    vec = state_type(n)
    ivec = index_type(n)
    Grid = grid_struct(n)
    corners = 2**n
    AXIS = int(axis)
    SKIP = 0 if AXIS < 0 else 1 << AXIS
    SLAB = bool(slab) and AXIS != 0
    window_layer = window_layer_func(n)

    @wp.func
    def corner(c: int, base: int, grid: Grid, low: ivec, high: ivec, frac: vec):
        """Corner c's weight and its index in V."""
        w = float(1.0)
        idx = base
        for k in range(n):
            if k != AXIS:
                j = low[k]
                if (c >> k) & 1 != 0:
                    w = w * frac[k]
                    j = high[k]
                else:
                    w = w * (1.0 - frac[k])
                if wp.static(SLAB):
                    if k == 0:
                        j = window_layer(grid, j)
                idx = idx + j * grid.strides[k]
        return w, idx

    @wp.func
    def corner_sum(value: wp.array(dtype=wp.float32), base: int, grid: Grid, low: ivec, high: ivec,
                   frac: vec) -> wp.vec2:
        # On the CPU, first as if every corner held a value: where one does not (+inf), w·v makes
        # the sum +inf or NaN and the corners are read again, leaving it out. Where none is left
        # out both are the same additions in the same order, bit for bit (Dubins' step 0.87× on
        # the CPU; on sm_90 its frame grew 224 → 272 bytes: not on the card until timed there).
        total = float(0.0)
        if on_cpu() != 0:
            for c in range(corners):
                if c & SKIP == 0:
                    w, idx = corner(c, base, grid, low, high, frac)
                    if w > 0.0:
                        total = total + w * load_contiguous(value, idx)
            if total - total == 0.0:
                return wp.vec2(total, 1.0)
            total = 0.0
        weight = float(0.0)
        left_out = int(0)
        for c in range(corners):
            if c & SKIP == 0:
                w, idx = corner(c, base, grid, low, high, frac)
                if w > 0.0:
                    v = load_contiguous(value, idx)
                    if infinite(v):
                        left_out = 1
                    else:
                        total = total + w * v
                        weight = weight + w
        if left_out == 0:
            weight = 1.0
        return wp.vec2(total, weight)

    return corner_sum


@functools.cache
def layer_cache_type(n: int):
    """The layer cache of one node's input loop: grid index and (Σ w·v, Σ w) of the last two layers
    of the cached axis read (-1: none), the other axes' cell they are valid for, and `z`, the
    value of the last lookup (+inf when it is not a value)."""
    vec = state_type(n)
    ivec = index_type(n)

    @wp.struct
    class LayerCache:
        index_a: int
        value_a: wp.vec2
        index_b: int
        value_b: wp.vec2
        low: ivec
        frac: vec
        z: float

    return LayerCache


@functools.cache
def layer_cache_func(n: int, axis: int, others: int, slab: bool = False):
    """(`empty_cache() -> LayerCache`, `cached_layer`, `lookup`): V(y) on the cell (low, high, frac)
    through the cache of layers of `axis`. `others` (a bitmask) are the other axes that move with
    the input: a change of their cell or weight empties the cache. A hit costs one lerp instead of
    2^n loads; a miss reads the layer (2^(n-1) corners) and keeps it."""
    vec = state_type(n)
    ivec = index_type(n)
    Grid = grid_struct(n)
    Cache = layer_cache_type(n)
    layer = layer_func(n, axis, slab)
    AXIS = int(axis)
    OTHERS = int(others)
    SLAB_AXIS = bool(slab) and AXIS == 0  # the cached axis is the slabs' axis: its layers through the window
    window_layer = window_layer_func(n)

    @wp.func
    def empty_cache() -> Cache:
        cache = Cache()
        cache.index_a = -1
        cache.index_b = -1
        return cache

    @wp.func
    def cached_layer(value_next: wp.array(dtype=wp.float32), base: int, grid: Grid, low: ivec, high: ivec, frac: vec,
                     j: int, index_a: int, value_a: wp.vec2, index_b: int, value_b: wp.vec2) -> wp.vec2:
        """(Σ w·v, Σ w) over the other axes on layer j of the axis: from the cache when one of its
        layers is j, else read from V."""
        if j == index_a:
            return value_a
        if j == index_b:
            return value_b
        if wp.static(SLAB_AXIS):
            return layer(value_next, base + window_layer(grid, j) * grid.strides[AXIS], grid, low, high, frac)
        return layer(value_next, base + j * grid.strides[AXIS], grid, low, high, frac)

    @wp.func
    def lookup(cache: Cache, value_next: wp.array(dtype=wp.float32), base: int, grid: Grid, low: ivec, high: ivec,
               frac: vec) -> Cache:
        out = cache
        if wp.static(OTHERS != 0):
            same = int(1)
            for a in range(n):
                if (OTHERS >> a) & 1 != 0:
                    if low[a] != out.low[a] or frac[a] != out.frac[a]:
                        same = 0
            if same == 0:
                out.index_a = -1
                out.index_b = -1
                out.low = low
                out.frac = frac
        f = frac[AXIS]
        z_low = wp.vec2(0.0, 0.0)
        z_high = wp.vec2(0.0, 0.0)
        if f < 1.0:
            z_low = cached_layer(value_next, base, grid, low, high, frac, low[AXIS], out.index_a, out.value_a,
                                 out.index_b, out.value_b)
        if f > 0.0:
            z_high = cached_layer(value_next, base, grid, low, high, frac, high[AXIS], out.index_b, out.value_b,
                                  out.index_a, out.value_a)
        if f < 1.0:
            out.index_a = low[AXIS]
            out.value_a = z_low
        if f > 0.0:
            out.index_b = high[AXIS]
            out.value_b = z_high
        out.z = combine_layers(z_low, z_high, f)
        return out

    return empty_cache, cached_layer, lookup
