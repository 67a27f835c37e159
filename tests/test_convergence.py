"""`horizon = "converge"`: V iterated to its fixed point (gbe_warp/convergence.py), against exact
answers — BFS distances on an aligned torus, the maximal invariant set by brute force, a
discounted cost against the float64 reference run long enough, the fixed point of moves shorter
than a cell — and the one-line refusals where no fixed point exists."""

import collections

import numpy as np
import pytest
from _reference import solve_reference

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj

H = 0.125  # the aligned grids' spacing: moves of whole cells are exact in float32


def _torus(points=(12, 10)):
    """A periodic 2-D grid of spacing H, four one-cell moves and a diagonal one, a
    ring of boxes around a pocket that no path enters: BFS distances exactly."""
    grid = gbe.Grid([0, 0], [points[0] * H, points[1] * H], list(points), periodic=[True, True])
    inputs = np.array([[H, 0], [-H, 0], [0, H], [0, -H], [H, H]])
    walls = (gbe.Box([4.5 * H, 3.5 * H], [8.5 * H, 4.5 * H]), gbe.Box([4.5 * H, 7.5 * H], [8.5 * H, 8.5 * H]),
             gbe.Box([4.5 * H, 3.5 * H], [5.5 * H, 8.5 * H]), gbe.Box([7.5 * H, 3.5 * H], [8.5 * H, 8.5 * H]))
    return gbe.Problem(grid=grid, inputs=inputs, dynamics=dyn.integrator(2), objective=obj.min_time(), horizon=1,
                       target=gbe.Region(boxes=(gbe.Box([-0.1 * H, -0.1 * H], [0.1 * H, 0.1 * H]),)),
                       obstacles=gbe.Region(boxes=walls))


def _bfs(problem) -> np.ndarray:
    """Steps to the target over the aligned graph (from every node, each move to a free node)."""
    grid = problem.grid
    shape = grid.points
    nodes = grid.nodes()
    free = ~problem.obstacles.contains(nodes).reshape(shape)
    moves = np.rint(problem.inputs / np.asarray(grid.spacing)).astype(int)
    dist = np.full(shape, np.inf)
    queue = collections.deque()
    for idx in zip(*np.nonzero(problem.target.contains(nodes).reshape(shape))):
        dist[idx] = 0
        queue.append(idx)
    while queue:  # backwards: x reaches y = x + move in one step
        y = queue.popleft()
        for mv in moves:
            x = tuple((np.asarray(y) - mv) % shape)
            if free[x] and np.isinf(dist[x]):
                dist[x] = dist[y] + 1
                queue.append(x)
    dist[~free] = np.inf
    return dist


def test_converged_min_time_is_the_bfs_distance_and_unreachable_is_inf(device):
    problem = _torus()
    solution = gbe.solve(problem, device=device, until_converged=True, max_steps=500)
    want = _bfs(problem)
    pocket = ~problem.obstacles.contains(problem.grid.nodes()).reshape(problem.grid.points) & np.isinf(want)
    assert pocket.sum() >= 4 and np.isfinite(want).sum() > 60  # a pocket no path enters, and a lot to check
    np.testing.assert_array_equal(solution.value(0), want.astype(np.float32))
    # step 1 settles the target (from the cap), step d + 1 the nodes d steps away, one more finds
    # that nothing changed
    assert solution.converged["steps"] == int(want[np.isfinite(want)].max()) + 2
    assert solution.converged["changed"] == 0
    start = problem.grid.nodes()[np.argmax(np.where(np.isfinite(want), want, -1).reshape(-1))]
    (trajectory,) = solution.rollout([start])
    assert trajectory.reached_target and len(trajectory.inputs) == int(np.nanmax(np.where(np.isfinite(want), want,
                                                                                         np.nan)))


def test_the_fixed_point_of_moves_shorter_than_a_cell(device):
    """Half a cell per step toward 0: node j reads itself and j-1 with weight ½ each, so its
    fixed point is W = 1 + W(j-1)/2 + W/2, i.e. 2 steps per cell. (Iterating from "unreached"
    would never leave +inf: each node waits for itself.)"""
    grid = gbe.Grid([0.0], [10 * H], [11])
    problem = gbe.Problem(grid=grid, inputs=[[-0.5 * H]], dynamics=dyn.integrator(1), objective=obj.min_time(),
                          horizon=1, target=gbe.Region(boxes=(gbe.Box([-0.1 * H], [0.1 * H]),)))
    solution = gbe.solve(problem, device=device, until_converged=True, max_steps=2000)
    np.testing.assert_allclose(solution.value(0), 2.0 * np.arange(11), rtol=0, atol=2e-5)
    assert solution.converged["steps"] > 20  # a geometric approach, not one sweep


def test_a_float32_two_cycle_ends_the_iteration_with_the_finite_horizon_values():
    """The point mass scene on 24 × 20 × 16 nodes: float32 rounding leaves 3 nodes alternating by
    an ulp between two vectors (the lerps are not monotone bit for bit), so no step leaves V
    unchanged. The iteration stops once V equals itself two steps back — not at max_steps — with
    the finite horizon's reachable set and its values (T = 150, past every finite one) to rounding.
    The CPU's plan (the stencil's lerps: another plan rounds otherwise and may settle exactly)."""
    device = "cpu"
    import dataclasses

    from _distributed_cases import SCENES

    base = gbe.load_scene(SCENES / "point_mass.toml")
    problem = dataclasses.replace(base, grid=dataclasses.replace(base.grid, points=(24, 20, 16)))
    solution = gbe.solve(problem, device=device, keep="final", until_converged=True, max_steps=3000)
    assert 0 < solution.converged["changed"] <= 10 and solution.converged["largest_change"] < 1e-5  # the cycle
    assert solution.converged["steps"] < 200
    v = solution.value(0)
    long = gbe.solve(problem.with_horizon(150), device=device, keep="final").value(0)
    reached = long < 150
    assert reached.sum() > 1000 and (~reached).sum() > 100
    np.testing.assert_array_equal(np.isfinite(v), reached)
    np.testing.assert_allclose(v[reached], long[reached], rtol=1e-5)


def test_converged_max_objective_is_the_maximal_invariant_set(device):
    """x + u on an aligned bounded grid (a move off the grid is not admissible), g < 0 inside a
    disc: V(x) = max(g(x), min_u V(x + u)) by value iteration on the graph in float64, and
    {V < 0} is the largest set from which some input keeps x in {g < 0} forever."""
    points = (11, 9)
    grid = gbe.Grid([0, 0], [(points[0] - 1) * H, (points[1] - 1) * H], list(points))
    inputs = np.array([[2 * H, H], [-2 * H, -H], [0, H]])  # near the rim every move leaks out
    keep_in = gbe.Region(spheres=(gbe.Sphere([0.6, 0.53], 0.32),))
    problem = gbe.Problem(grid=grid, inputs=inputs, dynamics=dyn.integrator(2), objective=obj.max_invariant(),
                          horizon=1, keep_in=keep_in)
    solution = gbe.solve(problem, device=device, until_converged=True, max_steps=200, tol=0.0)
    nodes = grid.nodes()
    g = keep_in.keep_in_value(nodes).astype(np.float32).astype(np.float64).reshape(points)
    moves = np.rint(inputs / H).astype(int)
    value = g.copy()
    for _ in range(200):  # V_{k+1} = max(g, min_u V_k(x + u)), +inf off the grid
        best = np.full(points, np.inf)
        for dx, dy in moves:
            shifted = np.full(points, np.inf)
            shifted[max(0, -dx):points[0] - max(0, dx), max(0, -dy):points[1] - max(0, dy)] = \
                value[max(0, dx):points[0] + min(0, dx), max(0, dy):points[1] + min(0, dy)]
            best = np.minimum(best, shifted)
        new = np.maximum(g, best)
        if np.array_equal(new, value):
            break
        value = new
    inside = g < 0
    invariant = inside.copy()
    while True:  # brute force: keep a node while one of its moves stays in the set
        keep = np.zeros(points, bool)
        for dx, dy in moves:
            moved = np.zeros(points, bool)
            moved[max(0, -dx):points[0] - max(0, dx), max(0, -dy):points[1] - max(0, dy)] = \
                invariant[max(0, dx):points[0] + min(0, dx), max(0, dy):points[1] + min(0, dy)]
            keep |= moved
        shrunk = invariant & keep
        if np.array_equal(shrunk, invariant):
            break
        invariant = shrunk
    assert 0 < invariant.sum() < inside.sum()  # the set is neither empty nor all of {g < 0}
    got = solution.value(0).astype(np.float64)
    np.testing.assert_allclose(got, value, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(got < 0, invariant)


def test_a_discounted_cost_converges_to_the_long_horizon_value(device):
    """additive with discount 0.8 on an off-grid linear map: the converged V against the float64
    reference of a horizon long enough that 0.8^T is below the tolerance."""
    A, B = np.array([[0.95, 0.1], [0.0, 0.9]]), np.array([[0.0], [0.3]])
    grid = gbe.Grid([-1, -1], [1, 1], [13, 11])
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [5]), dynamics=dyn.linear(A, B),
                          objective=obj.additive(step_cost=0.2, state_weight=[1.0, 0.5], discount=0.8), horizon=1,
                          obstacles=gbe.Region(spheres=(gbe.Sphere([0.4, -0.3], 0.3),)))
    solution = gbe.solve(problem, device=device, until_converged=True, tol=1e-6, max_steps=500)
    from _reference import linear_model

    ref, _ = solve_reference(problem.with_horizon(90), linear_model(np.float32(A), np.float32(B)))
    got = solution.value(0).astype(np.float64)
    assert np.array_equal(np.isinf(got), np.isinf(ref[0]))
    fin = np.isfinite(got)
    assert fin.mean() > 0.5
    np.testing.assert_allclose(got[fin], ref[0][fin], rtol=1e-4, atol=1e-4)
    assert solution.converged["largest_change"] <= 1e-6


@pytest.mark.parametrize("case, key, words", [
    ("moving", "horizon", "obstacles move"),
    ("undiscounted", "objective.discount", "discount below 1"),
    ("too_few_steps", "convergence.max_steps", "did not converge within 3 steps"),
])
def test_where_there_is_no_fixed_point_the_solve_says_so(device, case, key, words):
    grid = gbe.Grid([-1, -1], [1, 1], [7, 7])
    obstacles = gbe.Region(spheres=(gbe.Sphere([0.3, 0.3], 0.2, velocity=[0.05, 0.0] if case == "moving" else None),))
    objective = {"undiscounted": obj.additive(step_cost=1.0),
                 "too_few_steps": obj.additive(step_cost=1.0, discount=0.99)}.get(case, obj.min_time())
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.3] * 2, [0.3] * 2, [3, 3]), dynamics=dyn.integrator(2),
                          objective=objective, horizon=1, obstacles=obstacles,
                          target=gbe.Region(boxes=(gbe.Box([0.8, 0.8], [1.0, 1.0]),)))
    with pytest.raises(gbe.ProblemError) as err:
        gbe.solve(problem, device=device, until_converged=True, max_steps=3, tol=1e-9)
    assert err.value.key == key and words in str(err.value) and "\n" not in str(err.value)


def test_tolerance_and_max_steps_need_until_converged(device):
    problem = _torus()
    with pytest.raises(gbe.ProblemError, match="only with until_converged"):
        gbe.solve(problem, device=device, tol=1e-3)
