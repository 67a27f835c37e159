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
    (dict(inputs=np.zeros((3, 2))), "inputs"),
    (dict(inputs=np.zeros((0, 1))), "inputs"),
    (dict(horizon=0), "horizon"),
    (dict(horizon=2.5), "horizon"),
    (dict(target=gbe.Region()), "target"),
    (dict(objective=obj.max_invariant()), "constraints.spheres"),
    (dict(obstacles=gbe.Region(spheres=(gbe.Sphere([0, 0, 0, 0], 0.1),))), "obstacles.spheres[0].center"),
    (dict(starts=[[0.0, 0.0]]), "rollouts[0].start"),
    (dict(objective=obj.expectation([0.0, 1.0], [0.3, 0.3])), "objective.probabilities"),
    (dict(objective=obj.stopped_additive(stop_in_target=1.5)), "objective.stop_in_target"),
])
def test_invalid_problems_name_the_key(changes, key):
    with pytest.raises(gbe.ProblemError) as err:
        small(**changes)
    assert err.value.key == key


@pytest.mark.parametrize("kwargs, key", [
    (dict(lower=[0, 0], upper=[1, 0], points=[3, 3]), "states.upper"),
    (dict(lower=[0, 0], upper=[1, 1], points=[3, 1]), "states.points"),
    (dict(lower=[0, 0], upper=[1, 1], points=[3]), "states.points"),
    (dict(lower=[0] * 7, upper=[1] * 7, points=[2] * 7), "states.lower"),
    (dict(lower=[0, 0], upper=[1, 1], points=[3, 3], periodic=[True, False], clamped=[True, False]), "states.clamp"),
])
def test_invalid_grids(kwargs, key):
    with pytest.raises(gbe.ProblemError) as err:
        gbe.Grid(**kwargs)
    assert err.value.key == key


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
