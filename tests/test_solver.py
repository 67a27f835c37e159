"""The sweep kernel against exact references: float64 NumPy, graph search, brute force."""

import itertools
from collections import deque

import numpy as np
import pytest
import warp as wp

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj

from gbe_warp.plan import Game, Interpolation, ObstacleTest, PolicyType

from _reference import dubins_model, integrator_model, linear_model, solve_reference, switched_model

OBJECTIVES = {
    "additive": lambda: obj.additive(step_cost=0.3, state_weight=[1.0], input_weight=0.5, terminal_weight=2.0),
    "max": obj.max_invariant,
    "min_time": obj.min_time,
    "stopped_additive": lambda: obj.stopped_additive(stop_in_target=0.7, stop_elsewhere=0.1, terminal_probability=0.9,
                                                      step_cost=0.2, state_weight=1.0, terminal_weight=1.0),
    "expectation": lambda: obj.expectation([-0.5, 0.0, 0.5], [0.25, 0.5, 0.25], step_cost=0.05, state_weight=0.2,
                                           terminal_weight=0.1),
    "sqrt": obj.sqrt,
}
POINTS = {1: [41], 2: [13, 11], 3: [8, 7, 9], 4: [6, 5, 6, 5], 5: [4, 3, 4, 3, 4], 6: [3, 4, 3, 3, 4, 3]}


def random_problem(n: int, kind: str, seed: int, static: bool = False):
    """A random linear problem on [-1, 1]^n (shifted to [1, 3]^n for sqrt, whose map is
    ill-conditioned near a zero argument), with periodic, clamped and plain axes, static and
    moving spheres and boxes, a target and keep-in spheres."""
    rng = np.random.default_rng(seed)
    o = 2.0 if kind == "sqrt" else 0.0
    m = int(rng.integers(1, min(n, 3) + 1))
    periodic = [bool(rng.random() < 0.4) for _ in range(n)]
    clamped = [not p and bool(rng.random() < 0.5) for p in periodic]
    grid = gbe.Grid(lower=[o - 1.0] * n, upper=[o + 1.0] * n, points=POINTS[n], periodic=periodic, clamped=clamped)
    A = np.eye(n) + 0.08 * rng.standard_normal((n, n))
    if o:
        A = np.eye(n) + np.diag(0.05 * rng.standard_normal(n))
    B = 0.25 * rng.standard_normal((n, m))
    if n >= 2 and rng.random() < 0.5:
        B[0] = 0.0  # an input-free axis: exercises the kernel's hoisted locate
    inputs = np.round(rng.uniform(-1, 1, size=(int(rng.integers(3, 8)), m)), 3)
    spheres = []
    for _ in range(int(rng.integers(1, 4))):
        k = int(rng.integers(1, n + 1))
        moving = rng.random() < 0.5 and not static
        spheres.append(gbe.Sphere(center=o + np.round(rng.uniform(-0.9, 0.9, k), 3), radius=float(rng.uniform(0.1, 0.3)),
                                  velocity=np.round(rng.uniform(-0.1, 0.1, k), 3) if moving else None))
    k = min(n, 2)
    boxes = [gbe.Box(lower=[o + 0.537] * k, upper=[o + 0.813] * k, velocity=None if static else [-0.043] * k)]
    target = gbe.Region(boxes=(gbe.Box(lower=[o - 0.513] * n, upper=[o + 0.207] * n),),
                        spheres=(gbe.Sphere(center=[o + 0.6] * n, radius=0.3137),))
    keep_in = gbe.Region(spheres=(gbe.Sphere(center=[o + 0.1] * n, radius=1.1, velocity=[0.05] * n),
                                  gbe.Sphere(center=[o - 0.1] * n, radius=1.3)))
    objective = OBJECTIVES[kind]()
    if kind == "additive":
        objective = obj.additive(step_cost=0.3, state_weight=rng.uniform(0, 1, n).tolist(), input_weight=0.5,
                                 terminal_weight=2.0, reference=[0.1] * n)
    problem = gbe.Problem(grid=grid, inputs=inputs, dynamics=dyn.linear(A, B), objective=objective,
                          horizon=int(rng.integers(3, 6)), obstacles=gbe.Region(spheres=tuple(spheres), boxes=tuple(boxes)),
                          target=target, keep_in=keep_in)
    return problem, linear_model(np.float32(A), np.float32(B))


def assert_values_close(v, ref, rtol=1e-5, allowed_fraction=0.0):
    """float32 result against the float64 reference. `allowed_fraction` of nodes may differ
    where the dynamics are discontinuous (a switching surface decided by float rounding)."""
    v = np.asarray(v, dtype=np.float64)
    assert not np.any(np.isnan(v))
    bad = np.isinf(v) != np.isinf(ref)
    fin = np.isfinite(ref) & np.isfinite(v)
    err = np.zeros(v.shape)
    err[fin] = np.abs(v[fin] - ref[fin]) / np.maximum(1.0, np.abs(ref[fin]))
    bad |= err > rtol
    assert bad.mean() <= allowed_fraction, (
        f"{bad.sum()} of {bad.size} nodes differ (max relative error {err.max():.3g}, "
        f"{np.sum(np.isinf(v) != np.isinf(ref))} infeasible-set mismatches)")


@pytest.mark.parametrize("kind", list(OBJECTIVES))
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_matches_float64_reference(n, kind, device):
    for attempt in range(6):
        # Some random draws are degenerate (every node infeasible): take the next draw.
        problem, model = random_problem(n, kind, seed=100 * n + list(OBJECTIVES).index(kind) + 1000 * attempt)
        ref, _ = solve_reference(problem, model)
        if np.isfinite(ref[0]).mean() > 0.1:
            break
    assert np.isfinite(ref[0]).mean() > 0.1, "test problem should have feasible nodes"
    solution = gbe.solve(problem, device=device)
    for t in range(problem.horizon + 1):
        assert_values_close(solution.value(t), ref[t])


@pytest.mark.parametrize("n, kind", [(1, "additive"), (2, "min_time"), (3, "max"), (4, "stopped_additive"),
                                     (5, "additive")])
def test_static_obstacles_match_reference(n, kind, device):
    """Static shapes only: the obstacle tests come from the once-per-solve feasibility mask."""
    for attempt in range(6):
        problem, model = random_problem(n, kind, seed=9100 + 10 * n + attempt, static=True)
        ref, _ = solve_reference(problem, model)
        if np.isfinite(ref[0]).mean() > 0.1:
            break
    assert gbe.plan_step(problem).obstacles is ObstacleTest.MASK
    solution = gbe.solve(problem, device=device)
    for t in range(problem.horizon + 1):
        assert_values_close(solution.value(t), ref[t])


@pytest.mark.parametrize("n, kind", [(5, "min_time"), (5, "additive"), (6, "min_time"), (6, "max")])
def test_five_and_six_dimensions_match_reference(n, kind, device):
    for attempt in range(6):
        problem, model = random_problem(n, kind, seed=7000 + 10 * n + attempt)
        ref, _ = solve_reference(problem, model)
        if np.isfinite(ref[0]).mean() > 0.1:
            break
    solution = gbe.solve(problem, device=device)
    for t in range(problem.horizon + 1):
        assert_values_close(solution.value(t), ref[t])


def test_plans_are_chosen_from_the_problem():
    """The engine's own choice: hoist what only input-free axes see, mask static obstacles, cull
    moving ones; runs for one moving axis and φ ignoring u; no obstacle test without obstacles."""
    problems = [random_problem(n, k, 100 * n + i)[0] for n in (1, 2, 3, 4) for i, k in enumerate(OBJECTIVES)]
    plans = [gbe.plan_step(p) for p in problems if p.disturbance is None]
    assert any(p.free_axes for p in plans)
    assert all(p.obstacles is ObstacleTest.CULL for p in plans)  # every draw has a moving box
    games = [gbe.plan_step(p) for p in problems if p.disturbance is not None]  # the expectation's
    assert games and all(p.game is Game.EXPECTED and p.obstacles is ObstacleTest.EACH for p in games)
    assert any(p.interpolation is Interpolation.LAYERS for p in plans)
    assert all(gbe.plan_step(random_problem(n, "additive", n, static=True)[0]).obstacles is ObstacleTest.MASK
               for n in (1, 2, 3, 4))
    dubins = gbe.Problem(grid=gbe.Grid([-1, -1, 0], [1, 1, 6], [4, 4, 4]), inputs=[[0.0]], dynamics=dyn.dubins(),
                         objective=obj.min_time(), horizon=2, obstacles=gbe.Region(spheres=(gbe.Sphere([0, 0], 0.2),)),
                         target=gbe.Region(boxes=(gbe.Box([0.5, -1], [1, -0.5]),)))
    plan = gbe.plan_step(dubins)
    assert (plan.obstacles, plan.interpolation, plan.free_axes, plan.table_axes, plan.input_blocks, plan.policy) == (
        ObstacleTest.HOIST, Interpolation.RUNS, (0, 1), (2,), 1, PolicyType.UINT8)
    assert gbe.plan_step(dubins, tables=False).interpolation is Interpolation.LAYERS  # runs read the tables
    assert gbe.plan_step(dubins, obstacles="cull").interpolation is Interpolation.LAYERS
    assert gbe.plan_step(dubins.replace(obstacles=gbe.Region())).obstacles is ObstacleTest.NONE
    assert gbe.plan_step(dubins.replace(obstacles=gbe.Region())).interpolation is Interpolation.RUNS
    assert gbe.plan_step(dubins.replace(objective=obj.additive(input_weight=0.1))).interpolation is Interpolation.LAYERS
    assert gbe.plan_step(dubins.replace(objective=obj.additive(state_weight=1.0))).interpolation is Interpolation.RUNS
    many = dubins.replace(inputs=gbe.input_grid([-1], [1], [20]))
    assert gbe.plan_step(many, "cuda:0").input_blocks == 20 and gbe.plan_step(many).input_blocks == 1  # fill a GPU
    six = gbe.Problem(grid=gbe.Grid([-1] * 6, [1] * 6, [3] * 6), inputs=np.zeros((1, 3)),
                      dynamics=dyn.linear(np.eye(6) + np.eye(6, k=3), np.vstack([np.eye(3), np.eye(3)])),
                      objective=obj.additive(), horizon=1)
    # u_z moves p_z and v_z: the layer cache would miss; the (p_i, v_i) blocks pass one at a time.
    assert gbe.plan_step(six).interpolation is Interpolation.PASSES
    assert gbe.plan_step(six, passes_ok=False).interpolation is Interpolation.BLEND
    for key, value in (("obstacles", "hoist"), ("obstacles", "mask"), ("interpolation", "runs"),
                       ("obstacles", "nope"), ("input_blocks", 0)):
        with pytest.raises(gbe.ProblemError, match=f"plan.{key}"):
            gbe.plan_step(six.replace(obstacles=gbe.Region(spheres=(gbe.Sphere([0.0] * 6, 0.3, [0.1] * 6),))),
                          **{key: value})
    with pytest.raises(gbe.ProblemError, match="plan.obstacles"):
        gbe.solve(dubins.replace(obstacles=gbe.Region()), plan=plan)  # a plan for another problem


def test_rollout_plan_is_derived_from_the_solve_plan():
    dubins = gbe.load_scene(gbe.__path__[0] + "/../scenes/dubins.toml")
    plan = gbe.plan_step(dubins)
    rollout = plan.for_rollout()
    assert plan.interpolation is Interpolation.RUNS and rollout.interpolation is Interpolation.LAYERS
    assert rollout.table_axes == () and rollout.obstacles is plan.obstacles and not rollout.split
    masked = gbe.plan_step(random_problem(2, "additive", 2, static=True)[0], input_blocks=3)
    assert masked.obstacles is ObstacleTest.MASK and masked.for_rollout().obstacles is ObstacleTest.CULL
    assert masked.split and masked.kernel_key == gbe.plan_step(random_problem(2, "additive", 2, static=True)[0],
                                                               input_blocks=2).kernel_key


def test_dubins_matches_reference(device):
    grid = gbe.Grid(lower=[-1, -1, 0], upper=[1, 1, 2 * np.pi], points=[9, 8, 10], periodic=[False, False, True])
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [7]), dynamics=dyn.dubins(0.3, 0.5),
                          objective=obj.min_time(), horizon=6,
                          obstacles=gbe.Region(spheres=(gbe.Sphere([0.1, 0.2], 0.3), gbe.Sphere([-0.5, -0.4], 0.25))),
                          target=gbe.Region(boxes=(gbe.Box([0.5, -1], [1, -0.5]),)))
    solution = gbe.solve(problem, device=device)
    ref, _ = solve_reference(problem, dubins_model(np.float32(0.3), np.float32(0.5)))
    for t in range(problem.horizon + 1):
        assert_values_close(solution.value(t), ref[t])


# --- (b) aligned grids: interpolation is exact, min_time is a graph distance -----------------

def king_moves(n: int) -> np.ndarray:
    return np.array(list(itertools.product([-1, 0, 1], repeat=n)))


def aligned_problem(n, obstacles, horizon=12, points=9):
    h = 0.25
    grid = gbe.Grid(lower=[0.0] * n, upper=[h * (points - 1)] * n, points=[points] * n)
    target = gbe.Region(boxes=(gbe.Box(lower=[1.6] * n, upper=[2.1] * n),))
    return gbe.Problem(grid=grid, inputs=h * king_moves(n), dynamics=dyn.integrator(n), objective=obj.min_time(),
                       horizon=horizon, obstacles=obstacles, target=target)


def bfs_distances(problem) -> np.ndarray:
    """Multi-source BFS from the target over king moves between free nodes (static obstacles)."""
    grid, T = problem.grid, problem.horizon
    nodes = grid.nodes()
    shape = grid.points
    free = ~problem.obstacles.contains(nodes, 0).reshape(shape)
    target = problem.target.contains(nodes, 0).reshape(shape) & free
    dist = np.full(shape, -1, dtype=np.int64)
    queue = deque()
    for idx in zip(*np.nonzero(target)):
        dist[idx] = 0
        queue.append(idx)
    moves = king_moves(grid.ndim)
    while queue:
        idx = queue.popleft()
        for mv in moves:
            nb = tuple(np.asarray(idx) + mv)
            if all(0 <= nb[k] < shape[k] for k in range(grid.ndim)) and free[nb] and dist[nb] < 0:
                dist[nb] = dist[idx] + 1
                queue.append(nb)
    out = np.where(dist < 0, T, np.minimum(dist, T)).astype(np.float64)
    out[~free] = T
    return out


def time_expanded_distances(problem) -> np.ndarray:
    """Integer shortest paths in the time-expanded graph (moving obstacles)."""
    grid, T = problem.grid, problem.horizon
    nodes = grid.nodes()
    shape = grid.points
    n = grid.ndim
    value = np.full(shape, T, dtype=np.int64)
    moves = king_moves(n)
    for t in range(T - 1, -1, -1):
        free_next = ~problem.obstacles.contains(nodes, t + 1).reshape(shape)
        best = np.full(shape, T, dtype=np.int64)
        padded = np.pad(np.where(free_next, value, T), 1, constant_values=T + 1)
        for mv in moves:
            sl = tuple(slice(1 + mv[k], 1 + mv[k] + shape[k]) for k in range(n))
            cand = padded[sl]
            best = np.where(cand <= T, np.minimum(best, cand), best)
        tgt = problem.target.contains(nodes, t).reshape(shape)
        best = np.where(tgt, t, best)
        best[problem.obstacles.contains(nodes, t).reshape(shape)] = T
        value = best
    return value.astype(np.float64)


@pytest.mark.parametrize("n", [2, 3])
def test_min_time_equals_bfs_static(n, device):
    obstacles = gbe.Region(spheres=(gbe.Sphere([0.9] * n, 0.41), gbe.Sphere([1.3, 0.3], 0.33)),
                           boxes=(gbe.Box([0.3, 1.1], [1.05, 1.45]),))
    problem = aligned_problem(n, obstacles)
    v = gbe.solve(problem, device=device).value(0)
    expected = bfs_distances(problem)
    assert np.array_equal(v, expected)
    assert 0 < expected.max() < problem.horizon or (expected == problem.horizon).any()
    assert len(np.unique(expected)) > 4


def test_min_time_equals_graph_search_moving(device):
    obstacles = gbe.Region(spheres=(gbe.Sphere([0.4, 1.8], 0.37, velocity=[0.13, -0.11]),
                                    gbe.Sphere([1.9, 0.2], 0.45, velocity=[-0.07, 0.17])),
                           boxes=(gbe.Box([0.9, 0.0], [1.2, 0.65], velocity=[0.0, 0.09]),))
    problem = aligned_problem(2, obstacles, horizon=14)
    solution = gbe.solve(problem, device=device)
    expected = time_expanded_distances(problem)
    assert np.array_equal(solution.value(0), expected)
    assert not np.array_equal(expected, bfs_distances(problem)), "obstacle motion should matter"


# --- (c) the paper's switched system: invariant set against brute force --------------------

def switched_problem(points, inputs=5, horizon=4):
    grid = gbe.Grid(lower=[-1, -1], upper=[1, 1], points=[points, points])
    keep_in = gbe.Region(spheres=(gbe.Sphere([-0.25, 0.25], np.sqrt(1.5), velocity=[0.25, 0.25]),))
    return gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.1], [0.1], [inputs]), dynamics=dyn.switched(),
                       objective=obj.max_invariant(), horizon=horizon, keep_in=keep_in)


def brute_force_max(problem, starts):
    """min over all input sequences of max_t g_t(x(t)), with x(t) kept in the box; exact dynamics."""
    U = problem.inputs
    T = problem.horizon
    best = np.full(len(starts), np.inf)
    box_lo, box_hi = np.array(problem.grid.lower), np.array(problem.grid.upper)
    for seq in itertools.product(range(len(U)), repeat=T):
        x = np.array(starts, dtype=np.float64)
        J = problem.keep_in.keep_in_value(x, 0)
        ok = np.ones(len(starts), dtype=bool)
        for t, k in enumerate(seq):
            x = switched_model(x, np.broadcast_to(U[k], (len(x), 1)), t)
            ok &= np.all((x >= box_lo) & (x <= box_hi), axis=1)
            J = np.maximum(J, problem.keep_in.keep_in_value(x, t + 1))
        best = np.minimum(best, np.where(ok, J, np.inf))
    return best


def test_switched_invariant_set_against_brute_force(device):
    problem = switched_problem(points=161)
    solution = gbe.solve(problem, device=device)
    v = solution.value(0).astype(np.float64)
    ref, _ = solve_reference(problem, switched_model)
    # Nodes such as (0, 0) lie on the switching circle 1 - (x1-1)² - x2² = 0: the branch taken
    # there (and downstream) depends on float rounding, which differs between CPU and GPU.
    assert_values_close(v, ref[0], allowed_fraction=0.005)
    rng = np.random.default_rng(7)
    nodes = problem.grid.nodes()
    sample = rng.choice(len(nodes), size=300, replace=False)
    exact = brute_force_max(problem, nodes[sample])
    approx = v.reshape(-1)[sample]
    both = np.isfinite(exact) & np.isfinite(approx)
    assert both.mean() > 0.8
    assert np.max(np.abs(approx[both] - exact[both])) < 0.05
    # The invariant-set membership agrees wherever the exact value is not within the error of 0.
    clear = np.isfinite(exact) & (np.abs(exact) > 0.05)
    assert np.array_equal(approx[clear] < 0, exact[clear] < 0)
    assert (exact < 0).any() and (exact > 0).any()
    # Theorem 1 in practice: rolled-out sequences really stay in A_t (their exact cost is < 0).
    inside = nodes[sample][clear & (exact < -0.1)][:20]
    for traj in solution.rollout(inside):
        assert traj.steps == problem.horizon
        g = [problem.keep_in.keep_in_value(traj.states[t][None], t)[0] for t in range(problem.horizon + 1)]
        assert max(g) < 0


def test_switched_paper_grid(device):
    problem = switched_problem(points=5, inputs=21)
    v = gbe.solve(problem, device=device).value(0)
    ref, _ = solve_reference(problem, switched_model)
    assert_values_close(v, ref[0])


# --- (d) the sqrt problem of §5 against brute force -------------------------------------------

def sqrt_problem(horizon):
    from _funcs import sqrt_example_dynamics

    return gbe.Problem(grid=gbe.Grid(lower=[1.0], upper=[2.0], points=[2]), inputs=[[0.5], [1.0]],
                       dynamics=dyn.custom(sqrt_example_dynamics, 1, 1, name="sqrt_example"),
                       objective=obj.sqrt(), horizon=horizon)


def sqrt_cost(x0, us):
    xs = [x0]
    for u in us:
        xs.append(2.0 if u == 0.5 else 1.0)
    z = np.sqrt(xs[-1])
    for t in range(len(us) - 1, -1, -1):
        z = np.sqrt(xs[t] + us[t] + z)
    return z


@pytest.mark.parametrize("T", [1, 2, 5, 8, 10])
def test_sqrt_problem_against_brute_force(T, device):
    solution = gbe.solve(sqrt_problem(T), device=device)
    v = solution.value(0)
    for i, x0 in enumerate([1.0, 2.0]):
        best = min(sqrt_cost(x0, us) for us in itertools.product([0.5, 1.0], repeat=T))
        assert abs(v[i] - best) <= 1e-6 * best
    traj = solution.rollout([[2.0]])[0]
    assert traj.steps == T
    assert abs(sqrt_cost(2.0, traj.inputs[:, 0].tolist()) - v[1]) <= 1e-6 * v[1]


# --- (e) Theorem 1: the rolled-out sequence attains V(x0, 0) ----------------------------------

def test_rollout_attains_value_additive(device):
    h = 0.25
    n = 2
    grid = gbe.Grid(lower=[0.0] * n, upper=[2.0] * n, points=[9] * n)
    ref_state = [1.5, 0.25]
    problem = gbe.Problem(grid=grid, inputs=h * king_moves(n), dynamics=dyn.integrator(n),
                          objective=obj.additive(step_cost=0.1, state_weight=[1.0, 0.5], input_weight=2.0,
                                                 terminal_weight=3.0, reference=ref_state),
                          horizon=7, obstacles=gbe.Region(spheres=(gbe.Sphere([1.0, 1.0], 0.4),)))
    solution = gbe.solve(problem, device=device)
    v = solution.value(0)
    nodes = grid.nodes()
    starts = nodes[[0, 8, 22, 72, 80]]
    for start, traj in zip(starts, solution.rollout(starts)):
        assert traj.steps == problem.horizon
        x, u = traj.states, traj.inputs
        r = np.asarray(ref_state)
        J = sum(0.1 + ((x[t] - r) ** 2 * [1.0, 0.5]).sum() + 2.0 * (u[t] ** 2).sum() for t in range(7))
        J += 3.0 * ((x[-1] - r) ** 2).sum()
        idx = tuple(np.round((start - grid.lower) / h).astype(int))
        assert J == pytest.approx(float(v[idx]), rel=1e-5)
        assert not problem.obstacles.contains(x, 0).any()


def test_rollout_min_time_steps_equal_value(device):
    obstacles = gbe.Region(spheres=(gbe.Sphere([0.9, 0.9], 0.41),))
    problem = aligned_problem(2, obstacles)
    solution = gbe.solve(problem, device=device)
    v = solution.value(0)
    starts = [[0.0, 0.0], [0.0, 2.0], [2.0, 0.0], [0.5, 0.25]]
    for start, traj in zip(starts, solution.rollout(starts)):
        idx = tuple(int(round(s / 0.25)) for s in start)
        assert traj.reached_target
        assert traj.steps == v[idx]
        assert problem.target.contains(traj.states[-1][None], traj.steps)[0]
        for t, state in enumerate(traj.states):
            assert not problem.obstacles.contains(state[None], t)[0]


def test_rollout_from_off_grid_starts_reaches_target(device):
    grid = gbe.Grid(lower=[-1, -1, 0], upper=[1, 1, 2 * np.pi], points=[21, 21, 24], periodic=[False, False, True])
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [11]), dynamics=dyn.dubins(0.1, 1 / 6),
                          objective=obj.min_time(), horizon=40,
                          obstacles=gbe.Region(spheres=(gbe.Sphere([0.0, 0.0], 0.25),)),
                          target=gbe.Region(boxes=(gbe.Box([0.5, -1], [1, -0.5]),)))
    solution = gbe.solve(problem, device=device)
    trajs = solution.rollout([[-0.7, 0.6, 0.1], [0.3, 0.5, 4.0]])
    for traj in trajs:
        assert traj.reached_target, traj.status_text
        assert traj.states.shape == (traj.steps + 1, 3) and traj.inputs.shape == (traj.steps, 1)
        d = np.linalg.norm(traj.states[:, :2], axis=1)
        assert (d >= 0.25).all()


# --- user-supplied wp.funcs through the Python API ----------------------------------------------

def test_user_dynamics_and_objective(device):
    from _funcs import abs_cost_stage, abs_cost_terminal, damped_pendulum

    grid = gbe.Grid(lower=[-np.pi, -2], upper=[np.pi, 2], points=[16, 11], periodic=[True, False])
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [5]),
                          dynamics=dyn.custom(damped_pendulum, 2, 1, params=[0.2]),
                          objective=obj.custom(abs_cost_stage, abs_cost_terminal, params=[0.3]), horizon=5)
    solution = gbe.solve(problem, device=device)

    def model(x, u, t):
        return np.stack([x[:, 0] + np.float32(0.2) * x[:, 1],
                         x[:, 1] + np.float32(0.2) * (-np.sin(x[:, 0]) - 0.1 * x[:, 1] + u[:, 0])], axis=1)

    stage = lambda x, u, t, z, tgt, g: np.abs(x[:, 0]) + 0.3 * np.abs(u[:, 0]) + z  # noqa: E731
    terminal = lambda x, t, tgt, g: np.abs(x[:, 0]) + np.abs(x[:, 1])  # noqa: E731
    empty = lambda x, t, tgt, g: np.full(len(x), np.inf)  # noqa: E731
    ref, _ = solve_reference(problem, model, stage, terminal, empty)
    for t in range(problem.horizon + 1):
        assert_values_close(solution.value(t), ref[t])


def test_policy_history_and_ties(device):
    problem = aligned_problem(2, gbe.Region(), horizon=6)
    solution = gbe.solve(problem, device=device, keep="policy")
    assert solution.keeps_policy and not solution.keeps_values
    ref_v, ref_p = solve_reference(problem, integrator_model)
    for t in range(problem.horizon):
        p = solution.policy(t).astype(np.int64)
        p[p == 255] = -1
        assert np.array_equal(p, ref_p[t]), f"policy differs at t={t}"
    assert np.array_equal(solution.value(0), ref_v[0])
    with pytest.raises(gbe.ProblemError):
        solution.value(3)


def test_policy_rollout_on_aligned_grid(device):
    obstacles = gbe.Region(spheres=(gbe.Sphere([0.9, 0.9], 0.41),))
    problem = aligned_problem(2, obstacles)
    by_values = gbe.solve(problem, device=device).rollout([[0.0, 0.0], [0.0, 2.0]])
    by_policy = gbe.solve(problem, device=device, keep="policy").rollout([[0.0, 0.0], [0.0, 2.0]])
    for a, b in zip(by_values, by_policy):
        assert b.reached_target and a.steps == b.steps
        assert np.allclose(a.states, b.states)
    with pytest.raises(gbe.ProblemError):
        gbe.solve(problem, device=device, keep="final").rollout([[0.0, 0.0]])


@pytest.mark.parametrize("split", [2, 3, 100])
def test_input_split_gives_the_same_answer(split, device):
    problem, model = random_problem(3, "additive", seed=4242)
    ref, ref_policy = solve_reference(problem, model)
    solution = gbe.solve(problem, device=device, keep="policy", plan=gbe.plan_step(problem, device, input_blocks=split))
    assert solution.plan.input_blocks == min(split, problem.input_count)
    assert_values_close(solution.value(0), ref[0])
    p = solution.policy(0).astype(np.int64)
    p[p == 255] = -1
    both = np.isfinite(ref[0])
    assert np.mean(p[both] == ref_policy[0][both]) > 0.99
    dub = aligned_problem(2, gbe.Region(spheres=(gbe.Sphere([0.9, 0.9], 0.41),)))
    blocks = lambda b: gbe.plan_step(dub, device, input_blocks=b)  # noqa: E731
    assert np.array_equal(gbe.solve(dub, device=device, plan=blocks(split)).value(0), bfs_distances(dub))
    ties = gbe.solve(dub, device=device, keep="policy", plan=blocks(split)).policy(0)
    assert np.array_equal(ties, gbe.solve(dub, device=device, keep="policy", plan=blocks(1)).policy(0))


def _runs_problems():
    """One moving axis and φ ignoring u: the cases the input runs serve (kernels/sweep.py)."""
    grid = gbe.Grid(lower=[-1, -1, 0], upper=[1, 1, 2 * np.pi], points=[9, 8, 10], periodic=[False, False, True])
    dubins = gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [31]), dynamics=dyn.dubins(0.3, 0.5),
                         objective=obj.min_time(), horizon=6, obstacles=gbe.Region(spheres=(gbe.Sphere([0.1, 0.2], 0.3),)),
                         target=gbe.Region(boxes=(gbe.Box([0.5, -1], [1, -0.5]),)))
    shuffled = dubins.replace(inputs=np.random.default_rng(7).permutation(dubins.inputs))
    keep_in = gbe.Region(spheres=(gbe.Sphere([0.2, -0.1], 0.7), gbe.Sphere([-0.5, 0.4], 0.5, velocity=[0.05, 0.0])))
    invariant = dubins.replace(objective=obj.max_invariant(), keep_in=keep_in, target=gbe.Region())
    A, B = np.diag([0.9, 1.0]), np.array([[0.0], [0.3]])
    bounded = gbe.Problem(grid=gbe.Grid([-1, -1], [1, 1], [13, 11]), inputs=gbe.input_grid([-1], [1], [23]),
                          dynamics=dyn.linear(A, B), objective=obj.additive(step_cost=0.2, state_weight=[0.5, 1.0]),
                          horizon=5, obstacles=gbe.Region(spheres=(gbe.Sphere([0.3], 0.1),)))
    # Reach, φ = min(l(x), z): an input whose next state holds no value (a dead end's +inf,
    # which differs from heading to heading) still gets a value, so the runs must skip it.
    reach = dubins.replace(objective=obj.reach())
    return {"dubins": (dubins, None), "shuffled": (shuffled, None), "invariant": (invariant, None),
            "bounded": (bounded, linear_model(np.float32(A), np.float32(B))),
            "split": (dubins, 6),  # blocks that cut runs at either end (at 3, no cut at a first input mattered)
            "reach": (reach, None)}


@pytest.mark.parametrize("case", ["dubins", "shuffled", "invariant", "bounded", "split", "reach"])
def test_input_runs_give_the_input_by_input_answer(case, device):
    """Two evaluations a run (first and last input, then stepping back over ties) must give the
    values and the input indices of the loop over every input, bit for bit, at every t: min_time
    plateaus, max(g, z) plateaus, unsorted inputs, inputs off a bounded axis and at its last node."""
    problem, model = _runs_problems()[case]
    split = model if case == "split" else None
    model = None if case == "split" else model
    assert gbe.plan_step(problem).interpolation is Interpolation.RUNS
    solve = lambda keep, way=None: gbe.solve(problem, device=device, keep=keep, plan=gbe.plan_step(  # noqa: E731
        problem, device, interpolation=way, input_blocks=split))
    runs, each = solve("values"), solve("values", "layers")
    assert runs.plan.interpolation is Interpolation.RUNS and each.plan.interpolation is Interpolation.LAYERS
    run_policy, each_policy = solve("policy"), solve("policy", "layers")
    for t in range(problem.horizon):
        assert np.array_equal(runs.value(t), each.value(t)), t
        assert np.array_equal(run_policy.policy(t), each_policy.policy(t)), t
    assert len(np.unique(run_policy.policy(0))) > 3
    if model is not None:
        ref, _ = solve_reference(problem, model)
        for t in range(problem.horizon + 1):
            assert_values_close(runs.value(t), ref[t])


def test_a_step_refuses_a_strided_value_array():
    """The kernels read V at its addresses (kernels/loads.py): a strided view of V would read
    other nodes' values, so the step refuses it rather than answer wrongly."""
    from gbe_warp.memory import plan_memory
    from gbe_warp.sweep import Sweep

    problem, _ = _runs_problems()["dubins"]
    sweep = Sweep(problem, "cpu", gbe.plan_step(problem, "cpu"), plan_memory(problem, 1 << 30, "final", None, "cpu", 0),
                  threads=1)
    sweep.prepare()
    n = problem.grid.size
    wide = wp.zeros(2 * n, dtype=wp.float32, device="cpu")
    out = wp.zeros(n, dtype=wp.float32, device="cpu")
    policy = wp.zeros(n, dtype=wp.uint8, device="cpu")
    with pytest.raises(ValueError, match="contiguous"):
        sweep.step(0, wide[::2], out, policy)
    sweep.step(0, wide[:n], out, policy)  # a contiguous slice is V as the solver passes it


def test_dynamics_that_ignore_the_input_solve(device):
    """Every axis input-free (B = 0): nothing moves with u, so no axis serves the input runs or
    the layer cache; V is the cost along the one trajectory, every input ties (index 0)."""
    problem = gbe.Problem(grid=gbe.Grid([-1, -1], [1, 1], [5, 5]), inputs=[[0.0], [1.0]],
                          dynamics=dyn.linear(np.eye(2) * 0.5, np.zeros((2, 1))),
                          objective=obj.additive(step_cost=1.0), horizon=3)
    solution = gbe.solve(problem, device=device, keep="policy")
    assert np.allclose(solution.value(0), 3.0) and np.all(solution.policy(0) == 0)


def test_input_blocks_hold_whole_runs_of_the_last_input_axis():
    """The 5³ point-mass inputs in 16 blocks would be 8 a block and cut the runs of 5 that share
    their x and y cells (the layer cache's hits); blocks of 10 keep them whole."""
    from gbe_warp.plan import input_run, split_blocks

    grid = gbe.Grid(lower=[-1, -1, -1], upper=[1, 1, 1], points=[5, 5, 5])
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-1] * 3, [1] * 3, [5, 5, 5]),
                          dynamics=dyn.integrator(3), objective=obj.min_time(), horizon=2,
                          target=gbe.Region(boxes=(gbe.Box([-0.2] * 3, [0.2] * 3),)))
    assert input_run(problem.inputs) == 5
    blocks = lambda b: split_blocks(problem, 125, "cpu", b, input_run(problem.inputs))  # noqa: E731
    assert blocks(16) == (13, 10) and blocks(25) == (25, 5) and blocks(2) == (2, 65)
    plan = gbe.plan_step(problem, "cpu", input_blocks=16)
    assert (plan.input_blocks, plan.block_size) == (13, 10)
    assert input_run(np.array([[0.0], [1.0]])) == 1 and input_run(np.zeros((4, 2))) == 4


def test_axis_tables_give_the_same_answer(device):
    """The separable-axis tables (integrator: every axis; Dubins: the heading; a diagonal linear
    model) change where y is computed, not what it is."""
    problems = [aligned_problem(3, gbe.Region(spheres=(gbe.Sphere([0.9, 0.9, 0.9], 0.41, velocity=[0.05, 0, 0]),)))]
    grid = gbe.Grid(lower=[-1, -1, 0], upper=[1, 1, 2 * np.pi], points=[9, 8, 10], periodic=[False, False, True])
    problems.append(gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [7]), dynamics=dyn.dubins(0.3, 0.5),
                                objective=obj.min_time(), horizon=6,
                                obstacles=gbe.Region(spheres=(gbe.Sphere([0.1, 0.2], 0.3),)),
                                target=gbe.Region(boxes=(gbe.Box([0.5, -1], [1, -0.5]),))))
    grid = gbe.Grid(lower=[-1, -1], upper=[1, 1], points=[17, 13], periodic=[False, True], clamped=[True, False])
    problems.append(gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.3, -0.2], [0.3, 0.2], [3, 4]),
                                dynamics=dyn.linear([[0.9, 0.0], [0.0, 1.05]], [[1.0, 0.2], [0.0, 1.0]]),
                                objective=obj.additive(state_weight=1.0, input_weight=0.5), horizon=5,
                                obstacles=gbe.Region(spheres=(gbe.Sphere([0.2, 0.1], 0.33),))))
    for problem in problems:
        assert gbe.plan_step(problem).table_axes
        plain = gbe.solve(problem, device=device, keep="policy", plan=gbe.plan_step(problem, device, tables=False))
        for split in (1, 3):
            tabled = gbe.solve(problem, device=device, keep="policy", plan=gbe.plan_step(problem, device, tables=True,
                                                                                          input_blocks=split))
            assert np.array_equal(tabled.value(0), plain.value(0))
            for t in range(problem.horizon):
                assert np.array_equal(tabled.policy(t), plain.policy(t))


def test_tables_of_time_varying_dynamics_are_rebuilt_each_step(device):
    """A separable f that reads t: the tables must be rebuilt every step (a time-invariant f
    has them built once per solve); the tabled sweep equals the untabled one exactly."""
    from _funcs import drifting_integrator

    grid = gbe.Grid(lower=[-1], upper=[1], points=[41])
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.2], [0.2], [5]),
                          dynamics=dyn.custom(drifting_integrator, 1, 1, params=[0.3], separable_axes=(0,)),
                          objective=obj.additive(state_weight=1.0, input_weight=0.5), horizon=6,
                          obstacles=gbe.Region(spheres=(gbe.Sphere([0.3], 0.1),)))
    assert gbe.plan_step(problem).table_axes == (0,)
    plain = gbe.solve(problem, device=device, plan=gbe.plan_step(problem, device, tables=False))
    tabled = gbe.solve(problem, device=device)
    for t in range(problem.horizon + 1):
        assert np.array_equal(tabled.value(t), plain.value(t))
    frozen = gbe.solve(problem.replace(dynamics=dyn.custom(drifting_integrator, 1, 1, params=[0.0],
                                                           separable_axes=(0,))), device=device)
    assert not np.array_equal(frozen.value(0), plain.value(0))  # the drift matters in this problem


def test_feasible_mask_gives_the_same_answer(device):
    """Static obstacles and time-invariant dynamics: the obstacle tests done once per solve (one
    bit per node and input, here 49 inputs over two words) give the same V and policy as testing
    at every step; a moving shape or a custom f (which may read t) keeps the per-step test."""
    grid = gbe.Grid(lower=[-1, -1], upper=[1, 1], points=[19, 15], periodic=[False, True])
    obstacles = gbe.Region(spheres=(gbe.Sphere([0.2, 0.1], 0.33), gbe.Sphere([-0.5], 0.1)),
                           boxes=(gbe.Box([0.4, -0.9], [0.8, -0.3]),))
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.2, -0.3], [0.2, 0.3], [7, 7]),
                          dynamics=dyn.linear([[0.95, 0.0], [0.1, 1.0]], [[1.0, 0.0], [0.2, 1.0]]),
                          objective=obj.additive(state_weight=1.0, input_weight=0.5), horizon=5, obstacles=obstacles,
                          target=gbe.Region(boxes=(gbe.Box([-0.3, -0.3], [0.0, 0.0]),)))
    assert gbe.plan_step(problem).obstacles is ObstacleTest.MASK
    plain = gbe.solve(problem, device=device, keep="policy", plan=gbe.plan_step(problem, device, obstacles="cull"))
    for tables in (False, True):
        for split in (1, 3):
            masked = gbe.solve(problem, device=device, keep="policy",
                               plan=gbe.plan_step(problem, device, tables=tables, input_blocks=split))
            assert masked.plan.obstacles is ObstacleTest.MASK
            assert np.array_equal(masked.value(0), plain.value(0))
            for t in range(problem.horizon):
                assert np.array_equal(masked.policy(t), plain.policy(t))
    moving = gbe.Region(spheres=(gbe.Sphere([0.2, 0.1], 0.33, velocity=[0.01, 0.0]),))
    assert ObstacleTest.MASK not in gbe.plan.obstacle_tests(problem.replace(obstacles=moving))
    own = dyn.custom(problem.dynamics.func, 2, 2, problem.dynamics.params)
    assert ObstacleTest.MASK not in gbe.plan.obstacle_tests(problem.replace(dynamics=own))
    with pytest.raises(gbe.ProblemError, match="plan.obstacles"):
        gbe.plan_step(problem.replace(dynamics=own), obstacles="mask")
    assert gbe.plan_step(problem.replace(dynamics=dyn.custom(
        problem.dynamics.func, 2, 2, problem.dynamics.params, time_invariant=True))).obstacles is ObstacleTest.MASK


def test_feasible_mask_gives_way_when_memory_is_short(device, monkeypatch):
    """The mask is an optimisation: with too little memory left after the plan it is skipped
    (same answer), and it never turns a solve that fits into one that does not."""
    problem, _ = random_problem(3, "additive", seed=3, static=True)
    masked = gbe.solve(problem, device=device, keep="final")
    assert masked.plan.obstacles is ObstacleTest.MASK
    need = gbe.memory.plan_memory(problem, 1 << 40, "final").device_bytes
    monkeypatch.setattr(gbe.solver, "available_bytes", lambda device: need + 64)
    tight = gbe.solve(problem, device=device, keep="final")
    assert tight.plan.obstacles is ObstacleTest.CULL
    assert np.array_equal(tight.value(0), masked.value(0))


def test_layer_cache_changes_only_rounding(device):
    """The layer cache (Dubins: one axis moves with the input; the integrator: z moves with the
    fastest input) reorders the interpolation's sums: the same infeasible set, values equal to
    float32 rounding, with or without the tables, split inputs, the mask, and a moving obstacle."""
    grid = gbe.Grid(lower=[-1, -1, 0], upper=[1, 1, 2 * np.pi], points=[11, 9, 13], periodic=[False, False, True])
    problems = [gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [23]), dynamics=dyn.dubins(0.2, 0.4),
                            objective=obj.min_time(), horizon=6,
                            obstacles=gbe.Region(spheres=(gbe.Sphere([0.1, 0.2], 0.3),
                                                          gbe.Sphere([-0.4, 0.5], 0.2, velocity=[0.05, -0.02]))),
                            target=gbe.Region(boxes=(gbe.Box([0.5, -1], [1, -0.5]),)))]
    grid = gbe.Grid(lower=[-1, -1], upper=[1, 1], points=[17, 13], periodic=[True, False], clamped=[False, True])
    problems.append(gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.3], [0.3], [9]),
                                dynamics=dyn.linear([[0.9, 0.1], [0.0, 1.05]], [[0.0], [1.0]]),
                                objective=obj.additive(state_weight=1.0, input_weight=0.5), horizon=5,
                                obstacles=gbe.Region(spheres=(gbe.Sphere([0.2, 0.1], 0.33),))))
    grid = gbe.Grid(lower=[-1, -1, -1], upper=[1, 1, 1], points=[9, 8, 11], periodic=[False, True, False])
    problems.append(gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.2] * 3, [0.2] * 3, [3, 4, 5]),
                                dynamics=dyn.integrator(3), objective=obj.min_time(), horizon=6,
                                obstacles=gbe.Region(spheres=(gbe.Sphere([0.2, 0.1, 0.0], 0.4),)),
                                target=gbe.Region(boxes=(gbe.Box([0.5, -1, -1], [1, -0.5, -0.5]),))))
    for problem in problems:
        assert gbe.plan_step(problem).interpolation in (Interpolation.LAYERS, Interpolation.RUNS, Interpolation.STENCIL)
        plain = gbe.solve(problem, device=device, plan=gbe.plan_step(problem, device, interpolation="blend"))
        for tables in (False, True):
            for split in (1, 4):
                cached = gbe.solve(problem, device=device, plan=gbe.plan_step(
                    problem, device, interpolation="layers", tables=tables, input_blocks=split))
                for t in range(problem.horizon + 1):
                    a, b = plain.value(t), cached.value(t)
                    assert np.array_equal(np.isinf(a), np.isinf(b))
                    fin = np.isfinite(a)
                    assert np.all(np.abs(a[fin] - b[fin]) <= 1e-5 * np.maximum(1.0, np.abs(a[fin])))


def test_new_numbers_reuse_the_compiled_kernels(device):
    """Kernels are keyed on structure only: new bounds, radii, speeds and targets recompile nothing."""
    from gbe_warp.kernels.step import build_step_kernels as build_step_kernel, build_terminal_kernel

    def dubins_problem(speed, radius, upper):
        grid = gbe.Grid(lower=[-1, -1, 0], upper=[upper, upper, 2 * np.pi], points=[7, 6, 8], periodic=[False, False, True])
        return gbe.Problem(grid=grid, inputs=gbe.input_grid([-1], [1], [5]), dynamics=dyn.dubins(speed, 0.4),
                           objective=obj.min_time(), horizon=3,
                           obstacles=gbe.Region(spheres=(gbe.Sphere([0.1, 0.2], radius),)),
                           target=gbe.Region(boxes=(gbe.Box([0.5, -1], [upper, -0.5]),)))

    gbe.solve(dubins_problem(0.2, 0.3, 1.0), device=device)
    before = (build_step_kernel.cache_info().misses, build_terminal_kernel.cache_info().misses)
    for speed, radius, upper in [(0.1, 0.5, 1.5), (0.35, 0.05, 2.0)]:
        gbe.solve(dubins_problem(speed, radius, upper), device=device)
    assert (build_step_kernel.cache_info().misses, build_terminal_kernel.cache_info().misses) == before


def test_obstacle_cull_with_many_nearby_spheres(device):
    """More spheres near a node than its candidate list holds: every sphere is tested there."""
    from gbe_warp.kernels.regions import CANDIDATES

    rng = np.random.default_rng(3)
    spheres = tuple(gbe.Sphere(center=[0.9 + rng.uniform(-0.2, 0.2), 0.9 + rng.uniform(-0.2, 0.2)],
                               radius=float(rng.uniform(0.03, 0.08)), velocity=[0.01, 0.0])
                    for _ in range(3 * CANDIDATES))
    spheres += (gbe.Sphere([0.2, 1.7], 0.2),)
    problem = aligned_problem(2, gbe.Region(spheres=spheres, boxes=(gbe.Box([1.3, 0.3], [1.45, 0.8]),)))
    problem = problem.replace(inputs=0.137 * king_moves(2))  # off the grid: interpolation and exact tests
    assert gbe.plan_step(problem).obstacles is ObstacleTest.CULL
    ref, _ = solve_reference(problem, integrator_model)
    solution = gbe.solve(problem, device=device)
    for t in range(problem.horizon + 1):
        assert_values_close(solution.value(t), ref[t])
