"""A value below the horizon does not depend on it (issue 13; docs/semantics.md "Values and what
nodes report"): a Dubins car among discs, solved at two horizons, and its values near the discs
against exact step counts of the same map (every input sequence enumerated, no grid)."""

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj

from _reference import dubins_model

SPEED, WHEELBASE = 0.1, 1 / 6


def _problem(horizon: int) -> gbe.Problem:
    grid = gbe.Grid(lower=[-1, -1, 0], upper=[1, 1, 2 * np.pi], points=[31, 31, 24], periodic=[False, False, True],
                    clamped=[True, True, False])
    return gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [11]), dynamics=dyn.dubins(SPEED, WHEELBASE),
                       objective=obj.min_time(), horizon=horizon,
                       obstacles=gbe.Region(spheres=(gbe.Sphere([0.0, 0.0], 0.35), gbe.Sphere([0.45, -0.3], 0.2))),
                       target=gbe.Region(boxes=(gbe.Box([0.5, -1], [1, -0.5]),)))


@pytest.fixture(scope="module")
def values(device):
    return {T: gbe.solve(_problem(T), device=device, keep="final").value(0).astype(np.float64) for T in (12, 30)}


def test_values_below_the_horizon_are_the_same_for_two_horizons(values):
    """Measured: with obstacle nodes read as the cap (before issue 13) 54 of these nodes with V <= 4
    changed, by up to 3.9 steps, and 282 with V <= 6, by up to 7.0; now none, and 12 by at most
    0.015 (through free nodes that do not arrive by T = 12 and hold it: "not yet arrived")."""
    short, long = values[12], values[30]
    for k, atol in ((4, 0.0), (6, 0.02)):
        below = (short <= k) | (long <= k)
        assert below.sum() > 2000
        np.testing.assert_allclose(short[below], long[below], rtol=0, atol=atol)
    # and nothing is read from an obstacle node: the free nodes next to the discs reach in time too
    x = _problem(12).grid.nodes()
    clearance = np.min([np.linalg.norm(x[:, :2] - s.center, axis=1) - s.radius
                        for s in _problem(12).obstacles.spheres], axis=0).reshape(short.shape)
    near = (clearance > 0) & (clearance < 0.1)
    assert np.count_nonzero(near & (long <= 6)) > 200


def _exact_steps(problem, start, most: int):
    """Fewest steps into the target over every input sequence of at most `most` steps (None: more)."""
    model = dubins_model(np.float32(SPEED), np.float32(WHEELBASE))
    grid, inputs = problem.grid, problem.inputs.astype(np.float32).astype(np.float64)
    states = np.asarray(start, np.float64)[None]
    if problem.target.contains(states, 0)[0]:
        return 0
    for k in range(1, most + 1):
        y = model(np.repeat(states, len(inputs), 0), np.tile(inputs, (len(states), 1)), k - 1)
        y[:, :2] = np.clip(y[:, :2], -1.0, 1.0)
        y = grid.wrap(y)
        y = y[~problem.obstacles.contains(y, k)]
        if problem.target.contains(y, k).any():
            return k
        states = np.unique(np.round(y, 9), axis=0)
    return None


def test_values_next_to_the_discs_are_within_a_step_and_a_half_of_exact_counts(values):
    """Free nodes within 0.08 of a disc whose exact count is at most 4: the grid's value is the
    interpolation's approximation of it, never one blended with the horizon."""
    problem = _problem(30)
    x = problem.grid.nodes()
    clearance = np.min([np.linalg.norm(x[:, :2] - s.center, axis=1) - s.radius for s in problem.obstacles.spheres],
                       axis=0)
    candidates = np.flatnonzero((clearance > 0) & (clearance < 0.08) & (values[30].reshape(-1) <= 5))
    picked = np.random.default_rng(3).choice(candidates, 60, replace=False)
    counted = [(i, _exact_steps(problem, x[i], 4)) for i in picked]
    counted = [(i, n) for i, n in counted if n is not None]
    assert len(counted) >= 20
    for T in (12, 30):
        error = np.array([values[T].reshape(-1)[i] - n for i, n in counted])
        assert np.abs(error).max() <= 1.5 and np.abs(error).mean() <= 0.5, (T, error)


@pytest.mark.parametrize("kind", ["additive", "max"])
def test_an_obstacle_node_does_not_poison_a_free_neighbour(device, kind):
    """1-D, one move of 0.3 cells to the right: from node 2, y = 2.3 is free (the obstacle is the
    interval (2.9, 3.1) around node 3) but its cell's upper corner is the obstacle node. Its
    value is read from node 2 alone — before, the +inf there made node 2 infeasible."""
    grid = gbe.Grid([0.0], [6.0], [7])
    objective = obj.additive(step_cost=1.0, state_weight=0.0) if kind == "additive" else obj.max_invariant()
    keep_in = gbe.Region(spheres=(gbe.Sphere([3.0], 10.0),)) if kind == "max" else gbe.Region()
    problem = gbe.Problem(grid=grid, inputs=[[0.3]], dynamics=dyn.integrator(1), objective=objective, horizon=3,
                          obstacles=gbe.Region(spheres=(gbe.Sphere([3.0], 0.1),)), keep_in=keep_in)
    v = gbe.solve(problem, device=device, keep="values")
    assert np.isinf(v.value(0)[3])  # the obstacle node reports +inf
    assert np.isfinite(v.value(0)[2])  # its free neighbour, read only from free nodes, does not
    if kind == "additive":
        np.testing.assert_allclose(v.value(0)[2], 3.0)  # three steps of cost 1, terminal 0
