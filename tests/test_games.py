"""Games: a finite disturbance set D (gbe.Disturbance), worst case and expected, against the
exact float64 references of tests/_game_reference.py.

Every problem here is *aligned*: a 9×9 grid with nodes at the integers of [0, 8]², integer
inputs and integer disturbances, so f(x, u, d) = x + u + d lands exactly on a node and the
interpolation is exact. The GBE is then a game on a finite graph, and the reference
(backward induction over nodes, no interpolation) is exact; min_time values must be equal, the
others equal to float32 rounding (1e-5 relative).

To keep compile time low every problem shares the grid, the 25 inputs {-2..2}² and
disturbances of width q = 2 (but for the `expectation` objective, whose w has q = 1)."""

import numpy as np
import pytest
import warp as wp
from _game_reference import (
    DEAD_END_STEPS,
    AlignedGrid,
    additive_maps,
    backward_induction,
    expectation_formula_maps,
    expectation_game_maps,
    integrator_game,
    min_time_maps,
    reported_min_time,
    union_contains,
    worst_disturbance,
)

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj

GRID = gbe.Grid([0.0, 0.0], [8.0, 8.0], [9, 9])
REF = AlignedGrid([0.0, 0.0], [1.0, 1.0], [9, 9])
INPUTS = gbe.input_grid([-2, -2], [2, 2], [5, 5])  # 25 integer moves, last axis fastest
EYE = np.eye(2)
T = 6

# The target: a box over nodes {1,2,3}×{1,2}, a disc around (1, 7) and the corner node (8, 8).
TARGET_SPHERES = [([1.0, 7.0], 1.2), ([8.0, 8.0], 0.5)]
TARGET_BOXES = [([0.5, 0.5], [3.5, 2.5])]
# Obstacles: a disc (the 3×3 nodes around (5, 4)), a box over (2, 4), (3, 4), and a box over
# {6,7}² that walls the corner (8, 8) in: with D below, (8, 7) and (7, 8) have no input that is
# admissible for every d (dead ends, min_time reports T there), and the target node (8, 8) none
# either (it reports t: arrival is counted without a move).
OBSTACLE_SPHERES = [([5.0, 4.0], 1.5)]
OBSTACLE_BOXES = [([1.5, 3.5], [3.5, 4.5]), ([5.5, 5.5], [7.5, 7.5])]
# The adversary pushes away from the box target (+x, +y, or both). Near x = 8 or y = 8 it pushes
# next states out of the grid, which makes those inputs inadmissible.
PUSH = [[0, 0], [1, 0], [0, 1], [1, 1]]


def target_region():
    return gbe.Region(spheres=tuple(gbe.Sphere(c, r) for c, r in TARGET_SPHERES),
                      boxes=tuple(gbe.Box(lo, hi) for lo, hi in TARGET_BOXES))


def obstacle_region():
    return gbe.Region(spheres=tuple(gbe.Sphere(c, r) for c, r in OBSTACLE_SPHERES),
                      boxes=tuple(gbe.Box(lo, hi) for lo, hi in OBSTACLE_BOXES))


def in_target(x, t):
    return union_contains(x, TARGET_SPHERES, TARGET_BOXES)


def in_obstacle(x, t):
    return union_contains(x, OBSTACLE_SPHERES, OBSTACLE_BOXES)


def min_time_game(disturbance=PUSH, dynamics=None, horizon=T):
    return gbe.Problem(grid=GRID, inputs=INPUTS, dynamics=dynamics or dyn.linear(EYE, EYE, E=EYE),
                       objective=obj.min_time(), horizon=horizon, obstacles=obstacle_region(), target=target_region(),
                       disturbance=gbe.Disturbance(disturbance, mode="worst"))


def min_time_reference(disturbance=PUSH, horizon=T):
    """(raw V (T+1, N) with 2^30 at dead ends, Q (T, N, K), reported V (T+1, 9, 9))."""
    V, Q = backward_induction(REF, integrator_game, INPUTS, disturbance, horizon, min_time_maps(in_target, horizon),
                              obstacles=in_obstacle)
    return V, Q, reported_min_time(V, horizon).reshape(horizon + 1, 9, 9)


def assert_close(v, ref, rtol=1e-5):
    """float32 engine values against the float64 reference: the same +inf nodes, and the others
    equal to `rtol` relative (absolute below 1)."""
    v = np.asarray(v, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    assert v.shape == ref.shape
    assert not np.isnan(v).any()
    inf_mismatch = np.isinf(v) != np.isinf(ref)
    assert not inf_mismatch.any(), f"{inf_mismatch.sum()} nodes differ in feasibility, e.g. {np.argwhere(inf_mismatch)[:5].tolist()}"
    fin = np.isfinite(ref)
    err = np.abs(v[fin] - ref[fin]) / np.maximum(1.0, np.abs(ref[fin]))
    assert err.size == 0 or err.max() <= rtol, (
        f"{(err > rtol).sum()} nodes differ, worst by {err.max():.3g} at {np.argwhere(fin)[np.argmax(err)].tolist()}")


@wp.func
def integrator_disturbed(x: wp.vec2, u: wp.vec2, d: wp.vec2, t: int, params: wp.array(dtype=wp.float32)) -> wp.vec2:
    """User dynamics with a disturbance: x + u + params[0]·d (params = [1]: the linear model A = B = E = I)."""
    return x + u + params[0] * d


# --- (i) worst-case min_time ---------------------------------------------------------------------

def test_reference_problem_is_not_trivial():
    """Guards the other tests against vacuous comparisons: the disturbance changes V, every
    arrival time 0..T occurs, there are dead ends (off and on the target) and inputs that only a
    disturbance pushes out of the grid."""
    V, Q, rep = min_time_reference()
    _, Q0, rep0 = min_time_reference(disturbance=[[0, 0]])
    assert (rep[0] != rep0[0]).sum() > 20, "the adversary should delay arrival at many nodes"
    assert set(np.unique(rep[0])) == set(range(T + 1))
    dead = (V[:T] == DEAD_END_STEPS)
    assert dead.any(), "the walled corner should hold dead ends"
    corner = REF.index([8, 8])
    assert np.all(np.isinf(Q[:, corner])) and np.array_equal(V[:T, corner], np.arange(T)), \
        "the target node (8, 8) has no admissible input but reports t"
    assert (np.isinf(Q) & np.isfinite(Q0)).any()
    y = REF.nodes[:, None, :] + np.asarray(INPUTS, dtype=np.float64)[None]  # undisturbed next states (N, K, 2)
    in_grid = lambda y: np.all((y >= 0) & (y <= 8), axis=-1)
    pushed_out = in_grid(y) & ~np.all([in_grid(y + np.asarray(d, dtype=np.float64)) for d in PUSH], axis=0)
    assert pushed_out.sum() > 50 and np.isinf(Q[:, pushed_out]).all()
    edge = pushed_out.any(axis=1)  # nodes where some input only the push makes inadmissible
    assert ((rep[0].reshape(-1)[edge] > 0) & (rep[0].reshape(-1)[edge] < T)).sum() >= 5


def test_worst_case_min_time_equals_backward_induction(device):
    """V(·, t) for every t equals the game's backward induction exactly (integer arrival times):
    min over u of max over d, an input admissible only if every d keeps the next state in the
    grid and out of the obstacles, dead ends and obstacle nodes reported as the cap T, the
    unmovable target node (8, 8) as t."""
    problem = min_time_game()
    solution = gbe.solve(problem, device=device, keep="values")
    _, _, rep = min_time_reference()
    for t in range(T + 1):
        v = solution.value(t)
        assert v.dtype == np.float32 and v.shape == GRID.shape
        assert np.array_equal(v, rep[t]), f"t={t}: {np.argwhere(v != rep[t])[:8].tolist()} differ"


@pytest.mark.parametrize("blocks", [1, 3])
def test_every_reachable_game_plan_equals_backward_induction(blocks, device):
    """Each plan `plan_step` can return for a game (gbe.all_plans: obstacles at each next state,
    one block or the inputs split in blocks) gives the backward induction's values at every t."""
    problem = min_time_game()
    plans = gbe.all_plans(problem, input_blocks=(1, blocks))
    assert plans and all(p.game.value == "worst" and p.disturbance_dim == 2 and p.disturbed_dynamics for p in plans)
    _, _, rep = min_time_reference()
    plan = next(p for p in plans if (p.input_blocks > 1) == (blocks > 1))
    solution = gbe.solve(problem, device=device, keep="values", plan=gbe.plan_step(problem, "cpu", input_blocks=blocks))
    assert solution.plan.kernel_key == plan.kernel_key
    for t in range(T + 1):
        assert np.array_equal(solution.value(t), rep[t]), f"t={t}"


def test_a_single_zero_disturbance_is_the_plain_problem(device):
    """D = {0} is no game: the same values as the problem without a disturbance (plain min_time
    with an integrator), and as the reference."""
    game = gbe.solve(min_time_game(disturbance=[[0, 0]]), device=device)
    plain = gbe.solve(gbe.Problem(grid=GRID, inputs=INPUTS, dynamics=dyn.linear(EYE, EYE), objective=obj.min_time(),
                                  horizon=T, obstacles=obstacle_region(), target=target_region()), device=device)
    _, _, rep = min_time_reference(disturbance=[[0, 0]])
    for t in range(T + 1):
        assert np.array_equal(game.value(t), rep[t])
        assert np.array_equal(plain.value(t), rep[t])


# --- (ii) expected mode --------------------------------------------------------------------------

EXPECTED_D = [[0, 0], [1, 0], [0, -1], [3, 0]]
QUADRATIC = dict(step_cost=0.3, state_weight=[0.05, 0.02], input_weight=0.1, terminal_weight=0.2, reference=[3.0, 4.0])


@pytest.mark.parametrize("probabilities", [[0.4, 0.3, 0.2, 0.1], [0.5, 0.3, 0.2, 0.0]], ids=["all", "one-zero"])
def test_expected_additive_equals_reference(probabilities, device):
    """Expected mode: V(x, t) = min_u Σ_j p_j (ℓ(x, u) + V(x + u + d_j, t+1)) with non-uniform p.
    The big push (3, 0) leaves the grid from x ≥ 7 whatever the input (and, with the spread of
    the other disturbances, from a band growing with T − t), so with p > 0 those nodes are dead
    ends (+inf); with p = 0 it is ignored, also for admissibility, and they hold values."""
    problem = gbe.Problem(grid=GRID, inputs=INPUTS, dynamics=dyn.linear(EYE, EYE, E=EYE),
                          objective=obj.additive(**QUADRATIC), horizon=4, obstacles=obstacle_region(),
                          disturbance=gbe.Disturbance(EXPECTED_D, mode="expected", probabilities=probabilities))
    solution = gbe.solve(problem, device=device)
    V, _ = backward_induction(REF, integrator_game, INPUTS, EXPECTED_D, 4, additive_maps(2, 2, **QUADRATIC),
                              mode="expected", probabilities=probabilities, obstacles=in_obstacle)
    free = ~in_obstacle(REF.nodes, 0)
    if probabilities[-1] > 0:
        assert np.isinf(V[0][free]).sum() >= 20 and np.isfinite(V[0]).sum() > 30
    else:  # only the walled corner (8, 8) is a dead end
        assert np.isinf(V[0][free]).sum() <= 2
    for t in range(5):
        assert_close(solution.value(t), V[t].reshape(9, 9))
    # The mean is below the worst case over the same support, and strictly somewhere.
    support = [d for d, p in zip(EXPECTED_D, probabilities) if p > 0]
    worst, _ = backward_induction(REF, integrator_game, INPUTS, support, 4, additive_maps(2, 2, **QUADRATIC),
                                  obstacles=in_obstacle)
    both = np.isfinite(V[0]) & np.isfinite(worst[0])
    assert both.sum() > 30 and np.all(V[0][both] <= worst[0][both] + 1e-12) and np.any(V[0][both] < worst[0][both] - 0.1)


# --- (iii) user dynamics with a disturbance -------------------------------------------------------

def test_custom_disturbed_dynamics_equal_the_linear_model(device):
    """A user `@wp.func` f(x, u, d, t, params) = x + u + d gives the same worst-case values as
    linear(A=I, B=I, E=I), bit for bit, and the reference's."""
    custom = dyn.custom(integrator_disturbed, 2, 2, disturbance_dim=2, params=[1.0])
    own = gbe.solve(min_time_game(dynamics=custom), device=device)
    linear = gbe.solve(min_time_game(), device=device)
    _, _, rep = min_time_reference()
    for t in range(T + 1):
        assert np.array_equal(own.value(t), linear.value(t)), t
        assert np.array_equal(own.value(t), rep[t]), t


# --- (iv) rollouts ---------------------------------------------------------------------------------

def _starts(rep):
    """Free nodes off the target that arrive before the horizon (0 < V(x, 0) < T), plus two target nodes."""
    v0 = rep[0].reshape(-1)
    picks = np.flatnonzero((v0 > 0) & (v0 < T))
    assert picks.size > 15
    on_target = np.flatnonzero(in_target(REF.nodes, 0) & ~in_obstacle(REF.nodes, 0))[:2]
    return REF.nodes[np.concatenate([picks, on_target])]


def _check_path(traj, start, D):
    """The states follow x + u + d exactly with the reported input and disturbance indices."""
    U = np.asarray(INPUTS, dtype=np.float64)
    L = len(traj.input_indices)
    assert traj.states.shape == (L + 1, 2) and len(traj.disturbance_indices) == L
    assert np.array_equal(traj.states[0], start)
    for t in range(L):
        k, j = int(traj.input_indices[t]), int(traj.disturbance_indices[t])
        assert 0 <= j < len(D)
        assert np.array_equal(traj.states[t + 1], traj.states[t] + U[k] + np.asarray(D[j], dtype=np.float64)), t
    return L


def test_worst_rollout_arrives_in_exactly_v_steps(device):
    """Following the engine's policy against the worst disturbance (after the minimising input,
    the d maximising φ_t, the lowest index on ties) reaches the target in exactly V(x, 0) steps:
    the game value is attained. Each input is a minimiser of the reference's Q, each disturbance
    the reference's lowest-index maximiser of V(x + u + d, t+1)."""
    V, Q, rep = min_time_reference()
    solution = gbe.solve(min_time_game(), device=device)
    starts = _starts(rep)
    trajs = solution.rollout(starts, disturbance="worst")
    assert len(trajs) == len(starts)
    stage = min_time_maps(in_target, T)[0]
    for start, traj in zip(starts, trajs):
        v = rep[0][REF.multi_index(start)]
        L = _check_path(traj, start, PUSH)
        assert traj.reached_target, traj.status_text
        assert L == v, f"from {start.tolist()}: {L} steps, V = {v}"
        assert in_target(traj.states[L][None], L)[0]
        for t in range(L):
            x = traj.states[t]
            i, k = REF.index(x), int(traj.input_indices[t])
            assert Q[t, i, k] == V[t, i], f"from {start.tolist()}, t={t}: input {k} is not a minimiser"
            expect = worst_disturbance(REF, integrator_game, x, INPUTS[k], PUSH, t, stage, V[t + 1])
            assert int(traj.disturbance_indices[t]) == expect, f"from {start.tolist()}, t={t}"


def test_a_game_that_keeps_only_its_policy_refuses_rollouts_in_one_line(device):
    """keep='policy': a game's rollouts need V(·, t) at every t, so the solve of a game with listed
    starts compiles no policy rollout for them (that kernel has no disturbance: Warp could not build
    it, a traceback from `solve`), gives V(·, 0) as a solve that keeps V does, and `rollout()` says
    what to do instead."""
    problem = min_time_game().replace(starts=((0.0, 8.0), (4.0, 0.0)))
    solution = gbe.solve(problem, device=device, keep="policy")
    assert solution.keeps_policy and not solution.keeps_values
    full = gbe.solve(problem, device=device, keep="values")
    assert np.array_equal(solution.value(0), full.value(0))
    assert all((solution.policy(t) < len(INPUTS)).any() for t in range(T))
    with pytest.raises(gbe.ProblemError, match="keep='values'"):
        solution.rollout()
    assert len(full.rollout()) == 2


@pytest.mark.parametrize("shape", ["per-step", "per-start"])
def test_given_disturbance_sequence_is_followed(shape, device):
    """A given disturbance index per step, (T,) for every start or (starts, T), is what the
    rollout applies; against any disturbances the worst-case policy arrives by V(x, 0) steps
    (V never increases along the path)."""
    _, _, rep = min_time_reference()
    solution = gbe.solve(min_time_game(), device=device)
    starts = _starts(rep)
    rng = np.random.default_rng(4)
    seq = np.array([3, 0, 1, 2, 3, 1]) if shape == "per-step" else rng.integers(0, len(PUSH), (len(starts), T))
    trajs = solution.rollout(starts, disturbance=seq)
    for s, (start, traj) in enumerate(zip(starts, trajs)):
        L = _check_path(traj, start, PUSH)
        given = seq if seq.ndim == 1 else seq[s]
        assert np.array_equal(np.asarray(traj.disturbance_indices), given[:L])
        assert traj.reached_target and L <= rep[0][REF.multi_index(start)]


def test_random_disturbances_are_reproducible(device):
    """disturbance="random" with a seed: the same seed gives the same disturbances and states,
    another seed other ones; the paths are the model's, and arrive by V(x, 0)."""
    _, _, rep = min_time_reference()
    solution = gbe.solve(min_time_game(), device=device)
    starts = _starts(rep)
    a = solution.rollout(starts, disturbance="random", seed=11)
    b = solution.rollout(starts, disturbance="random", seed=11)
    c = solution.rollout(starts, disturbance="random", seed=12)
    for start, ta, tb in zip(starts, a, b):
        assert np.array_equal(ta.states, tb.states)
        assert np.array_equal(ta.disturbance_indices, tb.disturbance_indices)
        L = _check_path(ta, start, PUSH)
        assert ta.reached_target and L <= rep[0][REF.multi_index(start)]
    draws = np.concatenate([np.asarray(t.disturbance_indices) for t in a])
    assert len(np.unique(draws)) > 1, "random disturbances should not all be the same"
    assert any(not np.array_equal(ta.disturbance_indices, tc.disturbance_indices) for ta, tc in zip(a, c))


# --- (v) the expectation objective is expected mode --------------------------------------------

W = [-0.5, 0.0, 0.5]
P = [0.2, 0.5, 0.3]
SMALL = dict(step_cost=0.05, state_weight=0.002, input_weight=0.01, terminal_weight=0.003, reference=[4.0, 4.0])


def test_expectation_objective_is_an_expected_disturbance(device):
    """obj.expectation(disturbances=w, probabilities=p, ...) solves the same as the expectation
    objective with an explicit Disturbance(w, 'expected', p), and both equal the objective's
    formula φ_t = z Σ_w p(w) exp(ℓ(x, u)(1 + w)), V(·, T) = Σ_w p(w) exp(ℓ_T(x)(1 + w))."""
    base = dict(grid=GRID, inputs=INPUTS, dynamics=dyn.linear(EYE, EYE), horizon=4, obstacles=obstacle_region())
    folded = gbe.Problem(objective=obj.expectation(disturbances=W, probabilities=P, **SMALL), **base)
    assert isinstance(folded.disturbance, gbe.Disturbance) and folded.disturbance.mode == "expected"
    explicit = gbe.Problem(objective=gbe.Objective("expectation", dict(SMALL)),
                           disturbance=gbe.Disturbance(W, mode="expected", probabilities=P), **base)
    a = gbe.solve(folded, device=device)
    b = gbe.solve(explicit, device=device)
    still = lambda x, u, d, t: x + np.asarray(u)
    formula, _ = backward_induction(REF, still, INPUTS, [[0.0]], 4, expectation_formula_maps(2, 2, W, P, **SMALL),
                                    obstacles=in_obstacle)
    game, _ = backward_induction(REF, still, INPUTS, np.asarray(W)[:, None], 4,
                                 expectation_game_maps(2, 2, W, P, **SMALL), mode="expected", probabilities=P,
                                 obstacles=in_obstacle)
    assert np.allclose(formula[np.isfinite(formula)], game[np.isfinite(formula)], rtol=1e-12)
    assert np.ptp(formula[0][np.isfinite(formula[0])]) > 0.05  # the cost varies over the grid
    for t in range(5):
        assert np.array_equal(a.value(t), b.value(t)), t
        assert_close(a.value(t), formula[t].reshape(9, 9))


# --- (vi) bad input --------------------------------------------------------------------------------

@pytest.mark.parametrize("values, probabilities, word", [
    ([[0, 0], [1, 0]], [1.0], "probabilit"),             # wrong length
    ([[0, 0], [1, 0]], [1.5, -0.5], "probabilit"),       # negative
    ([[0, 0], [1, 0]], [0.3, 0.3], "probabilit"),        # does not sum to 1
    ([[0, 0], [1, 0]], [np.nan, 1.0], "probabilit"),     # not a number
])
def test_bad_probabilities_are_problem_errors(values, probabilities, word):
    with pytest.raises(gbe.ProblemError, match=f"(?i){word}"):
        gbe.Disturbance(values, mode="expected", probabilities=probabilities)


@pytest.mark.parametrize("values", [[[0.0, np.nan]], [[np.inf, 0.0], [1.0, 0.0]], [0.0, -np.inf]])
def test_non_finite_disturbances_are_problem_errors(values):
    with pytest.raises(gbe.ProblemError, match="(?i)finite"):
        gbe.Disturbance(values)


def test_unknown_mode_is_a_problem_error():
    with pytest.raises(gbe.ProblemError, match="(?i)mode"):
        gbe.Disturbance([[0, 0]], mode="average")


def test_disturbance_width_must_match_the_model():
    """A model taking q-dimensional disturbances with a D of another width, for the linear model
    (E's columns) and a user function (disturbance_dim); and E with the wrong number of rows."""
    with pytest.raises(gbe.ProblemError, match="(?i)disturbance"):
        gbe.Problem(grid=GRID, inputs=INPUTS, dynamics=dyn.linear(EYE, EYE, E=EYE), objective=obj.min_time(),
                    horizon=T, target=target_region(), disturbance=gbe.Disturbance([0.0, 1.0]))
    custom = dyn.custom(integrator_disturbed, 2, 2, disturbance_dim=2, params=[1.0])
    with pytest.raises(gbe.ProblemError, match="(?i)disturbance"):
        gbe.Problem(grid=GRID, inputs=INPUTS, dynamics=custom, objective=obj.min_time(), horizon=T,
                    target=target_region(), disturbance=gbe.Disturbance([[0.0, 1.0, 0.0]]))
    with pytest.raises(gbe.ProblemError):
        dyn.linear(EYE, EYE, E=np.ones((3, 2)))


def test_a_disturbed_model_needs_a_disturbance_set():
    for model in (dyn.linear(EYE, EYE, E=EYE), dyn.custom(integrator_disturbed, 2, 2, disturbance_dim=2, params=[1.0])):
        with pytest.raises(gbe.ProblemError, match="(?i)disturbance"):
            gbe.Problem(grid=GRID, inputs=INPUTS, dynamics=model, objective=obj.min_time(), horizon=T,
                        target=target_region())


def test_the_good_cases_are_accepted():
    """The checks above are not over-eager: a flat list is J disturbances of one coordinate,
    probabilities default to uniform, and p with a zero entry is allowed."""
    d = gbe.Disturbance([0.0, 1.0, 2.0])
    assert np.asarray(d.values).shape == (3, 1)
    assert np.allclose(gbe.Disturbance([[0, 0], [1, 1]], mode="expected").probabilities, [0.5, 0.5])
    gbe.Disturbance([[0, 0], [1, 1]], mode="expected", probabilities=[1.0, 0.0])
    min_time_game()  # the problem every test above solves is valid


def test_rollout_and_filter_arguments_are_checked(device):
    """A wrong disturbance policy, seed, state or t is one ProblemError naming it; a game keeps
    no policy-only rollouts and the filter needs V(·, t + 1)."""
    problem = min_time_game(horizon=2)
    solution = gbe.solve(problem, device=device, keep="values")
    start = [[4.0, 4.0]]
    for bad, key in (("worse", "disturbance"), (np.zeros((2, 3), dtype=int), "disturbance"),
                     (np.full(2, 9), "disturbance"), (np.array([0.5, 1.0]), "disturbance")):
        with pytest.raises(gbe.ProblemError) as err:
            solution.rollout(start, disturbance=bad)
        assert err.value.key == key
    with pytest.raises(gbe.ProblemError, match="seed"):
        solution.rollout(start, disturbance="random", seed=-1)
    for states, key in (([1.0], "states"), ([np.nan, 1.0], "states")):
        with pytest.raises(gbe.ProblemError) as err:
            solution.input_values(states)
        assert err.value.key == key
    with pytest.raises(gbe.ProblemError) as err:
        solution.input_values([4.0, 4.0], t=2)
    assert err.value.key == "t"
    with pytest.raises(gbe.ProblemError) as err:
        solution.safe_inputs([4.0, 4.0], level=np.inf)
    assert err.value.key == "level"
    final = gbe.solve(problem, device=device, keep="policy")
    with pytest.raises(gbe.ProblemError, match="keep='values'"):
        final.rollout(start)
    with pytest.raises(gbe.ProblemError, match="keep='values'"):
        final.input_values([4.0, 4.0])
    plain = gbe.solve(problem.replace(disturbance=None, dynamics=dyn.linear(EYE, EYE)), device=device, keep="values")
    with pytest.raises(gbe.ProblemError, match="no disturbance set"):
        plain.rollout(start, disturbance="random")
    assert plain.rollout(start)[0].disturbance_indices.size == 0


def test_a_converged_game_is_its_attractor(device):
    """horizon = "converge" on the worst-case game: the steps to the target are the game's
    attractor ranks (backward induction run until nothing changes), +inf where the adversary can
    keep the state out forever — and a checkpoint of one disturbance set is not another's."""
    from gbe_warp import checkpoint, memory
    problem = min_time_game().replace(convergence=gbe.Convergence(max_steps=200))
    solution = gbe.solve(problem, device=device)
    long = 3 * 9
    _, _, rep = min_time_reference(horizon=long)
    arrival = rep[0].astype(np.float64)
    expected = np.where(arrival < long, arrival, np.inf)  # steps to go at t = 0 of a long game
    v = solution.value(0)
    assert np.isinf(expected).any() and np.isfinite(expected).sum() > 10
    np.testing.assert_array_equal(v, expected)
    plan = gbe.plan_step(problem, "cpu")
    keep = memory.plan_memory(problem, 1 << 30, "final", None, "cpu", 0)
    other = problem.replace(disturbance=gbe.Disturbance(PUSH[:3], "worst"))
    assert checkpoint.fingerprint(problem, plan, keep) != checkpoint.fingerprint(other, plan, keep)
