"""The level-set objectives reach, avoid and reach_avoid, in worst-case games, against exact
references (tests/_game_reference.py): backward induction on an aligned grid, and a brute force
over input and disturbance sequences from continuous starts that uses no grid at all.

With l(x) the signed distance to the target union (min over its shapes) and g(x) = −(signed
distance to the obstacle union):

    reach:       V(x, T) = l(x);            V(x, t) = min(l(x), min_u max_d V(f(x, u, d), t+1))
    avoid:       V(x, T) = g(x);            V(x, t) = max(g(x), min_u max_d V(f, t+1))
    reach_avoid: V(x, T) = max(l(x), g(x)); V(x, t) = max(g(x), min(l(x), min_u max_d V(f, t+1)))

The obstacles are no hard constraints here (they enter through g only); leaving the grid is
still inadmissible. Grid: 9×9 nodes at the integers of [0, 8]², the 9 king moves, x + u + d
with integer d: every next state is a node, the references are exact and the engine must
match them to float32 rounding (1e-5). One grid, input set and disturbance width (q = 2)
throughout, to compile few kernels."""

import numpy as np
import pytest
from _game_reference import (
    AlignedGrid,
    backward_induction,
    box_distance,
    brute_force_level_set,
    integrator_game,
    level_set_maps,
    min_time_maps,
    reported_min_time,
    sphere_distance,
    union_contains,
    union_distance,
)

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj

GRID = gbe.Grid([0.0, 0.0], [8.0, 8.0], [9, 9])
REF = AlignedGrid([0.0, 0.0], [1.0, 1.0], [9, 9])
INPUTS = gbe.input_grid([-1, -1], [1, 1], [3, 3])  # the 9 king moves
EYE = np.eye(2)
# The adversary jitters x by ±1 and pushes y up. The jitter has a spread of 2 on axis 0: at
# x = 0 or 8 only one input component keeps every next state in the grid (no dead ends).
DISTURBANCE = [[0, 0], [1, 0], [0, 1], [-1, 0]]
T = 5

# No node lies on a boundary (|l|, |g| > 1e-3 at every node): the signs are robust to rounding.
TARGET_SPHERES = [([2.2, 1.9], 1.6)]
TARGET_BOXES = [([4.5, 5.2], [7.3, 7.6])]
# A disc, a box, and a box over the first axis only (the slab x < 0.6: the column x = 0).
OBSTACLE_SPHERES = [([4.1, 3.3], 1.1)]
OBSTACLE_BOXES = [([1.5, 5.5], [3.4, 6.8]), ([-1.0], [0.6])]


def l(x):
    return union_distance(x, TARGET_SPHERES, TARGET_BOXES)


def g(x):
    return -union_distance(x, OBSTACLE_SPHERES, OBSTACLE_BOXES)


def regions():
    target = gbe.Region(spheres=tuple(gbe.Sphere(c, r) for c, r in TARGET_SPHERES),
                        boxes=tuple(gbe.Box(lo, hi) for lo, hi in TARGET_BOXES))
    obstacles = gbe.Region(spheres=tuple(gbe.Sphere(c, r) for c, r in OBSTACLE_SPHERES),
                           boxes=tuple(gbe.Box(lo, hi) for lo, hi in OBSTACLE_BOXES))
    return target, obstacles


def level_problem(kind, horizon=T, disturbance=DISTURBANCE):
    target, obstacles = regions()
    return gbe.Problem(grid=GRID, inputs=INPUTS, dynamics=dyn.linear(EYE, EYE, E=EYE), objective=getattr(obj, kind)(),
                       horizon=horizon, obstacles=obstacles, target=target,
                       disturbance=gbe.Disturbance(disturbance, mode="worst"))


def reference(kind, horizon=T, disturbance=DISTURBANCE):
    """V (T+1, N) and Q (T, N, K): no hard obstacles (they are g)."""
    return backward_induction(REF, integrator_game, INPUTS, disturbance, horizon, level_set_maps(kind, l, g))


def assert_close(v, ref, tol=1e-5):
    v = np.asarray(v, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    assert v.shape == ref.shape and not np.isnan(v).any()
    mismatch = np.isinf(v) != np.isinf(ref)
    assert not mismatch.any(), f"+inf at different nodes: {np.argwhere(mismatch)[:6].tolist()}"
    fin = np.isfinite(ref)
    err = np.abs(v[fin] - ref[fin]) / np.maximum(1.0, np.abs(ref[fin]))
    assert err.size == 0 or err.max() <= tol, (
        f"{(err > tol).sum()} values differ, worst by {err.max():.3g} at {np.argwhere(fin)[np.argmax(err)].tolist()}")


KINDS = ["reach", "avoid", "reach_avoid"]


# --- (v) the level functions themselves -------------------------------------------------------------

def test_signed_distances_by_hand():
    """The reference's l and g at hand-computed nodes: inside a disc, at a box corner, beyond
    one face, inside a box (nearest face), and in the one-axis slab."""
    assert l(np.array([[2.0, 2.0]]))[0] == pytest.approx(np.hypot(0.2, 0.1) - 1.6)  # inside the disc
    assert box_distance(np.array([[4.0, 8.0]]), [4.5, 5.2], [7.3, 7.6])[0] == pytest.approx(np.hypot(0.5, 0.4))  # corner
    assert box_distance(np.array([[6.0, 8.0]]), [4.5, 5.2], [7.3, 7.6])[0] == pytest.approx(0.4)  # beyond a face
    assert box_distance(np.array([[6.0, 6.0]]), [4.5, 5.2], [7.3, 7.6])[0] == pytest.approx(-0.8)  # nearest face y = 5.2
    assert box_distance(np.array([[0.0, 3.0], [2.0, 3.0]]), [-1.0], [0.6]).tolist() == pytest.approx([-0.6, 1.4])
    assert sphere_distance(np.array([[4.0, 4.0]]), [4.1, 3.3], 1.1)[0] == pytest.approx(np.hypot(0.1, 0.7) - 1.1)
    assert g(np.array([[0.0, 3.0]]))[0] == pytest.approx(0.6)  # the slab is the deepest obstacle there
    assert g(np.array([[4.0, 3.0]]))[0] == pytest.approx(1.1 - np.hypot(0.1, 0.3))
    nodes = REF.nodes
    assert np.abs(l(nodes)).min() > 1e-3 and np.abs(g(nodes)).min() > 1e-3


@pytest.mark.parametrize("kind", KINDS)
def test_terminal_values_are_the_signed_distances(kind, device):
    """V(·, T) = l (reach), g (avoid), max(l, g) (reach_avoid): spheres' |x − c| − r and boxes'
    exact distances, at corners (both axes beyond the box), faces and inside (negative)."""
    solution = gbe.solve(level_problem(kind), device=device)
    x = REF.nodes
    expect = {"reach": l(x), "avoid": g(x), "reach_avoid": np.maximum(l(x), g(x))}[kind]
    assert_close(solution.value(T), expect.reshape(9, 9))
    lo, hi = np.array([4.5, 5.2]), np.array([7.3, 7.6])
    corner = np.all((x < lo) | (x > hi), axis=1)  # beyond the target box on both axes
    inside_box = np.all((x > lo) & (x < hi), axis=1)
    assert corner.sum() > 10 and inside_box.sum() >= 4 and (expect < 0).any() and (expect > 0).any()
    if kind == "reach":
        v = solution.value(T).astype(np.float64)
        assert v[4, 8] == pytest.approx(np.hypot(0.5, 0.4), abs=1e-6)  # the box's corner (4.5, 7.6)
        assert v[6, 6] == pytest.approx(-0.8, abs=1e-6)
        assert v[2, 2] == pytest.approx(np.hypot(0.2, 0.1) - 1.6, abs=1e-6)
    if kind == "avoid":
        v = solution.value(T).astype(np.float64)
        assert v[0, 3] == pytest.approx(0.6, abs=1e-6)  # the slab x < 0.6 (first axis only) is deepest there
        assert np.all(v[0, :] >= 0.6 - 1e-6)  # ... and covers the whole column x = 0


# --- (i) every node, every t --------------------------------------------------------------------------

def test_level_set_references_are_not_trivial():
    """The comparisons below are not vacuous: each V(·, 0) has nodes of both signs, the game
    shrinks the reach set (the disturbance matters), obstacle nodes hold finite values (no hard
    constraint), and some inputs are inadmissible only because a disturbance leaves the grid."""
    for kind in KINDS:
        V, Q = reference(kind)
        assert (V[0] < 0).sum() >= 10 and (V[0] > 0).sum() >= 10, kind
        assert np.isfinite(V).all(), kind  # no dead ends with this D
    reach, Q = reference("reach")
    calm, Q0 = reference("reach", disturbance=[[0, 0]])
    assert (reach[0] < 0).sum() < (calm[0] < 0).sum()
    assert (np.isinf(Q) & np.isfinite(Q0)).any()
    ra, _ = reference("reach_avoid")
    assert (ra[0] < 0).sum() < (reach[0] < 0).sum(), "the obstacles should cut the reach-avoid set"
    assert union_contains(REF.nodes, OBSTACLE_SPHERES, OBSTACLE_BOXES).sum() >= 10


@pytest.mark.parametrize("kind", KINDS)
def test_level_sets_equal_backward_induction(kind, device):
    """V(·, t) for every t equals the worst-case backward induction to 1e-5, including the
    nodes inside obstacles (finite: g > 0) and at the edges (inputs pushed out are inadmissible)."""
    solution = gbe.solve(level_problem(kind), device=device, keep="values")
    V, _ = reference(kind)
    for t in range(T + 1):
        assert_close(solution.value(t), V[t].reshape(9, 9))


# --- (ii) brute force over sequences ------------------------------------------------------------------

STARTS = [[0.0, 0.0], [8.0, 8.0], [3.0, 2.0], [4.0, 3.0], [6.0, 4.0], [2.0, 7.0], [8.0, 0.0], [5.0, 5.0],
          [1.0, 4.0], [7.0, 2.0]]


@pytest.mark.parametrize("kind", KINDS)
def test_brute_force_over_input_and_disturbance_sequences(kind, device):
    """From continuous starts (nodes), the minimax over every input and disturbance sequence of
    length 3 on the exact dynamics ((9·4)³ leaves, no grid; the state box [0, 8]² is the only
    constraint) equals the engine's V(x, 0) of the horizon-3 problem there."""
    horizon = 3
    solution = gbe.solve(level_problem(kind, horizon=horizon), device=device)
    v0 = solution.value(0).astype(np.float64)
    grid_ref, _ = reference(kind, horizon=horizon)
    exact = [brute_force_level_set(s, integrator_game, INPUTS, DISTURBANCE, horizon, kind, l, g,
                                   lower=[0.0, 0.0], upper=[8.0, 8.0]) for s in STARTS]
    assert np.isfinite(exact).all() and min(exact) < 0 < max(exact)
    for start, e in zip(STARTS, exact):
        i, j = REF.multi_index(start)
        assert e == pytest.approx(grid_ref[0][REF.index(start)], abs=1e-12)  # the two references agree
        assert v0[i, j] == pytest.approx(e, abs=1e-5 * max(1.0, abs(e))), f"{kind} from {start}"


# --- (iii) the reach set is min_time's arrival set -------------------------------------------------

def test_reach_set_equals_min_time_arrivals(device):
    """{V_reach(·, 0) < 0} = {min_time value < T + 1} for min_time solved with horizon T + 1:
    reach counts being strictly inside the target (l < 0) at any t = 0..T, terminal step
    included, while min_time's terminal step (t = T') does not count an arrival (V(·, T') = T'
    everywhere), so its horizon must be one more to count arrivals up to t = T. Without
    obstacles (min_time would treat them as hard) and with no dead ends, the admissible inputs
    are the same. With horizon T instead, arrivals at exactly T are missed: a smaller set."""
    target, _ = regions()
    reach = gbe.solve(level_problem("reach"), device=device)
    reached = reach.value(0) < 0

    def min_time(horizon):
        return gbe.Problem(grid=GRID, inputs=INPUTS, dynamics=dyn.linear(EYE, EYE, E=EYE), objective=obj.min_time(),
                           horizon=horizon, target=target, disturbance=gbe.Disturbance(DISTURBANCE, mode="worst"))

    arrives = gbe.solve(min_time(T + 1), device=device).value(0) < T + 1
    assert 10 <= reached.sum() < reached.size
    assert np.array_equal(reached, arrives)
    late = gbe.solve(min_time(T), device=device).value(0) < T
    assert (late <= reached).all() and late.sum() < reached.sum()
    # The same in the references.
    Vr, _ = reference("reach")
    in_target = lambda x, t: union_contains(x, TARGET_SPHERES, TARGET_BOXES)
    Vm, _ = backward_induction(REF, integrator_game, INPUTS, DISTURBANCE, T + 1, min_time_maps(in_target, T + 1))
    assert np.array_equal(Vr[0] < 0, reported_min_time(Vm, T + 1)[0] < T + 1)
    assert np.array_equal(reached.reshape(-1), Vr[0] < 0)


# --- (iv) the minimand and the safety filter ---------------------------------------------------------

def _filter_nodes(Q, level):
    """Nodes whose safe set {k : Q ≤ level} is a non-empty proper subset of the admissible
    inputs, with every finite Q at least 1e-4 from the level (the set is rounding-proof), some
    inputs inadmissible first."""
    picks = []
    for i in range(REF.size):
        q = Q[i]
        fin = np.isfinite(q)
        safe = q <= level
        if 0 < safe.sum() < fin.sum() and np.abs(q[fin] - level).min() > 1e-4:
            picks.append(i)
    picks.sort(key=lambda i: -int(np.isinf(Q[i]).sum()))
    return picks


@pytest.mark.parametrize("kind, t, level", [("reach_avoid", 0, 0.0), ("avoid", 0, 0.0), ("avoid", 2, 0.0),
                                            ("reach_avoid", 1, 0.3)])
def test_input_values_and_safe_inputs(kind, t, level, device):
    """input_values(x, t) is the minimand q(x, u_k) = max_d V(f(x, u_k, d), t+1) combined with l
    and g as in the step (+inf where u_k is inadmissible): equal to the reference's for every k,
    its min is V(x, t); safe_inputs(x, t, level) are the k with q ≤ level — the least
    restrictive safety filter, here a non-empty proper subset of the admissible inputs."""
    solution = gbe.solve(level_problem(kind), device=device)
    V, Q = reference(kind)
    nodes = _filter_nodes(Q[t], level)
    assert len(nodes) >= 3, "the test needs nodes where the filter removes some inputs"
    assert any(np.isinf(Q[t][i]).any() for i in nodes[:6])
    vt = solution.value(t).reshape(-1).astype(np.float64)
    for i in nodes[:6]:
        x = REF.nodes[i]
        q = np.asarray(solution.input_values(x, t=t), dtype=np.float64)
        assert q.shape == (len(INPUTS),)
        assert_close(q, Q[t][i])
        assert q.min() == pytest.approx(vt[i], abs=1e-6 * max(1.0, abs(vt[i])))
        assert q.min() == pytest.approx(V[t][i], abs=1e-5 * max(1.0, abs(V[t][i])))
        safe = np.sort(np.asarray(solution.safe_inputs(x, t=t, level=level)).astype(np.int64))
        assert np.array_equal(safe, np.flatnonzero(Q[t][i] <= level)), f"{kind} at {x.tolist()}, t={t}"
