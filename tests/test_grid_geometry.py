"""kernels/geometry.py, the grid functions: `node_index` (flat row-major index → per-axis
indices), `node_state` (→ coordinates) and `wrap` (periodic axes into [lower, upper), clamped
axes into [lower, upper], others untouched), run by small kernels (tests/_unit_kernels.py)
against NumPy (np.unravel_index, lower + j · spacing, np.mod, np.clip). The region shapes are
not tested here."""

import math

import numpy as np
import pytest
import warp as wp

from gbe_warp.grid import Grid
from gbe_warp.kernels.types import index_type, state_type

import _unit_kernels as uk


def grids(n: int) -> list[Grid]:
    """Small n-D grids with periodic, clamped and plain axes (each axis periodic in one)."""
    lower = [-1.0, 0.0, 3.0, -2.5, 0.5, -math.pi][:n]
    upper = [1.0, 2 * math.pi, 4.5, 0.5, 1.7, math.pi][:n]
    return [
        Grid(lower, upper, [5, 4, 6, 3, 3, 4][:n], [k % 2 == 1 for k in range(n)], [k % 4 == 0 for k in range(n)]),
        Grid(lower, upper, [3, 7, 4, 5, 4, 3][:n], [k % 2 == 0 for k in range(n)], [k % 4 == 1 for k in range(n)]),
    ]


def spacing(grid: Grid) -> np.ndarray:
    """(upper − lower) / points on a periodic axis (upper excluded), / (points − 1) otherwise."""
    span = np.asarray(grid.upper) - np.asarray(grid.lower)
    points = np.asarray(grid.points, np.float64)
    return span / np.where(grid.periodic, points, points - 1)


def run_nodes(device, grid: Grid, index: np.ndarray):
    n = grid.ndim
    return uk.launch(uk.geometry_kernels()[n].node, device, [uk.grid_args(grid), (index.astype(np.int32), wp.int32)],
                     [(index_type(n), len(index)), (state_type(n), len(index))])


@pytest.mark.parametrize("n", uk.DIMS)
def test_node_index_and_state_of_every_node(device, n):
    for grid in grids(n):
        index = np.arange(grid.size)
        got_index, got_state = run_nodes(device, grid, index)
        want_index = np.stack(np.unravel_index(index, grid.points), axis=1)
        np.testing.assert_array_equal(got_index, want_index)
        want_state = np.asarray(grid.lower) + want_index * spacing(grid)
        scale = np.max(np.abs([grid.lower, grid.upper]))
        np.testing.assert_allclose(got_state, want_state, rtol=0, atol=1e-6 * scale)
        np.testing.assert_array_equal(got_state[0], np.float32(grid.lower))
        # the last node: one spacing short of upper on a periodic axis, on upper otherwise
        top = np.where(grid.periodic, np.asarray(grid.upper) - spacing(grid), grid.upper)
        np.testing.assert_allclose(got_state[-1], top, rtol=0, atol=1e-6 * scale)


@pytest.mark.parametrize("points", [(46340, 46340), (215, 215, 215, 215), (31, 37, 41, 43, 29, 33)])
def test_node_index_near_the_int32_limit(device, points):
    """Grids of 1.9e9 to 2.1e9 nodes (int32 flat indices): indices near the top decode right."""
    n = len(points)
    grid = Grid([0.0] * n, [1.0] * n, points)
    size = grid.size
    assert size < 2**31
    rng = np.random.default_rng(n)
    index = np.unique(np.concatenate([[0, 1, size // 2, size - points[-1], size - 2, size - 1],
                                      rng.integers(0, size, 64)]))
    got_index, got_state = run_nodes(device, grid, index)
    want_index = np.stack(np.unravel_index(index, points), axis=1)
    np.testing.assert_array_equal(got_index, want_index)
    np.testing.assert_allclose(got_state, want_index * spacing(grid), rtol=0, atol=1e-6)


def adversarial_coordinates(lower: float, upper: float) -> np.ndarray:
    """float32 values next to the ends and whole periods away from them; the first is one ulp
    below lower (see the xfail below)."""
    f32 = np.float32
    lo, hi = f32(lower), f32(upper)
    period = upper - lower
    values = [np.nextafter(lo, f32(-np.inf)), lo, hi, np.nextafter(lo, f32(np.inf)), np.nextafter(hi, f32(-np.inf)),
              np.nextafter(hi, f32(np.inf)), lower - 1e-30, lower - 1e-6 * period, upper + 1e-6 * period,
              lower + 3 * period, upper - 2 * period, lower - 2.5 * period, upper + 0.5 * period]
    return np.asarray(values, np.float32)


def random_coordinates(grid: Grid, rng, count: int = 300) -> np.ndarray:
    lower, upper = np.asarray(grid.lower), np.asarray(grid.upper)
    return (lower + rng.uniform(-2.5, 3.5, (count, grid.ndim)) * (upper - lower)).astype(np.float32)


def edge_coordinates(grid: Grid) -> np.ndarray:
    return np.stack([adversarial_coordinates(grid.lower[k], grid.upper[k]) for k in range(grid.ndim)], axis=1)


def run_wrap(device, grid: Grid, y: np.ndarray) -> np.ndarray:
    n = grid.ndim
    (got,) = uk.launch(uk.geometry_kernels()[n].wrap, device, [uk.grid_args(grid), (y, state_type(n))],
                       [(state_type(n), len(y))])
    return got


def check_wrap(grid: Grid, y: np.ndarray, got: np.ndarray) -> None:
    """Periodic axes: congruent to y modulo the period (to float32 rounding); clamped: np.clip,
    exactly; other axes: y, exactly."""
    y64 = y.astype(np.float64)
    for k in range(grid.ndim):
        lo, hi = np.float32(grid.lower[k]), np.float32(grid.upper[k])
        if grid.periodic[k]:
            period = float(hi) - float(lo)
            want = float(lo) + np.mod(y64[:, k] - float(lo), period)
            gap = np.abs(got[:, k] - want)
            gap = np.minimum(gap, period - gap)  # upper and lower are the same point
            np.testing.assert_allclose(gap, 0.0, atol=2e-6 * max(abs(lo), abs(hi), period), err_msg=f"axis {k}")
        elif grid.clamped[k]:
            np.testing.assert_array_equal(got[:, k], np.clip(y[:, k], lo, hi), err_msg=f"axis {k}")
        else:
            np.testing.assert_array_equal(got[:, k], y[:, k], err_msg=f"axis {k}")


def outside_the_period(grid: Grid, got: np.ndarray) -> list:
    """(axis, value) of periodic coordinates not in [lower, upper)."""
    return [(k, float(v)) for k in range(grid.ndim) if grid.periodic[k]
            for v in got[:, k] if not np.float32(grid.lower[k]) <= v < np.float32(grid.upper[k])]


@pytest.mark.parametrize("n", uk.DIMS)
def test_wrap_matches_numpy(device, n):
    rng = np.random.default_rng(70 + n)
    for grid in grids(n):
        y = np.concatenate([edge_coordinates(grid), random_coordinates(grid, rng)])
        got = run_wrap(device, grid, y)
        check_wrap(grid, y, got)
        assert not outside_the_period(grid, got[1:])  # all but one ulp below lower: the xfail below


WRAP_DEFECT = ("defect: float32 wrap can land on upper (lower 3, upper 4.5: y = 3 - 1 ulp gives 4.5) or below "
               "lower (lower 0: y = -1e-45 stays -1e-45)")


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=WRAP_DEFECT)
def test_wrap_stays_in_lower_upper_at_float32_edges(device):
    """The wrap's contract is [lower, upper) on periodic axes, also next to the ends. (locate
    accepts upper and a hair below lower on a periodic axis, so V(y) is right regardless.)"""
    grid = Grid([0.0, 3.0, -math.pi], [2 * math.pi, 4.5, math.pi], [4, 6, 5], [True, True, True])
    y = edge_coordinates(grid)[:1]  # one ulp below lower
    got = run_wrap(device, grid, y)
    check_wrap(grid, y, got)
    assert not outside_the_period(grid, got)


@pytest.mark.parametrize("points,periodic", [((40000, 300, 300), False), ((40000, 300, 300), True),
                                             ((3000, 100, 100, 100), True)])
def test_a_window_of_a_grid_beyond_int32_indices(device, points, periodic):
    """A slab's window in a grid of 3.6e9 or 3e9 nodes (more than int32 flat indices): its
    local nodes decode to the right grid layers, near the axis's end and wrapped round a
    periodic axis 0; the nearest node of a state maps to its place in the window."""
    n = len(points)
    grid = Grid([0.0] * n, [1.0] * n, points, [periodic] + [False] * (n - 1))
    assert grid.size > 2**31
    layer_nodes = grid.size // points[0]
    for start, layers in ([points[0] - 5, 5], [points[0] - 2, 5] if periodic else [0, 4]):
        args = uk.grid_args(grid, start, layers * layer_nodes)
        rng = np.random.default_rng(start)
        local = np.unique(np.concatenate([[0, layer_nodes - 1, layer_nodes, layers * layer_nodes - 1],
                                          rng.integers(0, layers * layer_nodes, 64)]))
        got_index, got_state = uk.launch(uk.geometry_kernels()[n].node, device,
                                         [args, (local.astype(np.int32), wp.int32)],
                                         [(index_type(n), len(local)), (state_type(n), len(local))])
        want = np.stack(np.unravel_index(local, (layers, *points[1:])), axis=1)
        want[:, 0] = (want[:, 0] + start) % points[0]
        np.testing.assert_array_equal(got_index, want)
        np.testing.assert_allclose(got_state, want * spacing(grid), rtol=0, atol=1e-6)
        # states at those nodes, nudged by under half a cell: the same nodes, at the same local places
        x = (want + rng.uniform(-0.45, 0.45, want.shape)) * spacing(grid)
        x = np.where(want == 0, np.abs(x), x).astype(np.float32)
        near, place = uk.launch(uk.geometry_kernels()[n].nearest, device, [args, (x, state_type(n))],
                                [(index_type(n), len(x)), (wp.int32, len(x))])
        np.testing.assert_array_equal(near, want)
        np.testing.assert_array_equal(place, local)
