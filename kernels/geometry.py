"""Geometry as `wp.func`s: node coordinates, periodic wrapping, sphere and box membership,
and the keep-in function g_t of the invariant-set problem (paper §7)."""


import functools

import warp as wp

from .types import Regions, grid_struct, index_type, state_type


@functools.cache
def node_index_func(n: int):
    """Per-axis indices of grid node `i` (flat, row-major)."""
    ivec = index_type(n)
    Grid = grid_struct(n)

    @wp.func
    def node_index(grid: Grid, i: int) -> ivec:
        j = ivec()
        rest = i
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
def region_funcs(n: int):
    """(contains(region, y, t) -> int, keep_in_value(region, y, t) -> float)."""
    vec = state_type(n)

    @wp.func
    def in_spheres(spheres: wp.array2d(dtype=wp.float32), y: vec, t: float) -> int:
        for s in range(spheres.shape[0]):
            d2 = float(0.0)
            for k in range(n):
                d = y[k] - (spheres[s, k] + t * spheres[s, n + k])
                d2 += spheres[s, 2 * n + k] * d * d
            r = spheres[s, 3 * n]
            if d2 < r * r:
                return 1
        return 0

    @wp.func
    def in_boxes(boxes: wp.array2d(dtype=wp.float32), y: vec, t: float) -> int:
        for b in range(boxes.shape[0]):
            inside = int(1)
            for k in range(n):
                shift = t * boxes[b, 2 * n + k]
                if not (y[k] > boxes[b, k] + shift and y[k] < boxes[b, n + k] + shift):
                    inside = 0
            if inside != 0:
                return 1
        return 0

    @wp.func
    def contains(region: Regions, y: vec, t: float) -> int:
        if in_spheres(region.spheres, y, t) != 0:
            return 1
        return in_boxes(region.boxes, y, t)

    @wp.func
    def keep_in_value(region: Regions, y: vec, t: float) -> float:
        g = float(-wp.inf)
        for s in range(region.spheres.shape[0]):
            d2 = float(0.0)
            for k in range(n):
                d = y[k] - (region.spheres[s, k] + t * region.spheres[s, n + k])
                d2 += region.spheres[s, 2 * n + k] * d * d
            r = region.spheres[s, 3 * n]
            g = wp.max(g, d2 - r * r)
        return g

    return contains, keep_in_value


#: How many nearby spheres a node's candidate list holds; more, and every sphere is tested.
CANDIDATES = 8


@functools.cache
def candidate_type():
    """[sphere count (-1: too many, test all), boxes near (0/1), sphere indices...]."""
    return wp.types.vector(length=CANDIDATES + 2, dtype=wp.int32)


@functools.cache
def obstacle_candidate_funcs(n: int):
    """A conservative cull for the obstacle test at the next states of one node:
    `candidates(region, lo, hi, t)` lists the shapes that may hold a point of the box [lo, hi]
    (all next states of the node lie in it), and `in_candidates(region, cand, y, t)` tests only
    those — the same answer as `contains`, for any y in the box."""
    vec = state_type(n)
    cvec = candidate_type()
    contains, _ = region_funcs(n)

    @wp.func
    def candidates(region: Regions, lo: vec, hi: vec, t: float) -> cvec:
        cand = cvec()
        count = int(0)
        for s in range(region.spheres.shape[0]):
            d2 = float(0.0)
            for k in range(n):
                c = region.spheres[s, k] + t * region.spheres[s, n + k]
                d = wp.max(wp.max(lo[k] - c, c - hi[k]), 0.0)
                d2 += region.spheres[s, 2 * n + k] * d * d
            r = region.spheres[s, 3 * n]
            if d2 < r * r * 1.0001 + 1.0e-12:
                if count >= 0 and count < CANDIDATES:
                    cand[2 + count] = s
                    count = count + 1
                else:
                    count = -1
        cand[0] = count
        for b in range(region.boxes.shape[0]):
            meets = int(1)
            for k in range(n):
                shift = t * region.boxes[b, 2 * n + k]
                if hi[k] < region.boxes[b, k] + shift or lo[k] > region.boxes[b, n + k] + shift:
                    meets = 0
            if meets != 0:
                cand[1] = 1
        return cand

    @wp.func
    def in_candidates(region: Regions, cand: cvec, y: vec, t: float) -> int:
        count = cand[0]
        if count < 0:
            return contains(region, y, t)
        for c in range(count):
            s = cand[2 + c]
            d2 = float(0.0)
            for k in range(n):
                d = y[k] - (region.spheres[s, k] + t * region.spheres[s, n + k])
                d2 += region.spheres[s, 2 * n + k] * d * d
            r = region.spheres[s, 3 * n]
            if d2 < r * r:
                return 1
        if cand[1] != 0:
            for b in range(region.boxes.shape[0]):
                inside = int(1)
                for k in range(n):
                    shift = t * region.boxes[b, 2 * n + k]
                    if not (y[k] > region.boxes[b, k] + shift and y[k] < region.boxes[b, n + k] + shift):
                        inside = 0
                if inside != 0:
                    return 1
        return 0

    return candidates, in_candidates
