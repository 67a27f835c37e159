"""Every reachable step plan (gbe_warp.all_plans) against the float64 reference.

Five small problems between them reach every plan `plan_step` can return: each obstacle test
(none, hoist, mask, cull, each), each interpolation (blend, layers, runs, stencil, block
passes), with and without axis tables, one block and split inputs, and both policy types
(uint16 from 255 inputs on). The fifth, a 4-D double integrator in three blocks, is there for
the block passes with blocks of two axes and without obstacles: only its block-pass plans run
(its blend and layer plans are the structures the others check, at another dimension).
Each plan's V(·, t) is checked at every t, and its policy against the reference's where the
minimiser is unique (a margin over the second-best input)."""

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj
from gbe_warp.plan import Interpolation, ObstacleTest, PolicyType

from _reference import dubins_model, integrator_model, linear_model, solve_reference
from test_solver import assert_values_close


def _dubins():
    """Static discs seen by the input-free axes only: hoist and mask; the heading tabulated: runs."""
    grid = gbe.Grid(lower=[-1, -1, 0], upper=[1, 1, 2 * np.pi], points=[8, 7, 9], periodic=[False, False, True])
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [11]), dynamics=dyn.dubins(0.3, 0.5),
                          objective=obj.min_time(), horizon=5,
                          obstacles=gbe.Region(spheres=(gbe.Sphere([0.1, 0.2], 0.3), gbe.Sphere([-0.5, -0.4], 0.25))),
                          target=gbe.Region(boxes=(gbe.Box([0.5, -1], [1, -0.5]),)))
    return problem, dubins_model(np.float32(0.3), np.float32(0.5))


def _point_mass():
    """Every axis moves (a product of per-axis inputs): mask, cull and each; layers over z; the
    stencil (its 3-cell windows fit except across the periodic axis's seam)."""
    grid = gbe.Grid(lower=[-1, -1, -1], upper=[1, 1, 1], points=[7, 6, 7], periodic=[False, True, False],
                    clamped=[True, False, False])
    obstacles = gbe.Region(spheres=(gbe.Sphere([0.2, 0.1, 0.0], 0.35),), boxes=(gbe.Box([-0.8, 0.3], [-0.3, 0.9]),))
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.3] * 3, [0.3] * 3, [3, 3, 3]),
                          dynamics=dyn.integrator(3), objective=obj.additive(step_cost=0.2, state_weight=[1.0, 0.5, 0.3],
                                                                            input_weight=0.4), horizon=4,
                          obstacles=obstacles, target=gbe.Region())
    return problem, integrator_model


def _many_inputs():
    """300 inputs (a uint16 policy), a moving obstacle on the input-free axis: hoist, cull, each."""
    A, B = np.diag([0.9, 1.0]), np.array([[0.0], [0.3]])
    problem = gbe.Problem(grid=gbe.Grid([-1, -1], [1, 1], [9, 11], periodic=[False, True]),
                          inputs=gbe.input_grid([-1], [1], [300]), dynamics=dyn.linear(A, B),
                          objective=obj.additive(step_cost=0.2, state_weight=[0.5, 1.0]), horizon=4,
                          obstacles=gbe.Region(spheres=(gbe.Sphere([0.3], 0.12, velocity=[0.05]),)))
    return problem, linear_model(np.float32(A), np.float32(B))


def _no_obstacles():
    """No obstacles at all: no obstacle test, and runs without one."""
    A, B = np.array([[1.02]]), np.array([[0.25]])
    problem = gbe.Problem(grid=gbe.Grid([-1], [1], [21]), inputs=gbe.input_grid([-1], [1], [9]),
                          dynamics=dyn.linear(A, B), horizon=5,
                          objective=obj.additive(step_cost=0.1, state_weight=1.0, terminal_weight=2.0, reference=0.2))
    return problem, linear_model(np.float32(A), np.float32(B))


def _double_integrator():
    """Blocks of one and two axes — (x0) drifting without an input, (p, v) driven by u0, (x2) by
    u1 on a periodic axis — a clamped axis, no obstacles, a 3 × 4 input grid: the block passes."""
    dt = 0.5
    A = np.array([[0.9, 0, 0, 0], [0, 1, 0, dt], [0, 0, 1, 0], [0, 0, 0, 1]])
    B = np.array([[0, 0], [0.5 * dt * dt, 0], [0, 0.3], [dt, 0]])
    grid = gbe.Grid([-1] * 4, [1] * 4, [5, 6, 7, 5], periodic=[False, False, True, False],
                    clamped=[False, True, False, False])
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-1, -1], [1, 1], [3, 4]), dynamics=dyn.linear(A, B),
                          objective=obj.additive(step_cost=0.2, state_weight=[1.0, 0.5, 0.3, 0.2], input_weight=0.1),
                          horizon=4, target=gbe.Region(boxes=(gbe.Box([0.4, -1, -1, -1], [1, 1, 1, 1]),)))
    return problem, linear_model(np.float32(A), np.float32(B))


PROBLEMS = {"dubins": _dubins, "point_mass": _point_mass, "many_inputs": _many_inputs, "no_obstacles": _no_obstacles,
            "double_integrator": _double_integrator}
#: Problems whose plans run only where their interpolation is one of these.
ONLY = {"double_integrator": {Interpolation.PASSES}}


def _plans(name):
    plans = gbe.all_plans(PROBLEMS[name]()[0])
    return [p for p in plans if p.interpolation in ONLY.get(name, set(Interpolation))]


def _cases():
    cases = []
    for name in PROBLEMS:
        for plan in _plans(name):
            cases.append(pytest.param(name, plan, id=f"{name}-{plan.describe().replace(', ', '-').replace(' ', '_')}"))
    return cases


_REFERENCES: dict = {}


def _reference(name):
    if name not in _REFERENCES:
        problem, model = PROBLEMS[name]()
        _REFERENCES[name] = (problem, *solve_reference(problem, model, gaps=True))
    return _REFERENCES[name]


def test_the_problems_reach_every_plan_kind():
    """The union of the problems' plans covers every strategy, both policy types and splits, and the
    block passes with every obstacle test (a new strategy that no problem reaches fails here, not
    silently)."""
    plans = [plan for name in PROBLEMS for plan in _plans(name)]
    assert {p.obstacles for p in plans} == set(ObstacleTest)
    assert {p.interpolation for p in plans} == set(Interpolation)
    assert {p.policy for p in plans} == set(PolicyType)
    assert {p.split for p in plans} == {False, True} and {bool(p.table_axes) for p in plans} == {False, True}
    assert {(p.obstacles, p.interpolation) for p in plans if p.interpolation is Interpolation.RUNS} == {
        (ObstacleTest.HOIST, Interpolation.RUNS), (ObstacleTest.NONE, Interpolation.RUNS)}
    passes = [p for p in plans if p.interpolation is Interpolation.PASSES]
    assert {p.obstacles for p in passes} == set(ObstacleTest)
    assert {len(b) for p in passes for b in p.pass_blocks} == {1, 2} and {p.policy for p in passes} == set(PolicyType)
    assert {p.split for p in passes} == {False, True} and all(p.pass_levels for p in passes if p.split)
    assert {(p.pass_packed, p.split) for p in passes} == {(False, False), (False, True), (True, False), (True, True)}
    assert len(plans) == len(set(plans)) > 60


@pytest.mark.parametrize("name, plan", _cases())
def test_plan_matches_the_float64_reference(name, plan, device):
    problem, ref, ref_policy, gaps = _reference(name)
    solution = gbe.solve(problem, device=device, keep="values", plan=gbe.plan_step(
        problem, device, obstacles=plan.obstacles, interpolation=plan.interpolation, tables=bool(plan.table_axes),
        input_blocks=2 if plan.split else 1, **({"pass_packed": plan.pass_packed} if plan.pass_blocks else {})))
    assert solution.plan.kernel_key == plan
    for t in range(problem.horizon + 1):
        assert_values_close(solution.value(t), ref[t])
    policy = gbe.solve(problem, device=device, keep="policy", plan=solution.plan)
    no_input = plan.policy.no_input
    compared = 0
    for t in range(problem.horizon):
        p = policy.policy(t).astype(np.int64)
        assert np.array_equal(p == no_input, ref_policy[t] < 0), t
        p[p == no_input] = -1
        unique = gaps[t] > 1e-4 * np.maximum(1.0, np.abs(np.where(np.isfinite(ref[t]), ref[t], 0.0)))
        assert np.array_equal(p[unique], ref_policy[t][unique]), t
        compared += int(unique.sum())
    assert compared > 0.05 * ref_policy.size  # the policy check compared something
