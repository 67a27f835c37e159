"""The Air3D pursuit-evasion game (dynamics.air3d, avoid against a worst-case pursuer) on a small
grid: properties the exact game has and the grid game keeps — the mirror symmetry of the model,
V >= g, a longer horizon and a stronger pursuer only enlarge the capture tube — and the bundled
scene."""

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj

SCENE = __import__("pathlib").Path(__file__).resolve().parent.parent / "scenes" / "air3d.toml"


def _problem(horizon=8, pursuer=(-1.0, 0.0, 1.0)):
    grid = gbe.Grid([-6.0, -10.0, -np.pi], [20.0, 10.0, np.pi], [27, 21, 24], periodic=[False, False, True],
                    clamped=[True, True, False])
    return gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [3]), dynamics=dyn.air3d(dt=0.1),
                       objective=obj.avoid(), horizon=horizon,
                       obstacles=gbe.Region(spheres=(gbe.Sphere([0.0, 0.0], 5.0),)),
                       disturbance=gbe.Disturbance(list(pursuer), "worst"))


@pytest.fixture(scope="module")
def air3d(device="cpu"):
    problem = _problem()
    return problem, gbe.solve(problem, device="cpu", keep="values")


def test_the_model_mirrors_in_y_and_heading():
    """(x, y, ψ, u, d) -> (x, −y, −ψ, −u, −d) maps Air3D's field onto itself."""
    model = dyn.air3d(dt=0.1)
    rng = np.random.default_rng(3)
    x = rng.uniform(-8, 8, (64, 3))
    u, d = rng.uniform(-1, 1, (64, 1)), rng.uniform(-1, 1, (64, 1))
    flip = np.array([1.0, -1.0, -1.0])
    np.testing.assert_allclose(dyn.evaluate(model, x * flip, -u, d=-d), dyn.evaluate(model, x, u, d=d) * flip,
                               atol=2e-5)


def test_the_value_mirrors_too(air3d):
    problem, solution = air3d
    v = solution.value(0)
    mirrored = v[:, ::-1, :][:, :, (-np.arange(24)) % 24]  # y_j -> −y_j, ψ_k -> −ψ_k on this grid
    assert np.isfinite(v).all()
    np.testing.assert_allclose(v, mirrored, atol=2e-4)


def test_the_value_is_at_least_g_and_positive_in_the_capture_set(air3d):
    problem, solution = air3d
    nodes = problem.grid.nodes()
    g = 5.0 - np.linalg.norm(nodes[:, :2], axis=1)  # −(signed distance to the capture disc)
    v = solution.value(0).reshape(-1)
    assert np.all(v >= g - 1e-5)
    np.testing.assert_allclose(solution.value(problem.horizon).reshape(-1), g, atol=1e-5)
    assert np.all(v[g > 0] > 0) and (v <= 0).any() and (v > 0).sum() > (g > 0).sum()  # the tube is larger


def test_a_longer_game_and_a_stronger_pursuer_only_grow_the_tube(air3d):
    problem, solution = air3d
    v = solution.value(0)
    shorter = gbe.solve(problem.with_horizon(4), device="cpu", keep="final").value(0)
    assert np.all(v >= shorter - 1e-6) and (v > shorter + 1e-3).any()
    straight = gbe.solve(problem.replace(disturbance=gbe.Disturbance([0.0], "worst")), device="cpu",
                         keep="final").value(0)
    assert np.all(v >= straight - 1e-6) and (v > straight + 1e-3).any()  # a turning pursuer catches more


def test_the_bundled_scene_solves_and_its_worst_rollouts_respect_the_value():
    """From a start with V(x, 0) <= 0 the evader is never caught by the worst pursuer; from the
    head-on start it is (V > 0 there)."""
    problem = gbe.load_scene(SCENE)  # 2 s: the head-on pursuer closes 20 of its 12
    solution = gbe.solve(problem, device="cpu", keep="values")
    starts = np.array([[15.0, 0.0, 0.0], [12.0, 0.0, np.pi]])  # pursuer ahead, flying along; head-on
    q = [solution.input_values(s).min() for s in starts]
    assert q[0] <= 0 < q[1]
    paths = solution.rollout(starts, disturbance="worst")
    caught = [np.linalg.norm(p.states[:, :2], axis=1).min() < 5.0 for p in paths]
    assert caught == [False, True]
    assert paths[1].disturbances.shape == (paths[1].steps, 1)
