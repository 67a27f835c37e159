"""The stencil interpolation (kernels/stencil.py): where it runs, where it hands over to the layer
cache, and its 2-D and 3-D passes against the float64 reference.

Whether the stencil or its fallback computed a node is told apart by float rounding: both read
the same V(·, T) at step T − 1, the layer cache's sums are bit-identical to the layer-cache
plan's, and the stencil's (another order of the same sums) differ from them at some nodes."""

import numpy as np
import pytest
from _reference import integrator_model, solve_reference
from gbe_warp.kernels.stencil import WINDOW
from test_plans import _point_mass
from test_solver import assert_values_close

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj
from gbe_warp.plan import (
    Interpolation,
    ObstacleTest,
    interpolations,
    plan_step,
    stencil_fits,
)


def _plane(step: float = 0.3):
    """A 2-D integrator, periodic on axis 1 (the seam's windows wrap: the layer cache), a disc."""
    grid = gbe.Grid(lower=[-1, -1], upper=[1, 1], points=[7, 8], periodic=[False, True])
    return gbe.Problem(grid=grid, inputs=gbe.input_grid([-step, -0.2], [step, 0.2], [4, 5]),
                       dynamics=dyn.integrator(2), horizon=3,
                       objective=obj.additive(step_cost=0.1, state_weight=[1.0, 0.7], terminal_weight=1.5,
                                              reference=[0.2, -0.1]),
                       obstacles=gbe.Region(spheres=(gbe.Sphere([0.1, 0.3], 0.3),)))


def _window_fits(problem) -> np.ndarray:
    """Per node (flat), whether the cells its next states read span at most WINDOW cells on every
    axis — where the stencil runs — from the float64 next states (the test grids keep them away
    from cell boundaries, so float32 rounding cannot change a cell)."""
    grid = problem.grid
    fits_axes = []
    for a in range(grid.ndim):
        p, spacing = grid.points[a], grid.spacing[a]
        fits = np.zeros(p, dtype=bool)
        for j in range(p):
            cells = []
            for u in np.unique(problem.inputs[:, a]):
                y = np.zeros(grid.ndim)
                y[a] = grid.lower[a] + j * spacing + u
                s = (grid.wrap(y)[a] - grid.lower[a]) / spacing
                if not grid.periodic[a] and not -1e-4 <= s <= p - 1 + 1e-4:
                    continue  # leaves the grid
                low, f = int(np.floor(s)), s - np.floor(s)
                if f < 1e-4:
                    f = 0.0
                elif f > 1 - 1e-4:
                    low, f = low + 1, 0.0
                if grid.periodic[a]:
                    low, high = low % p, (low + 1) % p
                else:
                    low, f = (p - 2, 1.0) if low >= p - 1 else (low, f)
                    high = low + 1
                cells += ([low] if f < 1 else []) + ([high] if f > 0 else [])
            fits[j] = bool(cells) and max(cells) - min(cells) + 1 <= WINDOW
        fits_axes.append(fits)
    mesh = np.meshgrid(*fits_axes, indexing="ij")
    return np.logical_and.reduce([m.reshape(-1) for m in mesh])


def _values(problem, interpolation, device, obstacles=None):
    plan = plan_step(problem, device, interpolation=interpolation, obstacles=obstacles)
    solution = gbe.solve(problem, device=device, keep="values", plan=plan)
    assert solution.plan.interpolation is Interpolation(interpolation)
    return [np.asarray(solution.value(t)).ravel() for t in range(problem.horizon + 1)]


@pytest.mark.parametrize("build, obstacles", [(lambda: _point_mass()[0], "mask"), (_plane, "cull")],
                         ids=["3d", "2d"])
def test_the_stencil_runs_where_the_window_fits_and_hands_over_elsewhere(build, obstacles, device):
    """Backwards from T, while both plans read the same V(·, t + 1) bit for bit: at nodes whose
    window is too wide V(·, t) is the layer cache's bit for bit; the first step whose V differs
    differs at nodes where the window fits (the stencil ran there: its sums in another order)."""
    problem = build()
    assert stencil_fits(problem, tuple(range(problem.state_dim)))
    fits = _window_fits(problem)
    assert 0.3 < fits.mean() < 1.0  # both paths are taken
    stencil = _values(problem, "stencil", device, obstacles)
    layers = _values(problem, "layers", device, obstacles)
    differs = np.zeros(fits.shape, dtype=bool)
    for t in range(problem.horizon - 1, -1, -1):
        assert np.array_equal(stencil[t + 1], layers[t + 1])
        assert np.array_equal(np.isfinite(stencil[t]), np.isfinite(layers[t]))
        assert np.array_equal(stencil[t][~fits], layers[t][~fits])
        differs = stencil[t] != layers[t]
        if differs.any():
            break
    assert differs.any()
    finite = np.isfinite(layers[t])
    assert np.allclose(stencil[t][finite], layers[t][finite], rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("step", [0.3, 0.62], ids=["window-fits", "window-too-wide"])
def test_the_2d_stencil_matches_the_float64_reference(step, device):
    """Values at every t and the policy where the minimiser is unique; at 0.62 (almost two cells
    a step on axis 0) the windows fit only at the grid's edges: the layer cache almost everywhere."""
    problem = _plane(step)
    ref, ref_policy, gaps = solve_reference(problem, integrator_model, gaps=True)
    solution = gbe.solve(problem, device=device, keep="policy",
                         plan=plan_step(problem, device, interpolation="stencil", obstacles="cull"))
    assert solution.plan.input_points == (4, 5) and solution.plan.obstacles is ObstacleTest.CULL
    values = gbe.solve(problem, device=device, keep="values", plan=solution.plan)
    for t in range(problem.horizon + 1):
        assert_values_close(values.value(t), ref[t])
    compared = 0
    for t in range(problem.horizon):
        p = solution.policy(t).astype(np.int64)
        p[p == solution.plan.policy.no_input] = -1
        unique = gaps[t] > 1e-4 * np.maximum(1.0, np.abs(np.where(np.isfinite(ref[t]), ref[t], 0.0)))
        assert np.array_equal(p[unique], ref_policy[t][unique]), t
        compared += int(unique.sum())
    assert compared > 0.3 * ref_policy.size
    assert (_window_fits(problem).mean() > 0.5) == (step < 0.5)


def test_the_stencil_is_the_cpu_default_where_it_fits_and_never_split():
    point_mass = _point_mass()[0]
    plan = plan_step(point_mass, "cpu")
    assert plan.interpolation is Interpolation.STENCIL and plan.input_points == (3, 3, 3)
    assert plan.for_rollout().interpolation is Interpolation.LAYERS and plan.for_rollout().input_points == ()
    on_gpu = plan_step(point_mass, "cuda:0")  # the stencil ran 3.3x slower than the layer cache there (run 13)
    assert on_gpu.interpolation is Interpolation.PASSES and on_gpu.pass_levels  # with the mask: the passes
    with pytest.raises(gbe.ProblemError, match="plan.input_blocks"):
        plan_step(point_mass, "cpu", interpolation="stencil", input_blocks=2)
    # Inputs that are not a Cartesian grid, or too many values an axis, or a state axis no input
    # drives alone: no stencil.
    listed = point_mass.replace(inputs=point_mass.inputs[::-1].copy())
    assert Interpolation.STENCIL not in interpolations(listed, ObstacleTest.MASK, (0, 1, 2))
    many = point_mass.replace(inputs=gbe.input_grid([-0.3] * 3, [0.3] * 3, [3, 9, 3]))
    assert plan_step(many, "cpu").interpolation is Interpolation.LAYERS
    with pytest.raises(gbe.ProblemError, match="plan.interpolation"):
        plan_step(many, "cpu", interpolation="stencil")
    A, B = np.eye(2), np.array([[0.3, 0.0], [0.1, 0.3]])
    coupled = gbe.Problem(grid=_plane().grid, inputs=_plane().inputs, dynamics=dyn.linear(A, B), horizon=2,
                          objective=obj.additive(step_cost=0.1))
    assert not stencil_fits(coupled, tuple(range(2)))


def _cull_against_each(problem, far_away, device):
    """V at every t from the stencil with the cull (per-axis shares where the candidates allow)
    and with every next state tested: bit for bit, and the obstacles change V (against the same
    shapes `far_away`, off the grid: the same kernels)."""
    cull = _values(problem, "stencil", device, "cull")
    each = _values(problem, "stencil", device, "each")
    free = _values(problem.replace(obstacles=far_away), "stencil", device, "cull")
    for t in range(problem.horizon + 1):
        assert np.array_equal(cull[t], each[t], equal_nan=True), t
    assert any(not np.array_equal(cull[t], free[t]) for t in range(problem.horizon))


def test_the_stencils_cull_tests_next_states_from_per_axis_shares_bit_for_bit(device):
    """Moving spheres and boxes (obstacle_tests.AxisShares: a sphere's squared distance and a
    box's slabs summed per axis, in the shapes' own order) decide every input as the per-input
    test does; next states on a sphere's surface and on a box's faces (x ± 0.3 on these axes)."""
    problem = _point_mass()[0]

    def obstacles(shift):
        return gbe.Region(
            spheres=(gbe.Sphere([shift, 0.2, 1 / 3], 0.3, velocity=[0.05, 0.0, -0.05]),
                     gbe.Sphere([shift - 2 / 3, -0.6, 0.0], 0.45),
                     gbe.Sphere([shift + 0.5, 0.5], 0.3, velocity=[0.0, 0.1])),
            boxes=(gbe.Box([shift - 0.7, 0.2, -1 / 3], [shift + 0.3, 0.6, 0.3], velocity=[0.1, 0.0, 0.0]),
                   gbe.Box([shift + 1 / 3 + 0.3, -1.0], [shift + 1.0, -0.2])))

    _cull_against_each(problem.replace(obstacles=obstacles(0.0)), obstacles(10.0), device)


def test_the_stencils_cull_falls_back_to_each_next_state_where_a_candidate_has_no_shares(device):
    """A polygon among a node's candidates (no per-axis test): that node's inputs are tested one
    by one; the disc's nodes elsewhere still take the shares."""
    problem = _plane()

    def obstacles(shift):
        polygon = gbe.Polygon(points=((shift - 0.9, -0.9), (shift - 0.1, -0.8), (shift - 0.5, 0.1)))
        return gbe.Region(spheres=(gbe.Sphere([shift + 0.1, 0.3], 0.3),), polygons=(polygon,))

    _cull_against_each(problem.replace(obstacles=obstacles(0.0)), obstacles(10.0), device)


def test_the_stencils_mask_rows_that_go_on_in_the_next_word_read_both_words(device):
    """7 × 7 inputs: the mask's rows of 7 (the fastest input axis) start at k = 28 in one 32-bit
    word and end in the next. V from the stencil with the mask is the stencil with every next
    state tested, bit for bit, at every t — at nodes where input 31 is admissible and one of 32-34
    is not (where a sign-filled shift of the first word would wrongly admit the second's)."""
    grid = gbe.Grid(lower=[-1, -1], upper=[1, 1], points=[12, 13])
    discs = (gbe.Sphere([0.15, 0.25], 0.3), gbe.Sphere([-0.55, -0.45], 0.25), gbe.Sphere([0.6, -0.5], 0.2))
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.15, -0.15], [0.15, 0.15], [7, 7]),
                          dynamics=dyn.integrator(2), horizon=4,
                          objective=obj.additive(step_cost=0.1, state_weight=[1.0, 0.7], terminal_weight=1.5,
                                                 reference=[0.8, 0.7]),
                          obstacles=gbe.Region(spheres=discs))
    nodes = grid.nodes()

    def inside(y):
        return np.any([((y - d.center) ** 2).sum(-1) < d.radius ** 2 for d in discs], axis=0)

    free_node = ~inside(nodes)
    blocked = np.stack([inside(nodes + u) for u in problem.inputs], axis=1)  # (node, input)
    straddling = free_node & ~blocked[:, 31] & blocked[:, 32:35].any(axis=1)
    assert straddling.sum() >= 3  # the case is there
    masked = _values(problem, "stencil", device, "mask")
    plan = plan_step(problem, device, interpolation="stencil", obstacles="mask")
    assert plan.obstacles is ObstacleTest.MASK and plan.input_points == (7, 7)
    each = _values(problem, "stencil", device, "each")
    for t in range(problem.horizon + 1):
        assert np.array_equal(masked[t], each[t], equal_nan=True), t


@pytest.mark.parametrize("case", ["spheres-and-boxes", "polygon", "too-many-candidates"])
def test_the_stencils_mask_is_built_from_per_axis_shares_bit_for_bit(case):
    """The stencil's mask (kernels/tables.py with `input_points`) takes each node's candidates
    from the axis ranges and every input's bit from their per-axis shares; it is the full test's
    mask (f and the shape test at every input) bit for bit — next states on a sphere's surface and
    a box's faces, a polygon among the candidates (no shares: that node's inputs tested one by
    one), more candidates than the list holds — in a CPU thread's words and a GPU thread's word."""
    from gbe_warp import sweep as sweep_module
    from gbe_warp.kernels.tables import build_feasible_mask_kernel
    from gbe_warp.memory import plan_memory

    if case == "polygon":
        problem = _plane().replace(obstacles=gbe.Region(
            spheres=(gbe.Sphere([0.1, 0.3], 0.3),),
            polygons=(gbe.Polygon(points=((-0.9, -0.9), (-0.1, -0.8), (-0.5, 0.1))),)))
    else:
        problem = _point_mass()[0].replace(grid=gbe.Grid(lower=[-1] * 3, upper=[1] * 3, points=[7, 6, 7],
                                                         periodic=[False, True, False], clamped=[True, False, False]),
                                           inputs=gbe.input_grid([-0.3] * 3, [0.3] * 3, [3, 4, 5]))
        if case == "spheres-and-boxes":
            problem = problem.replace(obstacles=gbe.Region(
                spheres=(gbe.Sphere([0.0, 0.2, 1 / 3], 0.3), gbe.Sphere([-2 / 3, -0.6, 0.0], 0.45)),
                boxes=(gbe.Box([-0.7, 0.2, -1 / 3], [0.3, 0.6, 0.3]), gbe.Box([1 / 3 + 0.3, -1.0], [1.0, -0.2]))))
        else:
            problem = problem.replace(obstacles=gbe.Region(spheres=tuple(
                gbe.Sphere([0.12 * i - 0.6, 0.05 * i - 0.3, 0.0], 0.25) for i in range(11))))
    plan = plan_step(problem, "cpu", interpolation="stencil", obstacles="mask")
    assert plan.input_points and plan.obstacles is ObstacleTest.MASK
    memory = plan_memory(problem, 1 << 30, "final", None, "cpu", 0)

    def mask(input_points, a_word_a_thread):
        sweep = sweep_module.Sweep(problem, "cpu", plan, memory, threads=1)
        assert sweep.mask_kernel is build_feasible_mask_kernel(problem.state_dim, problem.input_dim,
                                                               problem.dynamics.func, False, plan.input_points)
        sweep.mask_kernel = build_feasible_mask_kernel(problem.state_dim, problem.input_dim, problem.dynamics.func,
                                                       False, input_points)
        if a_word_a_thread:  # a GPU's launch: a thread a (node, word), on this CPU
            sweep.mask_words_a_thread = 1
        sweep.prepare()
        return sweep.tables.feasible.numpy(), sweep.tables.blocked.numpy()

    every = mask((), False)
    bits = np.unpackbits(every[0].view(np.uint8)).reshape(-1)
    assert 0.05 < bits.mean() < 0.95 and every[1].any()  # some (node, input) pairs blocked, some nodes inside
    for a_word_a_thread in (False, True):
        shared = mask(plan.input_points, a_word_a_thread)
        assert np.array_equal(shared[0], every[0]) and np.array_equal(shared[1], every[1])
