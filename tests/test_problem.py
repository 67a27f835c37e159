"""Problem validation and the memory plan: clear errors before anything is allocated."""

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj
from gbe_warp.memory import plan_memory


def small(**changes):
    base = dict(grid=gbe.Grid([-1, -1, 0], [1, 1, 6.28], [8, 8, 8], periodic=[False, False, True]),
                inputs=gbe.input_grid([-1], [1], [5]), dynamics=dyn.dubins(), objective=obj.min_time(), horizon=5,
                target=gbe.Region(boxes=(gbe.Box([0.5, -1], [1, -0.5]),)))
    base.update(changes)
    return gbe.Problem(**base)


@pytest.mark.parametrize("changes, key", [
    (dict(grid=gbe.Grid([-1, -1], [1, 1], [8, 8])), "dynamics"),
    (dict(inputs=np.zeros((3, 2))), "inputs[0]"),
    (dict(inputs=[[0.0], [0.1, 0.2]]), "inputs[1]"),
    (dict(inputs=[[0.0], [0.1], [np.inf]]), "inputs[2]"),
    (dict(inputs=np.zeros((70000, 1))), "inputs"),
    (dict(inputs=np.zeros((0, 1))), "inputs"),
    (dict(horizon=0), "horizon"),
    (dict(horizon=2.5), "horizon"),
    (dict(horizon=float("inf")), "horizon"),
    (dict(horizon="five"), "horizon"),
    (dict(horizon=True), "horizon"),
    (dict(target=gbe.Region()), "target"),
    (dict(objective=obj.max_invariant()), "constraints.spheres"),
    (dict(obstacles=gbe.Region(spheres=(gbe.Sphere([0, 0, 0, 0], 0.1),))), "obstacles.spheres[0].center"),
    (dict(starts=[[0.0, 0.0]]), "rollouts[0].start"),
    (dict(starts=[[0.0, 0.0, 0.0], [0.0, "x", 0.0]]), "rollouts[1].start"),
    (dict(starts=[[0.0, np.nan, 0.0]]), "rollouts[0].start"),
    (dict(objective=obj.expectation([0.0, 1.0], [0.3, 0.3])), "objective.probabilities"),
    (dict(objective=obj.stopped_additive(stop_in_target=1.5)), "objective.stop_in_target"),
    (dict(objective=obj.stopped_additive(stop_elsewhere=np.nan)), "objective.stop_elsewhere"),
    (dict(objective=obj.stopped_additive(terminal_probability=[0.5])), "objective.terminal_probability"),
    (dict(objective=obj.expectation([0.0, 1.0], [0.5])), "objective.probabilities"),
    (dict(objective=obj.expectation([0.0, 1.0], [np.nan, 0.5])), "objective.probabilities"),
    (dict(objective=obj.expectation([])), "objective.disturbances"),
    (dict(objective=obj.expectation([np.inf])), "objective.disturbances"),
    (dict(objective=obj.additive(step_cost=np.inf)), "objective.step_cost"),
    (dict(objective=obj.additive(step_cost=[1.0, 2.0])), "objective.step_cost"),
    (dict(objective=obj.additive(state_weight=[1.0, 2.0])), "objective.state_weight"),
    (dict(objective=obj.additive(reference=[0.0, np.nan, 0.0])), "objective.reference"),
])
def test_invalid_problems_name_the_key(changes, key):
    with pytest.raises(gbe.ProblemError) as err:
        small(**changes)
    assert err.value.key == key


@pytest.mark.parametrize("kwargs, key", [
    (dict(lower=[0, 0], upper=[1, 0], points=[3, 3]), "states.upper"),
    (dict(lower=[0, 0], upper=[1, 1], points=[3, 1]), "states.points[1]"),
    (dict(lower=[0, 0], upper=[1, 1], points=[3, 4.5]), "states.points[1]"),
    (dict(lower=[0, 0], upper=[1, 1], points=[3]), "states.points"),
    (dict(lower=[0, 0], upper=[1, 1, 1], points=[3, 3]), "states.upper"),
    (dict(lower=[0, -np.inf], upper=[1, 1], points=[3, 3]), "states.lower[1]"),
    (dict(lower=[0, 0], upper=[np.nan, 1], points=[3, 3]), "states.upper[0]"),
    (dict(lower=[], upper=[], points=[]), "states.lower"),
    (dict(lower=[0] * 9, upper=[1] * 9, points=[2] * 9), "states.lower"),
    (dict(lower=[0, 0], upper=[1, 1], points=[3, 3], periodic=[True, False], clamped=[True, False]), "states.clamp"),
])
def test_invalid_grids(kwargs, key):
    with pytest.raises(gbe.ProblemError) as err:
        gbe.Grid(**kwargs)
    assert err.value.key == key


def test_grid_messages_name_the_axis():
    with pytest.raises(gbe.ProblemError, match="must be at least 2, got 1"):
        gbe.Grid([0, 0], [1, 1], [3, 1])
    with pytest.raises(gbe.ProblemError, match="has 9 axes; at most 8"):
        gbe.Grid([0] * 9, [1] * 9, [2] * 9)
    with pytest.raises(gbe.ProblemError, match="axis 1: lower 1 must be below upper 1"):
        gbe.Grid([0, 1], [1, 1], [3, 3])
    assert gbe.Grid([0], [1], [3.0]).points == (3,)


@pytest.mark.parametrize("lower, upper, points, key", [
    ([0, 0], [1, 1], [3, 2.5], "inputs.points[1]"),
    ([0, 0], [1, 1], [3, 0], "inputs.points[1]"),
    ([0, 0], [1, 0], [3, 3], "inputs.upper"),
    ([0, 1], [1, 0], [3, 1], "inputs.upper"),
    ([-np.inf], [1], [3], "inputs.lower[0]"),
    ([0], [np.nan], [3], "inputs.upper[0]"),
    ([0, 0], [1, 1], [300, 300], "inputs.points"),
    ([0, 0], [1], [3, 3], "inputs"),
    ([0, "a"], [1, 1], [3, 3], "inputs"),
])
def test_invalid_input_grids(lower, upper, points, key):
    with pytest.raises(gbe.ProblemError) as err:
        gbe.input_grid(lower, upper, points)
    assert err.value.key == key, str(err.value)


def test_input_grid_single_points_take_the_middle():
    np.testing.assert_array_equal(gbe.input_grid([0, -1], [0, 1], [1, 3]), [[0, -1], [0, 0], [0, 1]])
    with pytest.raises(gbe.ProblemError, match="at most 65535"):
        gbe.input_grid([0] * 3, [1] * 3, [10**6] * 3)  # refused before anything is allocated


def test_builtin_models_registry():
    assert list(dyn.MODELS) == ["integrator", "dubins", "switched", "linear", "unicycle", "double_integrator", "pendulum",
                                "air3d"]
    assert dyn.MODELS["dubins"].params == ("speed", "wheelbase") and dyn.MODELS["dubins"].state_dim == 3
    assert dyn.MODELS["linear"].params == ("A", "B", "E") and dyn.MODELS["linear"].state_dim is None
    car = dyn.builtin("dubins", 3, speed=0.2)
    assert car.params == dyn.dubins(0.2).params and car.func is dyn.dubins().func
    assert dyn.builtin("integrator", 2).input_dim == 2 and dyn.builtin("switched", 2).name == "switched"
    assert dyn.builtin("linear", 2, A=[[1, 0.1], [0, 1]], B=[0, 0.1]).params == (1, 0.1, 0, 1, 0, 0.1)


@pytest.mark.parametrize("call, key, words", [
    (lambda: dyn.builtin("integrater", 2), "dynamics.model", "did you mean 'integrator'"),
    (lambda: dyn.builtin("dubins", 2), "states.lower", "has 3 state axes"),
    (lambda: dyn.builtin("switched", 3), "states.lower", "has 2 state axes"),
    (lambda: dyn.builtin("dubins", 3, sped=1.0), "dynamics.sped", "speed, wheelbase"),
    (lambda: dyn.builtin("linear", 2, B=[[1], [0]]), "dynamics.A", "missing"),
    (lambda: dyn.builtin("linear", 2, A=np.eye(3), B=np.ones((3, 1))), "dynamics.A", "expected 2"),
    (lambda: dyn.integrator(5), "states.lower", "model 'linear'"),
    (lambda: dyn.dubins(speed=[0.1]), "dynamics.speed", "expected a number"),
    (lambda: dyn.dubins(speed=np.inf), "dynamics.speed", "finite"),
    (lambda: dyn.dubins(wheelbase=0.0), "dynamics.wheelbase", "positive"),
    (lambda: dyn.linear([[1, 0], [1]], [[1], [0]]), "dynamics.A[1]", "has 1 entry"),
    (lambda: dyn.linear([[1, np.inf], [0, 1]], [[1], [0]]), "dynamics.A[0][1]", "finite"),
    (lambda: dyn.linear([[1, 0, 0], [0, 1, 0]], [[1], [0]]), "dynamics.A", "square"),
    (lambda: dyn.linear([1, 0], [[1], [0]]), "dynamics.A", "list of rows"),
    (lambda: dyn.linear(np.eye(2), [[1, 0]]), "dynamics.B", "has 1 row;"),
    (lambda: dyn.linear(np.eye(2), np.ones((2, 5))), "dynamics.B", "5 columns"),
    (lambda: dyn.dubins().check_input_dim(2, "inputs.lower"), "inputs.lower", "takes 1 input axis"),
])
def test_invalid_models_name_the_key(call, key, words):
    with pytest.raises(gbe.ProblemError) as err:
        call()
    assert err.value.key == key and words in err.value.reason, str(err.value)


def test_objective_kinds_and_options():
    assert obj.KINDS == tuple(obj.OPTIONS) and "probabilities" in obj.kind_options("expectation")
    assert obj.kind_options("min_time") == ()
    with pytest.raises(gbe.ProblemError, match="did you mean 'min_time'") as err:
        gbe.Objective("mintime")
    assert err.value.key == "objective.kind"
    with pytest.raises(gbe.ProblemError) as err:
        gbe.Objective("min_time", {"step_cost": 1.0})
    assert err.value.key == "objective.step_cost"
    with pytest.raises(gbe.ProblemError) as err:
        obj.stopped_additive(state_weigth=1.0)
    assert err.value.key == "objective.state_weigth"


def test_invalid_shapes():
    with pytest.raises(gbe.ProblemError):
        gbe.Sphere([0, 0], -1.0)
    with pytest.raises(gbe.ProblemError):
        gbe.Sphere([0, 0], 1.0, velocity=[1, 2, 3])
    with pytest.raises(gbe.ProblemError):
        gbe.Box([0, 1], [1, 0])


def test_grid_geometry():
    g = gbe.Grid([0, 0], [1, 2 * np.pi], [3, 4], periodic=[False, True])
    assert g.spacing == (0.5, np.pi / 2)
    assert g.strides == (4, 1) and g.size == 12
    assert np.allclose(g.axis(1), [0, np.pi / 2, np.pi, 3 * np.pi / 2])
    assert np.allclose(g.wrap(np.array([[0.2, 2 * np.pi + 0.1]])), [[0.2, 0.1]])


def test_memory_plan_chooses_what_fits():
    p = small()
    assert plan_memory(p, 1 << 40).keep_values
    need_values = (p.horizon + 1) * p.grid.size * 4
    plan = plan_memory(p, 1 << 40, budget=need_values // 2)
    assert plan.keep_policy and not plan.keep_values
    assert not plan_memory(p, 1 << 40, budget=0).keep_policy


def test_grid_too_large_is_refused_before_allocating(device):
    huge = small(grid=gbe.Grid([-1, -1, 0], [1, 1, 6.28], [4000, 4000, 4000], periodic=[False, False, True]))
    with pytest.raises(gbe.ProblemError) as err:
        gbe.solve(huge, device=device)
    assert "nodes" in str(err.value) or "needs" in str(err.value)
    big = small(grid=gbe.Grid([-1, -1, 0], [1, 1, 6.28], [1200, 1200, 1200], periodic=[False, False, True]))
    with pytest.raises(gbe.MemoryBudgetError) as err:
        plan_memory(big, available=1 << 30, device="cpu")
    assert "GiB" in str(err.value) and "cpu" in str(err.value)


def test_unknown_device_and_keep(device):
    with pytest.raises(gbe.ProblemError):
        gbe.solve(small(), device="tpu")
    with pytest.raises(gbe.ProblemError):
        gbe.solve(small(), device=device, keep="everything")


def test_history_longer_than_int32_is_never_planned():
    grid = gbe.Grid([-1] * 6, [1] * 6, [32] * 6)
    p = gbe.Problem(grid=grid, inputs=np.zeros((1, 1)), dynamics=dyn.linear(np.eye(6), np.zeros((6, 1)) + 1),
                    objective=obj.additive(), horizon=10)
    assert not plan_memory(p, 1 << 50).keep_values and not plan_memory(p, 1 << 50).keep_policy
    with pytest.raises(gbe.ProblemError):
        plan_memory(p, 1 << 50, keep="values")


def test_region_masks_match_the_shapes(device):
    spheres = (gbe.Sphere([0.1, -0.3], 0.45, velocity=[0.1, 0.05]), gbe.Sphere([0.7], 0.2))
    p = small(obstacles=gbe.Region(spheres=spheres, boxes=(gbe.Box([-0.9, 0.2, 1.0], [-0.2, 0.8, 4.0]),)))
    nodes = p.grid.nodes()
    for t in (0, 3):
        mask = gbe.region_mask(p, "obstacles", t, device=device)
        assert mask.shape == p.grid.shape
        assert np.array_equal(mask.reshape(-1), p.obstacles.contains(nodes, t))
        assert mask.any() and not mask.all()
    assert np.array_equal(gbe.region_mask(p, "target", 0, device=device).reshape(-1), p.target.contains(nodes, 0))
    with pytest.raises(gbe.ProblemError):
        gbe.region_mask(p, "walls")
