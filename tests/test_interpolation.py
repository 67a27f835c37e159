"""kernels/interpolation.py function by function: `locate`, `blend`, `layer` and `between_layers`,
each run by a small kernel (tests/_unit_kernels.py) on arrays of inputs and compared with
float64 NumPy formulas written from the definitions (GUIDE §1: multilinear interpolation of the
2^n surrounding nodes, periodic axes wrap, outside a bounded axis is infeasible, a corner of
zero weight is skipped, a weighted +inf corner — no value: an obstacle node, or no admissible
input there — is left out and the other weights renormalised, +inf when all are left out). Exact where the maths is: at nodes, at
weights 0 and 1; affine data to float32 rounding."""

import itertools
import math

import numpy as np
import pytest
import warp as wp

from gbe_warp.grid import Grid
from gbe_warp.kernels.types import index_type, state_type

import _unit_kernels as uk

#: The snap rule: a coordinate within 1e-4 cells of a node is on the node.
SNAP = 1.0e-4
#: float32 arithmetic on values of order 1, summed over at most 64 corners.
TOL = 1.0e-5

LOCATE_DIMS = [n for n in uk.DIMS if n not in uk.BLEND_ONLY_DIMS]


def grids(n: int) -> list[Grid]:
    """Two n-D grids; each axis is periodic in one of them and bounded in the other."""
    lower = [-1.0, 0.0, -2.5, 0.5, 3.0, -0.25][:n]
    upper = [1.0, 2 * math.pi, 0.5, 1.7, 4.5, 0.25][:n]
    return [
        Grid(lower, upper, [5, 4, 6, 3, 3, 4][:n], [k % 2 == 1 for k in range(n)]),
        Grid(lower, upper, [3, 7, 4, 5, 4, 3][:n], [k % 2 == 0 for k in range(n)]),
    ]


def bounded(grid: Grid) -> Grid:
    return Grid(grid.lower, grid.upper, grid.points, [False] * grid.ndim)


# -- float64 references --------------------------------------------------------------------------


def locate_reference(s: np.ndarray, points: int, periodic: bool):
    """(in_bounds, low, high, frac) of fractional grid coordinates s on one axis: snapped to a
    node within SNAP of it; a bounded axis has cells 0..points-2 (the last node is the high end
    of the last cell, frac 1), a periodic one cells 0..points-1, the last one wrapping to node 0."""
    nearest = np.round(s)
    s = np.where(np.abs(s - nearest) < SNAP, nearest, s)
    if periodic:
        cell = np.floor(s)
        return np.ones(s.shape, bool), np.mod(cell, points), np.mod(cell + 1, points), s - cell
    low = np.clip(np.floor(s), 0, points - 2)
    return (s >= 0) & (s <= points - 1), low, low + 1, s - low


def blend_reference(value: np.ndarray, strides, base, low, high, frac):
    """Σ over the 2^n corners of Π_k (frac_k or 1 − frac_k) · V[corner] / Σ of those weights, over
    the corners of nonzero weight that are finite; +inf where none is. Also returns, per sample,
    whether a +inf corner of nonzero weight was left out (the renormalised case)."""
    n = low.shape[1]
    frac = frac.astype(np.float64)
    total = np.zeros(len(base))
    kept = np.zeros(len(base))
    left_out = np.zeros(len(base), bool)
    for bits in itertools.product((0, 1), repeat=n):
        bits = np.array(bits, bool)
        weight = np.prod(np.where(bits, frac, 1.0 - frac), axis=1)
        v = value[base + np.where(bits, high, low) @ np.asarray(strides)].astype(np.float64)
        used = (weight > 0) & np.isfinite(v)
        left_out |= (weight > 0) & np.isinf(v)
        total += np.where(used, weight * np.where(used, v, 0.0), 0.0)
        kept += np.where(used, weight, 0.0)
    with np.errstate(invalid="ignore"):
        out = np.where(kept > 0, total / np.where(kept > 0, kept, 1.0), np.inf)
    return np.where(left_out, out, total), left_out


def cell_samples(grid: Grid, count: int, rng):
    """Random cells (low, high = the next node, wrapping on periodic axes) and weights frac, about
    30 % of them exactly 0 or 1; the first sample is the last cell on every axis."""
    points = np.array(grid.points)
    periodic = np.array(grid.periodic)
    cells = np.where(periodic, points, points - 1)
    low = rng.integers(0, cells, size=(count, grid.ndim))
    low[0] = cells - 1
    high = np.where(periodic, (low + 1) % points, low + 1)
    frac = rng.uniform(0.0, 1.0, (count, grid.ndim))
    pick = rng.random((count, grid.ndim))
    frac[pick < 0.15] = 0.0
    frac[pick > 0.85] = 1.0
    return low.astype(np.int32), high.astype(np.int32), frac.astype(np.float32)


def run_blend(device, grid, value, base, low, high, frac):
    n = grid.ndim
    kernel = uk.interpolation_kernels()[n].blend
    (out,) = uk.launch(kernel, device, [uk.grid_args(grid), (value, wp.float32), (base.astype(np.int32), wp.int32),
                                        (low, index_type(n)), (high, index_type(n)), (frac, state_type(n))],
                       [(wp.float32, len(base))])
    return out


# -- locate ---------------------------------------------------------------------------------------


def locate_samples(points: int, periodic: bool, rng) -> np.ndarray:
    """Fractional coordinates on one axis: every node, half and twice SNAP off each, random points
    of every cell; bounded: points just inside and outside both ends (by SNAP/2 and 2·SNAP) and
    far out; periodic (y wrapped, as the sweep passes it): up to one cell past either end."""
    nodes = np.arange(points + 1 if periodic else points, dtype=np.float64)
    cells = points if periodic else points - 1
    inner = np.repeat(np.arange(cells), 6) + rng.uniform(0.01, 0.99, 6 * cells)
    s = [nodes, nodes + 0.5 * SNAP, nodes - 0.5 * SNAP, nodes + 2 * SNAP, nodes - 2 * SNAP, inner]
    if periodic:
        s += [rng.uniform(-0.99, -0.01, 4), points + rng.uniform(0.01, 0.99, 4), [-1.0]]
    else:
        s += [[-0.3, -1.5, points - 1 + 0.7, points + 3.0]]
    return np.concatenate(s)


@pytest.mark.parametrize("n", LOCATE_DIMS)
def test_locate_matches_the_cell_rule_on_every_axis(device, n):
    rng = np.random.default_rng(10 + n)
    kernel = uk.interpolation_kernels()[n].locate
    checked = {True: 0, False: 0}
    for grid in grids(n):
        axis, y, want = [], [], []
        for k in range(n):
            s = locate_samples(grid.points[k], grid.periodic[k], rng)
            yk = (grid.lower[k] + s * grid.spacing[k]).astype(np.float32)
            axis.append(np.full(len(s), k))
            y.append(yk)
            s_of_y = (yk.astype(np.float64) - grid.lower[k]) / grid.spacing[k]
            want.append(np.stack(locate_reference(s_of_y, grid.points[k], grid.periodic[k]), axis=1))
            checked[grid.periodic[k]] += len(s)
        axis, y, want = np.concatenate(axis).astype(np.int32), np.concatenate(y), np.concatenate(want)
        (cell,) = uk.launch(kernel, device, [uk.grid_args(grid), (axis, wp.int32), (y, wp.float32)],
                            [(wp.vec4, len(y))])
        np.testing.assert_array_equal(cell[:, 0], want[:, 0], err_msg="in-bounds flag")
        inside = want[:, 0] == 1
        assert 0 < inside.sum() < len(y) or all(grid.periodic)
        np.testing.assert_array_equal(cell[inside, 1], want[inside, 1], err_msg="low node")
        np.testing.assert_array_equal(cell[inside, 2], want[inside, 2], err_msg="high node")
        frac, frac_want = cell[inside, 3], want[inside, 3]
        exact = (frac_want == 0.0) | (frac_want == 1.0)
        np.testing.assert_array_equal(frac[exact], frac_want[exact], err_msg="weight on a node")
        np.testing.assert_allclose(frac[~exact], frac_want[~exact], rtol=0, atol=TOL, err_msg="weight")
    assert checked[True] and checked[False]


LOCATE_CASES = {
    # 1-D [0, 1], 5 nodes, spacing 0.25: (y, (in_bounds, low, high, frac))
    "bounded": (Grid([0.0], [1.0], [5]), [
        (0.0, (1, 0, 1, 0.0)),
        (0.625, (1, 2, 3, 0.5)),
        (0.5, (1, 2, 3, 0.0)),
        (1.0, (1, 3, 4, 1.0)),  # the last node: the high end of the last cell
        (0.25 + 0.25 * 0.5e-4, (1, 1, 2, 0.0)),  # within SNAP of node 1
        (0.25 - 0.25 * 0.5e-4, (1, 1, 2, 0.0)),
        (0.25 + 0.25 * 2e-4, (1, 1, 2, 2e-4)),  # past SNAP: a weight of 2e-4
        (1.0 - 0.25 * 0.5e-4, (1, 3, 4, 1.0)),
        (-0.25 * 0.5e-4, (1, 0, 1, 0.0)),  # just outside, within SNAP: on the end node
        (1.0 + 0.25 * 0.5e-4, (1, 3, 4, 1.0)),
        (-0.25 * 2e-4, (0, None, None, None)),  # outside by more than SNAP
        (1.0 + 0.25 * 2e-4, (0, None, None, None)),
        (-3.0, (0, None, None, None)),
        (7.0, (0, None, None, None)),
    ]),
    # 1-D [0, 1) periodic, 4 nodes, spacing 0.25
    "periodic": (Grid([0.0], [1.0], [4], [True]), [
        (0.0, (1, 0, 1, 0.0)),
        (0.75, (1, 3, 0, 0.0)),
        (0.9, (1, 3, 0, 0.6)),  # the last cell wraps to node 0
        (1.0 - 0.25 * 0.5e-4, (1, 0, 1, 0.0)),  # within SNAP below upper: node 0
        (1.0 - 0.25 * 2e-4, (1, 3, 0, 1.0 - 2e-4)),
        (0.25 * 0.5e-4, (1, 0, 1, 0.0)),
    ]),
}


@pytest.mark.parametrize("case", sorted(LOCATE_CASES))
def test_locate_edge_cases_of_one_axis(device, case):
    grid, rows = LOCATE_CASES[case]
    y = np.array([r[0] for r in rows], np.float32)
    (cell,) = uk.launch(uk.interpolation_kernels()[1].locate, device,
                        [uk.grid_args(grid), (np.zeros(len(y), np.int32), wp.int32), (y, wp.float32)],
                        [(wp.vec4, len(y))])
    for (yk, want), got in zip(rows, cell):
        assert got[0] == want[0], (yk, got)
        if want[0]:
            assert (got[1], got[2]) == want[1:3], (yk, got)
            assert got[3] == pytest.approx(want[3], abs=2e-6), (yk, got)
            if want[3] in (0.0, 1.0):
                assert got[3] == want[3], (yk, got)


# -- blend ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("n", uk.DIMS)
def test_blend_matches_the_multilinear_formula_with_infinite_corners(device, n):
    """Random data in several slices of V (the sweep's `base` offset), some with +inf nodes: the
    renormalised blend where a weighted corner is +inf, the plain sum (undivided) where none is,
    +inf where all are."""
    rng = np.random.default_rng(20 + n)
    count = 300
    for grid in grids(n):
        size = grid.size
        inf_share = [0.0, 0.0, 0.5 / 2**n, 1.0 / 2**n, 3.0 / 2**n, 0.3, 0.9, 1.0]
        value = rng.standard_normal((len(inf_share), size))
        for s, share in enumerate(inf_share):
            value[s, rng.random(size) < share] = np.inf
        value = value.reshape(-1).astype(np.float32)
        base = rng.integers(0, len(inf_share), count) * size
        low, high, frac = cell_samples(grid, count, rng)
        got = run_blend(device, grid, value, base, low, high, frac)
        want, left_out = blend_reference(value, grid.strides, base, low, high, frac)
        assert not np.isnan(got).any()
        np.testing.assert_array_equal(np.isposinf(got), np.isinf(want))
        finite = np.isfinite(want)
        np.testing.assert_allclose(got[finite], want[finite], rtol=TOL, atol=TOL)
        # every side of the rule was exercised: +inf, renormalised, plain
        assert np.isinf(want).sum() >= 5 and (finite & left_out).sum() >= 5 and (finite & ~left_out).sum() >= 5


@pytest.mark.parametrize("n", uk.DIMS)
def test_blend_is_exact_on_affine_data_and_at_nodes(device, n):
    rng = np.random.default_rng(30 + n)
    grid = bounded(grids(n)[0])
    slope = rng.uniform(-1.0, 1.0, n)
    value = (grid.nodes() @ slope + 0.25).astype(np.float32)
    low, high, frac = cell_samples(grid, 300, rng)
    frac[:60] = rng.integers(0, 2, (60, n))  # weights all 0 or 1: a node
    base = np.zeros(len(low), np.int64)
    got = run_blend(device, grid, value, base, low, high, frac)
    x = np.asarray(grid.lower) + (low + frac.astype(np.float64)) * np.asarray(grid.spacing)
    np.testing.assert_allclose(got, x @ slope + 0.25, rtol=0, atol=TOL)
    node = np.where(frac[:60] == 1.0, high[:60], low[:60]) @ np.asarray(grid.strides)
    np.testing.assert_array_equal(got[:60], value[node])


def test_blend_infinity_rule_by_hand(device):
    """2-D cell between nodes 0, 1 (axis 1) and 3, 4 (axis 0) of a 3 × 3 grid, node 4 with no value
    (+inf): left out, the other three corners' weights renormalised; +inf only where node 4 has
    all the weight."""
    grid = Grid([0.0, 0.0], [1.0, 1.0], [3, 3])
    value = np.arange(9, dtype=np.float32)
    value[4] = np.inf
    frac = np.array([[0.5, 0.5], [0.0, 0.5], [0.5, 0.0], [0.0, 0.0], [1e-3, 1e-3], [1.0, 1.0]], np.float32)
    low = np.zeros((len(frac), 2), np.int32)
    got = run_blend(device, grid, value, np.zeros(len(frac), np.int64), low, low + 1, frac)
    w = 1e-3
    tiny = (1.0 * (1 - w) * w + 3.0 * w * (1 - w)) / (1.0 - w * w)
    np.testing.assert_allclose(got, [4.0 / 3.0, 0.5, 1.5, 0.0, tiny, np.inf], rtol=1e-6, atol=0)


# -- layer ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("n", LOCATE_DIMS)
def test_layer_blends_the_other_axes_on_one_layer(device, n):
    """layer(value, base + j · stride_a, …) is the blend with axis a pinned at node j, for every a."""
    rng = np.random.default_rng(40 + n)
    kernel = uk.interpolation_kernels()[n].layer
    count = 400
    for grid in grids(n):
        size = grid.size
        inf_share = [0.0, 0.5 / 2**n, 2.0 / 2**n, 1.0]
        value = rng.standard_normal((len(inf_share), size))
        for s, share in enumerate(inf_share):
            value[s, rng.random(size) < share] = np.inf
        value = value.reshape(-1).astype(np.float32)
        low, high, frac = cell_samples(grid, count, rng)
        axis = np.arange(count) % n
        rows = np.arange(count)
        layer = np.where(rng.random(count) < 0.5, low[rows, axis], high[rows, axis])
        base = rng.integers(0, len(inf_share), count) * size + layer * np.asarray(grid.strides)[axis]
        (got,) = uk.launch(kernel, device, [uk.grid_args(grid), (value, wp.float32), (axis.astype(np.int32), wp.int32),
                                            (base.astype(np.int32), wp.int32), (low, index_type(n)),
                                            (high, index_type(n)), (frac, state_type(n))],
                           [(wp.float32, count)])
        # the layer's node is in `base`: axis a pinned at offset 0 with weight 0 on its high side
        pinned_low, pinned_high, pinned_frac = low.copy(), high.copy(), frac.copy()
        pinned_low[rows, axis] = 0
        pinned_high[rows, axis] = 0
        pinned_frac[rows, axis] = 0.0
        want, _ = blend_reference(value, grid.strides, base, pinned_low, pinned_high, pinned_frac)
        assert not np.isnan(got).any()
        np.testing.assert_array_equal(np.isposinf(got), np.isinf(want))
        finite = np.isfinite(want)
        np.testing.assert_allclose(got[finite], want[finite], rtol=TOL, atol=TOL)
        assert np.isinf(want).any() and finite.sum() > count // 4


# -- locate and blend together: V(y) ------------------------------------------------------------


@pytest.mark.parametrize("n", LOCATE_DIMS)
def test_locate_then_blend_interpolates_at_off_grid_states(device, n):
    """V(y) as the sweep reads it: random y (wrapped on periodic axes, up to just below upper),
    nodes (exact), and states outside a bounded axis (+inf)."""
    rng = np.random.default_rng(50 + n)
    kernel = uk.interpolation_kernels()[n].interpolate
    for grid in grids(n):
        lower, upper = np.asarray(grid.lower), np.asarray(grid.upper)
        span = upper - lower
        value = rng.standard_normal(grid.size).astype(np.float32)
        inside = lower + rng.uniform(0.0, 1.0, (200, n)) * span
        inside[:10] = np.where(grid.periodic, upper - 1e-6 * span, upper)  # the top end of every axis
        nodes = grid.nodes()[rng.integers(0, grid.size, 40)]
        outside = lower + rng.uniform(0.0, 1.0, (40, n)) * span
        bounded_axes = [k for k in range(n) if not grid.periodic[k]]
        for i, row in enumerate(outside):
            k = bounded_axes[i % len(bounded_axes)] if bounded_axes else None
            if k is not None:
                row[k] = lower[k] - 0.01 * span[k] if i % 2 else upper[k] + 0.01 * span[k]
        y = np.concatenate([inside, nodes, outside]).astype(np.float32)
        (got,) = uk.launch(kernel, device, [uk.grid_args(grid), (value, wp.float32), (y, state_type(n))],
                           [(wp.float32, len(y))])
        cells = [locate_reference((y[:, k].astype(np.float64) - lower[k]) / grid.spacing[k], grid.points[k],
                                  grid.periodic[k]) for k in range(n)]
        in_bounds = np.all([c[0] for c in cells], axis=0)
        low, high, frac = (np.stack([c[j] for c in cells], axis=1) for j in (1, 2, 3))
        want, _ = blend_reference(value, grid.strides, np.zeros(len(y), np.int64), low.astype(np.int64),
                                  high.astype(np.int64), frac)
        want[~in_bounds] = np.inf
        np.testing.assert_array_equal(np.isposinf(got), np.isinf(want))
        np.testing.assert_allclose(got[in_bounds], want[in_bounds], rtol=TOL, atol=TOL)
        at_nodes = slice(len(inside), len(inside) + len(nodes))
        np.testing.assert_array_equal(got[at_nodes], want[at_nodes])
        assert in_bounds.sum() >= len(inside) + len(nodes) and (not bounded_axes or (~in_bounds).sum() == len(outside))


# -- between_layers -------------------------------------------------------------------------------


def run_between(device, z_low, z_high, f):
    (out,) = uk.launch(uk.interpolation_kernels()["between_layers"], device,
                       [(np.asarray(z_low, np.float32), wp.float32), (np.asarray(z_high, np.float32), wp.float32),
                        (np.asarray(f, np.float32), wp.float32)], [(wp.float32, len(f))])
    return out


def test_between_layers_is_exact_at_the_ends_and_a_lerp_between(device):
    inf = np.inf
    cases = [  # z_low, z_high, f, expected
        (1.5, inf, 0.0, 1.5),  # weight 0 on an infinite layer: not read
        (1.5, inf, -0.25, 1.5),
        (inf, -2.5, 1.0, -2.5),
        (inf, -2.5, 1.25, -2.5),
        (1.5, inf, 0.3, inf),
        (1.5, 1.5, 0.7, 1.5),
    ]
    rng = np.random.default_rng(60)
    z_low, z_high = rng.uniform(-4, 4, 200), rng.uniform(-4, 4, 200)
    f = rng.uniform(0, 1, 200).astype(np.float32).astype(np.float64)
    z_low = np.concatenate([[c[0] for c in cases], z_low]).astype(np.float32)
    z_high = np.concatenate([[c[1] for c in cases], z_high]).astype(np.float32)
    f = np.concatenate([[c[2] for c in cases], f]).astype(np.float32)
    got = run_between(device, z_low, z_high, f)
    np.testing.assert_array_equal(got[:len(cases)], [c[3] for c in cases])
    lo, hi, w = (a[len(cases):].astype(np.float64) for a in (z_low, z_high, f))
    np.testing.assert_allclose(got[len(cases):], lo + w * (hi - lo), rtol=0, atol=4e-6)


def test_between_layers_is_monotone_in_f(device):
    """The input runs rely on it: over f from 0 to 1 (closest float32 steps to both ends
    included) the value moves from z_low to z_high without stepping back."""
    rng = np.random.default_rng(61)
    pairs = 64
    z_low = (rng.uniform(-1, 1, pairs) * 10.0 ** rng.uniform(-6, 3, pairs)).astype(np.float32)
    z_high = (rng.uniform(-1, 1, pairs) * 10.0 ** rng.uniform(-6, 3, pairs)).astype(np.float32)
    ulp = 2.0**-24
    f = np.unique(np.concatenate([[0.0, 1.0], np.arange(1, 9) * ulp, 1.0 - np.arange(1, 9) * ulp,
                                  rng.uniform(0, 1, 100)]).astype(np.float32))
    got = run_between(device, np.repeat(z_low, len(f)), np.repeat(z_high, len(f)), np.tile(f, pairs))
    got = got.reshape(pairs, len(f)).astype(np.float64)
    np.testing.assert_array_equal(got[:, 0], z_low)
    np.testing.assert_array_equal(got[:, -1], z_high)
    step = np.diff(got, axis=1) * np.sign(z_high - z_low)[:, None].astype(np.float64)
    assert np.all(step >= 0.0)


# -- combine_layers -------------------------------------------------------------------------------


def run_combine(device, low, high, f):
    (out,) = uk.launch(uk.interpolation_kernels()["combine_layers"], device,
                       [(np.asarray(low, np.float32), wp.vec2), (np.asarray(high, np.float32), wp.vec2),
                        (np.asarray(f, np.float32), wp.float32)], [(wp.float32, len(f))])
    return out


def test_combine_layers_is_the_renormalised_blend_of_two_layers(device):
    """Each layer as (Σ w·v, Σ w) over its corners that hold a value: the mix is Σ over both
    layers / Σ of their weights, between_layers itself where neither left a corner out, +inf
    where no weighted layer holds a value."""
    inf = np.inf
    cases = [  # low, high, f, expected
        ((1.5, 1.0), (0.0, 0.0), 0.0, 1.5),  # the high layer holds no value and has no weight
        ((1.5, 1.0), (0.0, 0.0), 0.4, 1.5),  # ... or has weight: left out
        ((0.0, 0.0), (0.0, 0.0), 0.4, inf),
        ((0.0, 0.0), (1.0, 0.5), 0.0, inf),  # f = 0: only the low layer is read, and holds nothing
        ((0.0, 0.0), (1.0, 0.5), 0.5, 2.0),
        ((0.5, 0.5), (3.0, 1.0), 0.5, 3.5 / 1.5),
        ((2.0, 1.0), (4.0, 1.0), 0.25, 2.5),
    ]
    rng = np.random.default_rng(62)
    count = 300
    weights = np.where(rng.random((count, 2)) < 0.3, 1.0, rng.uniform(0.05, 1.0, (count, 2)))
    values = rng.uniform(-4, 4, (count, 2))
    f = rng.uniform(0, 1, count).astype(np.float32).astype(np.float64)
    low = np.concatenate([[c[0] for c in cases], np.stack([values[:, 0] * weights[:, 0], weights[:, 0]], 1)])
    high = np.concatenate([[c[1] for c in cases], np.stack([values[:, 1] * weights[:, 1], weights[:, 1]], 1)])
    low, high = low.astype(np.float32), high.astype(np.float32)
    fs = np.concatenate([[c[2] for c in cases], f]).astype(np.float32)
    got = run_combine(device, low, high, fs)
    np.testing.assert_allclose(got[:len(cases)], [c[3] for c in cases], rtol=1e-6, atol=0)
    lo, hi, w = low[len(cases):].astype(np.float64), high[len(cases):].astype(np.float64), f
    want = ((1 - w) * lo[:, 0] + w * hi[:, 0]) / ((1 - w) * lo[:, 1] + w * hi[:, 1])
    np.testing.assert_allclose(got[len(cases):], want, rtol=1e-5, atol=1e-5)
    plain = (lo[:, 1] == 1.0) & (hi[:, 1] == 1.0)
    assert plain.sum() >= 10 and (~plain).sum() >= 100
    np.testing.assert_array_equal(got[len(cases):][plain], run_between(device, lo[plain, 0], hi[plain, 0], w[plain]))


def test_combine_layers_is_monotone_in_f(device):
    """The input runs rely on it with renormalised layers too: from low's value to high's without
    stepping back by a single rounding (closest float32 steps to both ends included)."""
    rng = np.random.default_rng(63)
    pairs = 64
    z = rng.uniform(-1, 1, (pairs, 2)) * 10.0 ** rng.uniform(-3, 3, (pairs, 1))
    weights = rng.uniform(0.01, 1.0, (pairs, 2))
    low = np.stack([z[:, 0] * weights[:, 0], weights[:, 0]], 1).astype(np.float32)
    high = np.stack([z[:, 1] * weights[:, 1], weights[:, 1]], 1).astype(np.float32)
    ulp = 2.0**-24
    f = np.unique(np.concatenate([[0.0, 1.0], np.arange(1, 9) * ulp, 1.0 - np.arange(1, 9) * ulp,
                                  rng.uniform(0, 1, 100)]).astype(np.float32))
    got = run_combine(device, np.repeat(low, len(f), 0), np.repeat(high, len(f), 0), np.tile(f, pairs))
    got = got.reshape(pairs, len(f)).astype(np.float64)
    direction = np.sign(high[:, 0] / high[:, 1] - low[:, 0] / low[:, 1]).astype(np.float64)
    step = np.diff(got, axis=1) * direction[:, None]
    assert np.all(step >= 0.0)
    np.testing.assert_allclose(got[:, 0], low[:, 0] / low[:, 1], rtol=1e-6)
    np.testing.assert_allclose(got[:, -1], high[:, 0] / high[:, 1], rtol=1e-6)
