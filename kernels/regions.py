"""Regions in the kernels: every registered shape kind (gbe_warp/shapes) in one packed table,
and the region tests composed from the kinds' own `wp.func`s.

`Regions.rows` holds one row per shape, grouped by kind in registry order; the rows of kind j
are `starts[j] <= r < starts[j + 1]`. Each test below is a chain of one link per kind, built
once per dimension, so a new kind needs no edit here."""

import functools

import warp as wp

from ..shapes import SHAPES, KernelFuncs
from .types import state_type

#: How many nearby shapes a node's candidate list holds; more, and every shape is tested.
CANDIDATES = 8


@functools.cache
def starts_type():
    """The first row of each kind, and the end."""
    return wp.types.vector(length=len(SHAPES) + 1, dtype=wp.int32)


@functools.cache
def regions_struct():
    Starts = starts_type()

    @wp.struct
    class Regions:
        rows: wp.array2d(dtype=wp.float32)
        starts: Starts
        #: Per row, the `wp.Mesh` id of a mesh shape (0 for the other kinds): its BVH on this device.
        meshes: wp.array(dtype=wp.uint64)

    return Regions


@functools.cache
def candidate_type():
    """[blocked flag (hoisted test) or mask base, shape count (-1: too many, test all), rows...]."""
    return wp.types.vector(length=CANDIDATES + 2, dtype=wp.int32)


@functools.cache
def region_funcs(n: int, meshes: bool = False):
    """`RegionFuncs` for states with n coordinates; the kinds that query meshes only with
    `meshes` (a mesh query costs every kernel that links it seconds of compilation)."""
    vec = state_type(n)
    Regions = regions_struct()
    kinds = [shape.kernel_funcs(n) for shape in SHAPES]

    @wp.func
    def nothing(region: Regions, y: vec, t: float) -> int:
        return 0

    @wp.func
    def no_level(region: Regions, y: vec, t: float) -> float:
        return -wp.inf

    @wp.func
    def far(region: Regions, y: vec, t: float) -> float:
        return wp.inf

    @wp.func
    def no_row(region: Regions, r: int, y: vec, t: float) -> int:
        return 0

    @wp.func
    def no_term(region: Regions, r: int, a: int, ya: float, t: float) -> float:
        return 0.0

    @wp.func
    def no_bound(region: Regions, r: int, t: float) -> float:
        """-inf: the row's kind has no separable test."""
        return -wp.inf

    contains, keep_in_value, signed_distance, inside_row = nothing, no_level, far, no_row
    axis_term_row, term_bound_row = no_term, no_bound
    kinds = [_on_region(n, k, SHAPES[j].reads_meshes) for j, k in enumerate(kinds)]
    for j in reversed(range(len(kinds))):
        if SHAPES[j].reads_meshes and not meshes:
            continue
        contains = _contains_link(n, contains, kinds[j].inside, j)
        keep_in_value = _fold_link(n, keep_in_value, kinds[j].level, j, largest=True)
        signed_distance = _fold_link(n, signed_distance, kinds[j].signed_distance, j, largest=False)
        inside_row = _row_link(n, inside_row, kinds[j].inside, j)
        if kinds[j].axis_term is not None:
            axis_term_row, term_bound_row = _term_links(axis_term_row, term_bound_row, kinds[j], j)
    return RegionFuncs(contains, keep_in_value, signed_distance, *_cull_funcs(n, kinds, contains, inside_row),
                       axis_term_row, term_bound_row)


def _term_links(rest_term, rest_bound, kind, J):
    """axis_term_row(region, r, a, ya, t) and term_bound_row(region, r, t): row r's separable test
    when it is of kind J (rows of kinds without one: no_bound's -inf)."""
    Regions = regions_struct()
    term, bound = kind.axis_term, kind.term_bound

    @wp.func
    def axis_term_row(region: Regions, r: int, a: int, ya: float, t: float) -> float:
        if r >= region.starts[J] and r < region.starts[J + 1]:
            return term(region, r, a, ya, t)
        return rest_term(region, r, a, ya, t)

    @wp.func
    def term_bound_row(region: Regions, r: int, t: float) -> float:
        if r >= region.starts[J] and r < region.starts[J + 1]:
            return bound(region, r, t)
        return rest_bound(region, r, t)

    return axis_term_row, term_bound_row


def _on_region(n: int, funcs, reads_meshes: bool):
    """A kind's funcs taking the whole region (region, r, ...): its rows, and for a kind that
    queries meshes (shapes/mesh.py) the region's per-row mesh ids too."""
    vec = state_type(n)
    Regions = regions_struct()
    inside, level, distance, meets = funcs.inside, funcs.level, funcs.signed_distance, funcs.meets
    separable = None
    if funcs.axis_term is not None and not reads_meshes:
        axis_term, term_bound = funcs.axis_term, funcs.term_bound

        @wp.func
        def axis_term_r(region: Regions, r: int, a: int, ya: float, t: float) -> float:
            return axis_term(region.rows, r, a, ya, t)

        @wp.func
        def term_bound_r(region: Regions, r: int, t: float) -> float:
            return term_bound(region.rows, r, t)

        separable = (axis_term_r, term_bound_r)
    if reads_meshes:

        @wp.func
        def inside_r(region: Regions, r: int, y: vec, t: float) -> int:
            return inside(region.rows, region.meshes, r, y, t)

        @wp.func
        def level_r(region: Regions, r: int, y: vec, t: float) -> float:
            return level(region.rows, region.meshes, r, y, t)

        @wp.func
        def distance_r(region: Regions, r: int, y: vec, t: float) -> float:
            return distance(region.rows, region.meshes, r, y, t)

        @wp.func
        def meets_r(region: Regions, r: int, lo: vec, hi: vec, t: float) -> int:
            return meets(region.rows, region.meshes, r, lo, hi, t)
    else:

        @wp.func
        def inside_r(region: Regions, r: int, y: vec, t: float) -> int:
            return inside(region.rows, r, y, t)

        @wp.func
        def level_r(region: Regions, r: int, y: vec, t: float) -> float:
            return level(region.rows, r, y, t)

        @wp.func
        def distance_r(region: Regions, r: int, y: vec, t: float) -> float:
            return distance(region.rows, r, y, t)

        @wp.func
        def meets_r(region: Regions, r: int, lo: vec, hi: vec, t: float) -> int:
            return meets(region.rows, r, lo, hi, t)

    return KernelFuncs(inside_r, level_r, distance_r, meets_r, *(separable or (None, None)))


class RegionFuncs:
    """contains(region, y, t) -> int; keep_in_value(region, y, t) -> float (max of the shapes'
    levels: g_t, negative inside every shape); signed_distance(region, y, t) -> float (min);
    candidates(region, lo, hi, t) -> cvec and in_candidates(region, cand, y, t) -> int: a cull
    that answers as `contains` does for any y in the box [lo, hi]; axis_term_row(region, r, a, ya,
    t) and term_bound_row(region, r, t): row r's separable test (shapes/base.py; bound -inf: the
    row's kind has none). contains_listed(region, listed, at, y, t) and candidates_listed(region,
    listed, at, lo, hi, t): `contains` and `candidates` over the rows listed in row `at` of
    `listed` (count, rows ascending) — the same answers when the list holds every row that can
    contain y or meet the box (gbe_warp/layer_lists.py); meets_row(region, r, lo, hi, t): row r's
    cull test alone (the row lists')."""

    def __init__(self, contains, keep_in_value, signed_distance, candidates, in_candidates, contains_listed,
                 candidates_listed, meets_row, axis_term_row, term_bound_row):
        self.contains = contains
        self.keep_in_value = keep_in_value
        self.signed_distance = signed_distance
        self.candidates = candidates
        self.in_candidates = in_candidates
        self.contains_listed = contains_listed
        self.candidates_listed = candidates_listed
        self.meets_row = meets_row
        self.axis_term_row = axis_term_row
        self.term_bound_row = term_bound_row


def _contains_link(n, rest, inside, J):
    vec = state_type(n)
    Regions = regions_struct()

    @wp.func
    def contains(region: Regions, y: vec, t: float) -> int:
        for r in range(region.starts[J], region.starts[J + 1]):
            if inside(region, r, y, t) != 0:
                return 1
        return rest(region, y, t)

    return contains


def _fold_link(n, rest, per_row, J, largest: bool):
    """The max (`largest`) or min of `per_row` over the rows of kind J and the `rest` of the kinds."""
    vec = state_type(n)
    Regions = regions_struct()
    LARGEST = bool(largest)

    @wp.func
    def fold(region: Regions, y: vec, t: float) -> float:
        d = rest(region, y, t)
        for r in range(region.starts[J], region.starts[J + 1]):
            if wp.static(LARGEST):
                d = wp.max(d, per_row(region, r, y, t))
            else:
                d = wp.min(d, per_row(region, r, y, t))
        return d

    return fold


def _row_link(n, rest, inside, J):
    """inside_row(region, r, y, t): row r's own test, dispatched on the kind ranges."""
    vec = state_type(n)
    Regions = regions_struct()

    @wp.func
    def inside_row(region: Regions, r: int, y: vec, t: float) -> int:
        if r < region.starts[J + 1]:
            return inside(region, r, y, t)
        return rest(region, r, y, t)

    return inside_row


def _cull_funcs(n, kinds, contains, inside_row):
    vec = state_type(n)
    cvec = candidate_type()
    Regions = regions_struct()
    K = len(kinds)

    @wp.func
    def meets_none(region: Regions, r: int, lo: vec, hi: vec, t: float) -> int:
        return 0

    meets_row = meets_none
    for j in reversed(range(K)):
        meets_row = _meets_link(n, meets_row, kinds[j].meets, j)

    @wp.func
    def candidates(region: Regions, lo: vec, hi: vec, t: float) -> cvec:
        """The rows that meet the box [lo, hi], in one list (count -1 once it overflows)."""
        cand = cvec()
        count = int(0)
        for r in range(region.starts[K]):
            if meets_row(region, r, lo, hi, t) != 0:
                if count >= 0 and count < CANDIDATES:
                    cand[2 + count] = r
                    count = count + 1
                else:
                    count = -1
        cand[1] = count
        return cand

    @wp.func
    def in_candidates(region: Regions, cand: cvec, y: vec, t: float) -> int:
        count = cand[1]
        if count < 0:
            return contains(region, y, t)
        for c in range(count):
            if inside_row(region, cand[2 + c], y, t) != 0:
                return 1
        return 0

    @wp.func
    def contains_listed(region: Regions, listed: wp.array2d(dtype=wp.int32), at: int, y: vec, t: float) -> int:
        for j in range(listed[at, 0]):
            if inside_row(region, listed[at, 1 + j], y, t) != 0:
                return 1
        return 0

    @wp.func
    def candidates_listed(region: Regions, listed: wp.array2d(dtype=wp.int32), at: int, lo: vec, hi: vec,
                          t: float) -> cvec:
        cand = cvec()
        count = int(0)
        for j in range(listed[at, 0]):
            r = listed[at, 1 + j]
            if meets_row(region, r, lo, hi, t) != 0:
                if count >= 0 and count < CANDIDATES:
                    cand[2 + count] = r
                    count = count + 1
                else:
                    count = -1
        cand[1] = count
        return cand

    return candidates, in_candidates, contains_listed, candidates_listed, meets_row


def _meets_link(n, rest, meets, J):
    """meets_row(region, r, lo, hi, t): row r's cull test, dispatched on the kind ranges."""
    vec = state_type(n)
    Regions = regions_struct()

    @wp.func
    def meets_row(region: Regions, r: int, lo: vec, hi: vec, t: float) -> int:
        if r < region.starts[J + 1]:
            return meets(region, r, lo, hi, t)
        return rest(region, r, lo, hi, t)

    return meets_row
