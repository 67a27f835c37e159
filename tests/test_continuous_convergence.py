"""Continuous-time models converge to their closed forms as dt and the grid spacing h shrink
(issue 14, item 1; the measured errors and orders are in docs/semantics.md "Continuous time"):

- ẋ = u, |u| = 1 (K directions), minimum time to a disc of radius 0.5: T*(x) = max(|x| − 0.5, 0);
  dt = h, K doubling with each halving of h;
- the double integrator q̈ = u, u ∈ {−1, 0, 1}, minimum time to (nearly) rest at the origin, the
  bang-bang closed form T*(q, v) = v + 2 sqrt(q + v²/2) right of the switching curve q = −v|v|/2
  and −v + 2 sqrt(−q + v²/2) left of it; dt = sqrt(h)/2 (a semi-Lagrangian scheme needs h/dt → 0),
  the target a box of half-width dt.

Both are solved to convergence (steps × dt is the time) and compared where T* <= 1."""

import numpy as np
from _continuous_fields import planar_velocity

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj


def _single_integrator_errors(h: float, directions: int) -> tuple[float, float]:
    n = int(round(4 / h)) + 1
    grid = gbe.Grid([-2, -2], [2, 2], [n, n])
    angles = np.linspace(0, 2 * np.pi, directions, endpoint=False)
    problem = gbe.Problem(grid=grid, inputs=np.column_stack([np.cos(angles), np.sin(angles)]),
                          dynamics=dyn.continuous(planar_velocity, 2, 2, h, method="euler", time_invariant=True),
                          objective=obj.min_time(), horizon=1, target=gbe.Region(spheres=(gbe.Sphere([0, 0], 0.5),)),
                          convergence=gbe.Convergence(max_steps=2000))
    time_to_go = gbe.solve(problem, device="cpu").value(0).reshape(-1) * h
    radius = np.linalg.norm(grid.nodes(), axis=1)
    exact = np.maximum(radius - 0.5, 0.0)
    near = exact <= 1.0
    assert np.isfinite(time_to_go[near]).all()
    err = np.abs(time_to_go - exact)[near]
    return float(err.max()), float(err.mean())


def _bang_bang_errors(h: float) -> tuple[float, float]:
    dt = np.sqrt(h) / 2
    n = int(round(2 / h)) + 1
    grid = gbe.Grid([-1, -1], [1, 1], [n, n])
    problem = gbe.Problem(grid=grid, inputs=[[-1.0], [0.0], [1.0]], dynamics=dyn.double_integrator(1, dt=dt),
                          objective=obj.min_time(), horizon=1,
                          target=gbe.Region(boxes=(gbe.Box([-dt, -dt], [dt, dt]),)),
                          convergence=gbe.Convergence(max_steps=5000))
    time_to_go = gbe.solve(problem, device="cpu").value(0).reshape(-1) * dt
    q, v = grid.nodes().T
    right = q + v * np.abs(v) / 2 > 0
    exact = np.where(right, v + 2 * np.sqrt(np.maximum(q + v * v / 2, 0)), -v + 2 * np.sqrt(np.maximum(-q + v * v / 2, 0)))
    near = exact <= 1.0
    assert np.isfinite(time_to_go[near]).all()
    err = np.abs(time_to_go - exact)[near]
    return float(err.max()), float(err.mean())


def test_minimum_time_of_the_single_integrator_converges_at_first_order():
    errors = [_single_integrator_errors(h, k) for h, k in ((0.2, 8), (0.1, 16), (0.05, 32))]
    worst = [e[0] for e in errors]  # measured: 0.134, 0.100, 0.050
    assert worst[2] < 0.06 and worst[0] / worst[1] > 1.25 and worst[1] / worst[2] > 1.7
    mean = [e[1] for e in errors]  # 0.091, 0.061, 0.025
    assert mean[0] > mean[1] > mean[2]


def test_the_double_integrators_minimum_time_converges_to_bang_bang():
    errors = [_bang_bang_errors(h) for h in (0.04, 0.01, 0.0025)]
    mean = [e[1] for e in errors]  # measured: 0.176, 0.109, 0.062: first order in dt
    assert mean[2] < 0.07 and mean[0] / mean[1] > 1.4 and mean[1] / mean[2] > 1.5
    worst = [e[0] for e in errors]  # 0.657, 0.503, 0.343 (near the target and the switching curve)
    assert worst[0] > worst[1] > worst[2]
