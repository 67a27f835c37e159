"""Continuous-time dynamics (gbe_warp.dynamics.continuous): the integrated maps against closed
forms, a solve with them against the exact discrete model, and the checks of structure hints."""

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj
from gbe_warp.kernels import continuous as fields

from _continuous_fields import drift_in_time
from _reference import linear_model, solve_reference
from test_solver import assert_values_close


def _arc(x, u, dt):
    """The unicycle's exact step at constant (v, ω)."""
    th, v, w = x[:, 2], u[:, 0], u[:, 1]
    return np.stack([x[:, 0] + v / w * (np.sin(th + w * dt) - np.sin(th)),
                     x[:, 1] - v / w * (np.cos(th + w * dt) - np.cos(th)), th + w * dt], 1)


def test_the_unicycle_follows_circular_arcs():
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, (200, 3)) * [1, 1, np.pi]
    u = np.column_stack([rng.uniform(0.2, 1.0, 200), rng.choice([-1, 1], 200) * rng.uniform(0.3, 2.0, 200)])
    dt = 0.4
    exact = _arc(x, u, dt)
    rk4 = dyn.evaluate(dyn.unicycle(dt=dt, substeps=2), x, u)
    assert np.abs(rk4 - exact).max() < 2e-5
    coarse = np.abs(dyn.evaluate(dyn.unicycle(dt=dt, method="euler"), x, u) - exact)[:, :2].max()
    fine = np.abs(dyn.evaluate(dyn.unicycle(dt=dt, method="euler", substeps=8), x, u) - exact)[:, :2].max()
    assert 5.0 < coarse / fine < 11.0  # Euler is first order: 8 substeps, about 8× smaller errors
    np.testing.assert_allclose(rk4[:, 2], exact[:, 2], atol=1e-6)  # the heading integrates exactly


@pytest.mark.parametrize("method", ["rk4", "midpoint"])
def test_the_double_integrator_is_exact(method):
    """ṗ = v, v̇ = u at constant u: p + v dt + u dt²/2, v + u dt, which both methods get exactly."""
    rng = np.random.default_rng(2)
    x, u = rng.uniform(-1, 1, (100, 6)), rng.uniform(-1, 1, (100, 3))
    dt = 0.3
    y = dyn.evaluate(dyn.double_integrator(3, dt=dt, method=method), x, u)
    np.testing.assert_allclose(y[:, :3], x[:, :3] + dt * x[:, 3:] + 0.5 * dt * dt * u, atol=2e-6)
    np.testing.assert_allclose(y[:, 3:], x[:, 3:] + dt * u, atol=2e-6)


def test_a_continuous_solve_is_the_exact_discrete_solve(device):
    """The 1-D double integrator's min_time over rk4 steps against the float64 reference of its
    exact discretisation (x' = A x + B u)."""
    dt = 0.25
    A, B = np.array([[1.0, dt], [0.0, 1.0]]), np.array([[0.5 * dt * dt], [dt]])
    grid = gbe.Grid([-1, -1], [1, 1], [21, 17], clamped=[False, True])
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [5]), dynamics=dyn.double_integrator(1, dt=dt),
                          objective=obj.min_time(), horizon=12, target=gbe.Region(boxes=(gbe.Box([-0.15, -0.2],
                                                                                                   [0.15, 0.2]),)),
                          obstacles=gbe.Region(spheres=(gbe.Sphere([0.5, 0.5], 0.2),)))
    solution = gbe.solve(problem, device=device, keep="values")
    ref, _ = solve_reference(problem, linear_model(A, B))
    reached = ref[0] < problem.horizon
    assert reached.mean() > 0.3
    for t in range(problem.horizon + 1):
        assert_values_close(solution.value(t), ref[t], rtol=1e-4, allowed_fraction=0.002)


def test_the_pendulum_leaves_upright_as_cosh():
    """Near θ = 0, undamped and unforced, θ(t) = θ0 cosh(√(g/l) t)."""
    theta0, dt, g = 1e-3, 0.05, 9.81
    y = dyn.evaluate(dyn.pendulum(dt=dt, gravity_over_length=g), [[theta0, 0.0]], [[0.0]])
    np.testing.assert_allclose(y[0, 0], theta0 * np.cosh(np.sqrt(g) * dt), rtol=1e-5)
    np.testing.assert_allclose(y[0, 1], theta0 * np.sqrt(g) * np.sinh(np.sqrt(g) * dt), rtol=1e-4)


def test_wrong_structure_hints_are_refused():
    for hint, key in ((dict(input_free_axes=(0,)), "dynamics.input_free_axes"),
                      (dict(separable_axes=(1,)), "dynamics.separable_axes")):
        with pytest.raises(gbe.ProblemError) as err:
            dyn.continuous(fields.unicycle, 3, 2, 0.1, **hint)
        assert err.value.key == key
    with pytest.raises(gbe.ProblemError, match="depends on t"):
        dyn.continuous(drift_in_time, 2, 1, 0.1, time_invariant=True)
    drift = dyn.continuous(drift_in_time, 2, 1, 0.1, method="euler")  # without the hint: fine
    np.testing.assert_allclose(dyn.evaluate(drift, [[0.0, 0.0]], [[1.0]], t=3), [[0.3 * 0.1, 0.1]], atol=1e-7)


@pytest.mark.parametrize("kwargs, key", [
    (dict(dt=0.0), "dynamics.dt"), (dict(dt=float("nan")), "dynamics.dt"), (dict(method="rk2"), "dynamics.method"),
    (dict(substeps=0), "dynamics.substeps"), (dict(substeps=2.5), "dynamics.substeps"),
    (dict(disturbance_dim=9), "dynamics.disturbance_dim"),
])
def test_bad_integration_settings_name_the_key(kwargs, key):
    settings = dict(dt=0.1) | kwargs
    with pytest.raises(gbe.ProblemError) as err:
        dyn.continuous(fields.unicycle, 3, 2, **settings)
    assert err.value.key == key and "\n" not in str(err.value)
    with pytest.raises(gbe.ProblemError) as err:
        dyn.continuous(lambda x: x, 3, 2, 0.1)
    assert err.value.key == "dynamics.field"
