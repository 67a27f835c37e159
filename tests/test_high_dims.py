"""7-D and 8-D grids (and four input axes) through the same dimension-generic kernels, against the
float64 reference: every V(·, t), the policy where the minimiser is unique, and a rollout. The
2^n-corner loops stay loops at n ≥ 7 (kernels/options.py), so these compile in seconds."""

import numpy as np
import pytest
from _reference import linear_model, solve_reference
from test_solver import assert_values_close

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj


def _linear(n: int, m: int, seed: int):
    """A coupled linear map with m inputs each driving two axes, on a 3-point-per-axis grid (one
    axis 4 points, one periodic, the others clamped), an obstacle sphere and a box target."""
    rng = np.random.default_rng(seed)
    A = np.eye(n) + 0.1 * rng.uniform(-1, 1, (n, n))
    B = np.zeros((n, m))
    for j in range(m):
        B[(2 * j) % n, j] = 0.4
        B[(2 * j + 1) % n, j] = 0.2
    points = [3] * n
    points[0] = 4
    periodic = [False] * n
    periodic[-1] = True
    grid = gbe.Grid([-1.0] * n, [1.0] * n, points, periodic=periodic, clamped=[not p for p in periodic])
    return grid, A, B


CASES = {
    "7-D, 2 inputs, min_time": (7, 2, "min_time"),
    "7-D, 3 inputs, additive": (7, 3, "additive"),
    "8-D, 4 inputs, additive": (8, 4, "additive"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_high_dimensional_grids_match_the_float64_reference(device, name):
    n, m, kind = CASES[name]
    grid, A, B = _linear(n, m, seed=n)
    objective = obj.min_time() if kind == "min_time" else obj.additive(step_cost=0.1, state_weight=0.5, input_weight=0.2)
    target = gbe.Region(boxes=(gbe.Box([0.5] * 2, [1.5] * 2),)) if kind == "min_time" else gbe.Region()
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-1] * m, [1] * m, [3] * m), dynamics=dyn.linear(A, B),
                          objective=objective, horizon=3, target=target,
                          obstacles=gbe.Region(spheres=(gbe.Sphere([0.0, 0.5, -0.5], 0.45),)))
    assert problem.state_dim == n and problem.input_dim == m
    solution = gbe.solve(problem, device=device, keep="values")
    ref, policy, gap = solve_reference(problem, linear_model(np.float32(A), np.float32(B)), gaps=True)
    finite = np.isfinite(ref)
    assert finite.mean() > 0.3 and (ref[0][finite[0]] > 0).any()  # the problem is not trivial
    for t in range(problem.horizon + 1):
        assert_values_close(solution.value(t), ref[t], rtol=2e-5)
    compared = 0
    kept_policy = gbe.solve(problem, device=device, keep="policy")
    for t in range(problem.horizon):
        unique = gap[t] > 1e-3
        np.testing.assert_array_equal(kept_policy.policy(t)[unique], policy[t][unique])
        compared += unique.sum()
    assert compared > (300 if kind == "additive" else 10)  # min_time: most nodes tie at the cap
    start = grid.nodes()[np.flatnonzero(np.isfinite(ref[0]).ravel() & (policy[0].ravel() >= 0))[0]]
    (trajectory,) = solution.rollout([start])
    assert trajectory.states.shape[1] == n and len(trajectory.inputs) >= 1
