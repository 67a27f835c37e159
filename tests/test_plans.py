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


def _static_hoist():
    """A static disc on the input-free axis of a block-separable f: the block passes with the
    hoisted test made once per solve (the node flags)."""
    A, B = np.diag([0.9, 1.0]), np.array([[0.0], [0.3]])
    problem = gbe.Problem(grid=gbe.Grid([-1, -1], [1, 1], [9, 11], periodic=[False, True]),
                          inputs=gbe.input_grid([-1], [1], [7]), dynamics=dyn.linear(A, B),
                          objective=obj.additive(step_cost=0.2, state_weight=[0.5, 1.0]), horizon=4,
                          obstacles=gbe.Region(spheres=(gbe.Sphere([0.3], 0.12),)))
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
            "double_integrator": _double_integrator, "static_hoist": _static_hoist}
#: Problems whose plans run only where their interpolation is one of these.
ONLY = {"double_integrator": {Interpolation.PASSES}, "static_hoist": {Interpolation.PASSES}}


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
    # The hoisted test made each step and once per solve (the node flags), in the fused step and the passes.
    assert {(p.node_flags, p.interpolation is Interpolation.PASSES) for p in plans if p.obstacles is ObstacleTest.HOIST} \
        == {(False, False), (False, True), (True, False), (True, True)}
    assert not any(p.node_flags for p in plans if p.obstacles is not ObstacleTest.HOIST)
    assert len(plans) == len({p.kernel_key for p in plans}) > 60
    for name in PROBLEMS:  # each is a plan `solve(plan=...)` takes as it is (a split one with its block size)
        problem = PROBLEMS[name]()[0]
        for plan in gbe.all_plans(problem):
            assert gbe.plan.check_plan(problem, plan) == plan


@pytest.mark.parametrize("name, plan", _cases())
def test_plan_matches_the_float64_reference(name, plan, device):
    problem, ref, ref_policy, gaps = _reference(name)
    solution = gbe.solve(problem, device=device, keep="values", plan=gbe.plan_step(
        problem, device, obstacles=plan.obstacles, interpolation=plan.interpolation, tables=bool(plan.table_axes),
        input_blocks=2 if plan.split else 1, node_flags=plan.node_flags,
        **({"pass_packed": plan.pass_packed} if plan.pass_blocks else {})))
    assert solution.plan.kernel_key == plan.kernel_key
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


def test_the_node_flags_hold_the_hoisted_tests(device):
    """Bit 0 of a node's flags: the node inside an obstacle (the region mask); bit 1: its next
    (x1, x2), which every input shares, inside one (float64 discs, away from their rims)."""
    import warp as wp

    from gbe_warp.args import DeviceArgs, axis_tables_args
    from gbe_warp.kernels.tables import build_node_flags_kernel

    problem, _ = _dubins()
    problem = problem.replace(grid=gbe.Grid([-1, -1, 0], [1, 1, 2 * np.pi], [23, 19, 17], periodic=[False, False, True]))
    plan = gbe.plan_step(problem, device)
    assert plan.node_flags and "hoisted once per solve" in plan.describe() and plan.as_dict()["node_flags"] is True
    args = DeviceArgs(problem, device, plan)
    tables = axis_tables_args(problem, plan, device, node_flags=True)
    kernel = build_node_flags_kernel(3, 1, problem.dynamics.func)
    wp.launch(kernel, dim=problem.grid.size, inputs=[args.inputs, args.scene, tables, 0], device=device)
    flags = tables.blocked.numpy().astype(np.int64)
    inside = gbe.region_mask(problem, "obstacles", 0, device="cpu").reshape(-1)
    assert np.array_equal(flags & 1, inside) and 0 < inside.sum() < inside.size
    x = np.stack(np.meshgrid(*[np.linspace(lo, hi, n, endpoint=not p) for lo, hi, n, p in zip(
        problem.grid.lower, problem.grid.upper, problem.grid.points, problem.grid.periodic)], indexing="ij"), -1)
    x = x.reshape(-1, 3)
    y = np.clip(x[:, :2] + 0.3 * np.stack([np.cos(x[:, 2]), np.sin(x[:, 2])], -1), -1.0, 1.0)
    spheres = problem.obstacles.spheres
    margin = np.min([np.linalg.norm(y - np.asarray(s.center), axis=1) - s.radius for s in spheres], axis=0)
    clear = np.abs(margin) > 1e-4
    assert np.array_equal((flags >> 1 & 1)[clear], (margin < 0)[clear])
    assert 0 < (margin < 0).sum() and clear.mean() > 0.95 and flags.max() <= 3


@pytest.mark.parametrize("blocks", [1, 2])
def test_the_node_flags_give_the_steps_own_tests_bit_for_bit(blocks, device):
    problem, _ = _dubins()
    flagged = gbe.solve(problem, device=device, keep="policy", plan=gbe.plan_step(problem, device, input_blocks=blocks))
    tested = gbe.solve(problem, device=device, keep="policy",
                       plan=gbe.plan_step(problem, device, input_blocks=blocks, node_flags=False))
    assert flagged.plan.node_flags and not tested.plan.node_flags and flagged.plan.split == (blocks > 1)
    assert np.array_equal(flagged.value(0), tested.value(0))
    for t in range(problem.horizon):
        assert np.array_equal(flagged.policy(t), tested.policy(t)), t
    no_input = flagged.plan.policy.no_input  # nodes the obstacles block and nodes they leave
    assert (flagged.policy(0) == no_input).any() and (flagged.policy(0) != no_input).any()


def test_the_node_flags_are_refused_where_the_tests_change_with_t():
    moving, _ = _many_inputs()
    assert not gbe.plan_step(moving, "cpu").node_flags
    for asked, words in ((True, "static obstacles"), ("yes", "True or False")):
        with pytest.raises(gbe.ProblemError) as error:
            gbe.plan_step(moving, "cpu", node_flags=asked)
        assert error.value.key == "plan.node_flags" and words in str(error.value)
    static, _ = _dubins()
    flagged = gbe.plan_step(static, "cpu")
    with pytest.raises(gbe.ProblemError) as error:  # a static problem's plan given for a moving one
        gbe.solve(static.replace(obstacles=gbe.Region(spheres=(gbe.Sphere([0.1, 0.2], 0.3, velocity=[0.01, 0.0]),))),
                  device="cpu", plan=flagged)
    assert error.value.key == "plan.node_flags"
    assert not flagged.for_rollout().node_flags
