"""The per-layer sphere lists of a CPU cull (gbe_warp/layer_lists.py): the same V and policy bit
for bit as scanning every sphere, lists that hold every sphere the kernels' tests could accept,
and only where they are exact as built."""

import numpy as np
import pytest

import gbe_warp as gbe
import gbe_warp.layer_lists as layer_lists
import gbe_warp.sweep as sweep_module
from gbe_warp.plan import ObstacleTest, plan_step

from test_plans import PROBLEMS


def _moving_spheres():
    """test_plans' point mass (its cull + stencil kernel) among five moving spheres, one of them
    grazing layer boundaries, one leaving the grid, one testing axis 0 alone."""
    problem = PROBLEMS["point_mass"]()[0]
    # A finer grid (the same kernels): spheres a few cells wide, so that a next state inside one
    # can read values from outside it — the candidate lists then decide inputs (on test_plans'
    # 7 × 6 × 7 grid, empty candidate lists gave the same V).
    problem = problem.replace(grid=gbe.Grid(lower=[-1, -1, -1], upper=[1, 1, 1], points=[13, 12, 13],
                                            periodic=[False, True, False], clamped=[True, False, False]))
    spheres = (gbe.Sphere([0.2, 0.1, 0.0], 0.35, velocity=[0.1, 0.0, -0.05]),
               gbe.Sphere([-0.6, -0.5, 0.4], 1 / 3, velocity=[0.0, 0.05, 0.0]),
               gbe.Sphere([0.9, 0.6, -0.7], 0.2, velocity=[-0.2, 0.0, 0.1]),
               gbe.Sphere([-1.1, 0.0, 0.0], 0.25, velocity=[-0.1, 0.0, 0.0]),
               gbe.Sphere([0.75], 0.1, velocity=[-0.05]))  # a slab of axis 0: it tests no other axis
    return problem.replace(obstacles=gbe.Region(spheres=spheres), horizon=6)


def _nudged_spheres(problem=None):
    """`_moving_spheres` with every sphere moved and grown off the lattice. Its nodes and next
    states lie on sphere surfaces (at t = 3 the axis-0 slab's face is the layer x = 0.75 − 3 · 0.05
    − 0.1 = 0.5; x + u lands on the first two spheres' surfaces at several steps), where float32
    rounding — an FMA on a GPU — decides inside or out: a GPU-vs-CPU comparison needs these."""
    problem = problem or _moving_spheres()
    return _moved(problem, 0.0123, 0.0071)


def _moved(problem, center: float, radius: float):
    return problem.replace(obstacles=gbe.Region(spheres=tuple(
        gbe.Sphere(np.asarray(s.center) + center, s.radius + radius, velocity=s.velocity)
        for s in problem.obstacles.spheres)))


def nearest_surface(problem) -> float:
    """The smallest distance from a node or a next state (wrapped on the periodic axis, clamped
    on the clamped one) to a sphere's surface at any step."""
    from gbe_warp.dynamics import evaluate

    grid, nodes, inputs = problem.grid, problem.grid.nodes(), problem.inputs
    following = evaluate(problem.dynamics, np.repeat(nodes, len(inputs), 0), np.tile(inputs, (len(nodes), 1)))
    lower, upper = np.asarray(grid.lower), np.asarray(grid.upper)
    periodic, clamped = np.asarray(grid.periodic, bool), np.asarray(grid.clamped, bool)
    wrapped = lower + np.mod(following - lower, upper - lower)
    following = np.where(periodic, wrapped, np.where(clamped, np.clip(following, lower, upper), following))
    points = np.concatenate([nodes, following])
    gaps = []
    for sphere in problem.obstacles.spheres:
        axes = len(sphere.center)
        for t in range(problem.horizon + 1):
            center = np.asarray(sphere.center) + t * np.asarray(sphere.velocity)
            gaps.append(np.abs(np.linalg.norm(points[:, :axes] - center, axis=1) - sphere.radius).min())
    return float(min(gaps))


def test_the_nudged_spheres_are_far_from_every_tie():
    """The premise of test_cuda.py's GPU-vs-CPU check of the lists: moving every sphere by 10⁻⁶
    (far more than float32 rounding of c + v·t) changes nothing on the nudged spheres, while on
    `_moving_spheres` it flips the 142 nodes of the slab's face at t = 3 that run 8's GPU saw
    differ (and the values reached through them, by up to 8 %)."""
    original = _moving_spheres()
    nudged = _nudged_spheres(original)
    assert nearest_surface(original) < 1e-12 and nearest_surface(nudged) > 1e-5
    for problem, flips in ((original, 142), (nudged, 0)):
        base = gbe.solve(problem, device="cpu", keep="values", threads=1)
        moved = gbe.solve(_moved(problem, -1e-6, 0.0), device="cpu", keep="values", threads=1, plan=base.plan)
        changed = sum(int(np.sum(np.isinf(moved.value(t)) != np.isinf(base.value(t))))
                      for t in range(problem.horizon + 1))
        assert changed == flips
        if not flips:
            for t in range(problem.horizon + 1):
                assert np.array_equal(moved.value(t), base.value(t)), t


@pytest.mark.parametrize("held", [True, False])
def test_listed_spheres_give_the_full_scan_bit_for_bit(monkeypatch, held):
    """Every step's lists built before the sweep (`held`), or one block refilled before each
    step (where they would not fit): both give the full scan's V and policy."""
    problem = _moving_spheres()
    plan = plan_step(problem, "cpu")
    assert plan.obstacles is ObstacleTest.CULL and layer_lists.layer_lists_apply(problem, plan, "cpu", None)
    if not held:
        monkeypatch.setattr(layer_lists, "WHOLE_SWEEP_BYTES", 0)
    blocks = []
    real_fill = layer_lists.LayerLists._fill_block
    monkeypatch.setattr(layer_lists.LayerLists, "_fill_block",
                        lambda self, block, t: (blocks.append(t), real_fill(self, block, t)))
    listed = gbe.solve(problem, device="cpu", keep="values", threads=1)
    steps = list(range(problem.horizon))
    assert blocks == (steps if held else steps[::-1])  # every step's lists were built
    monkeypatch.setattr(sweep_module, "layer_lists_apply", lambda *args: False)
    scanned = gbe.solve(problem, device="cpu", keep="values", threads=1)
    for t in range(problem.horizon + 1):
        assert np.array_equal(listed.value(t), scanned.value(t)), t
    assert np.array_equal(listed.policy(0), scanned.policy(0))
    assert np.isfinite(listed.value(0)).any() and not np.isfinite(listed.value(0)).all()


def test_the_lists_hold_every_sphere_that_can_touch_a_layer():
    """Against float64 geometry: a sphere meeting a layer's nodes at t, or the range of their
    next states at t + 1, is listed for that layer in step t's rows, in row order."""
    problem = _moving_spheres()
    plan = plan_step(problem, "cpu")
    from gbe_warp.args import axis_tables_args

    tables = axis_tables_args(problem, plan, "cpu")
    lists = layer_lists.LayerLists(problem, tables, "cpu")
    assert lists.stride == 2 * lists.layers and lists.steps == problem.horizon
    steps = problem.inputs[:, 0]
    x0 = problem.grid.axis(0)
    lists.next_low, lists.next_high = x0 + steps.min(), x0 + steps.max()  # the integrator's axis-0 range
    lists.fill_held()
    out = lists.array.numpy()
    spheres = problem.obstacles.spheres
    kept_somewhere = 0
    for t in range(problem.horizon):
        for half, (time, low, high) in enumerate(((t, x0, x0), (t + 1, lists.next_low, lists.next_high))):
            for j in range(lists.layers):
                row = t * lists.stride + half * lists.layers + j
                count, rows = out[row, 0], out[row, 1:]
                listed = list(rows[:count])
                assert listed == sorted(listed)
                for r, s in enumerate(spheres):
                    c = s.center[0] + time * s.velocity[0]
                    if abs(np.clip(c, low[j], high[j]) - c) <= s.radius:
                        assert r in listed, (t, half, j, r)
                kept_somewhere += count
    possible = 2 * problem.horizon * lists.layers * len(spheres)
    assert 0 < kept_somewhere < possible / 2  # the lists leave out the far spheres


def test_the_row_lists_hold_every_sphere_that_can_touch_a_row(monkeypatch):
    """Against float64 geometry: a sphere holding a node of an (axis-0, axis-1) row at t, or
    meeting the box of the row's next states at t + 1, is in step t's row list, which is in row
    order and a part of its layer's list; far spheres are left out."""
    problem = _moving_spheres()
    plan = plan_step(problem, "cpu")
    assert layer_lists.row_lists_apply(problem, plan)
    seen = {}
    real_step = sweep_module.Sweep.step

    def step(self, t, *args, **kwargs):
        real_step(self, t, *args, **kwargs)
        seen[t] = (self.tables.row_listed.numpy().copy(), self.tables.listed.numpy().copy(),
                   self.tables.row_lists, self.tables.layers, self.tables.list_stride)

    monkeypatch.setattr(sweep_module.Sweep, "step", step)
    gbe.solve(problem, device="cpu", keep="final", threads=1)
    assert sorted(seen) == list(range(problem.horizon))
    grid, spheres = problem.grid, problem.obstacles.spheres
    x0, x1 = grid.axis(0), grid.axis(1)
    u = problem.inputs
    kept, possible = 0, 0
    for t, (rows_out, layers_out, R, L, stride) in seen.items():
        assert R == grid.points[0] * grid.points[1]
        for half in (0, 1):
            time = t + half
            for j0 in range(grid.points[0]):
                layer = layers_out[t * stride + half * L + j0]
                for j1 in range(grid.points[1]):
                    entry = rows_out[half * R + j0 * grid.points[1] + j1]
                    listed = list(entry[1:1 + entry[0]])
                    assert listed == sorted(listed) and set(listed) <= set(layer[1:1 + layer[0]])
                    node = np.array([x0[j0], x1[j1], grid.lower[2]])
                    ahead = grid.wrap(node + u)[:, :2] if half else node[None, :2]  # clamped, periodic
                    lo, hi = ahead.min(axis=0), ahead.max(axis=0)
                    for r, s in enumerate(spheres):
                        c = (np.asarray(s.center, dtype=np.float64) + time * np.asarray(s.velocity))[:2]
                        near = np.clip(c, lo[:len(c)], hi[:len(c)])
                        if np.sum((near - c) ** 2) < s.radius ** 2:
                            assert r in listed, (t, half, j0, j1, r)
                    kept += len(listed)
                    possible += len(spheres)
    assert 0 < kept < possible / 3  # the rows leave out most spheres


def test_the_lists_apply_only_where_built_exact():
    problem = _moving_spheres()
    plan = plan_step(problem, "cpu")
    assert layer_lists.layer_lists_apply(problem, plan, "cpu", None)
    assert not layer_lists.layer_lists_apply(problem, plan, "cpu", window=object())  # a slab
    with_box = problem.replace(obstacles=gbe.Region(spheres=problem.obstacles.spheres,
                                                    boxes=(gbe.Box([-0.8, 0.3], [-0.3, 0.9]),)))
    assert not layer_lists.layer_lists_apply(with_box, plan_step(with_box, "cpu", obstacles="cull"), "cpu", None)
    one = problem.replace(obstacles=gbe.Region(spheres=problem.obstacles.spheres[:1]))
    assert not layer_lists.layer_lists_apply(one, plan_step(one, "cpu"), "cpu", None)
    each = plan_step(problem, "cpu", obstacles="each")
    assert not layer_lists.layer_lists_apply(problem, each, "cpu", None)



def test_a_gpu_takes_the_lists_only_when_every_step_is_held(monkeypatch):
    """A GPU cannot refill the lists between the steps of a captured graph: it takes them when
    every step's fit at once, or for static spheres (one block), and scans every sphere else."""
    problem = _moving_spheres()
    split = plan_step(problem, "cpu", input_blocks=2)  # a GPU's plan for this grid is split
    assert split.split and layer_lists.lists_fit(problem, split, True, None)
    monkeypatch.setattr(layer_lists, "WHOLE_SWEEP_BYTES", 0)
    assert not layer_lists.lists_fit(problem, split, True, None)
    assert layer_lists.lists_fit(problem, split, False, None)  # the CPU refills one block a step
    static = problem.replace(obstacles=gbe.Region(spheres=tuple(
        gbe.Sphere(s.center, s.radius) for s in problem.obstacles.spheres)))
    assert layer_lists.lists_fit(static, plan_step(static, "cpu", obstacles="cull", input_blocks=2), True, None)


def test_listed_spheres_in_a_split_step_give_the_full_scan_bit_for_bit(monkeypatch):
    """The GPU's split plan (each block of inputs culls against its own box) with the lists."""
    problem = _moving_spheres()
    plan = plan_step(problem, "cpu", input_blocks=2)
    blocks = []
    real_fill = layer_lists.LayerLists._fill_block
    monkeypatch.setattr(layer_lists.LayerLists, "_fill_block",
                        lambda self, block, t: (blocks.append(t), real_fill(self, block, t)))
    listed = gbe.solve(problem, device="cpu", keep="values", plan=plan)
    assert plan.split and blocks == list(range(problem.horizon))
    monkeypatch.setattr(sweep_module, "layer_lists_apply", lambda *args: False)
    scanned = gbe.solve(problem, device="cpu", keep="values", plan=plan)
    for t in range(problem.horizon + 1):
        assert np.array_equal(listed.value(t), scanned.value(t)), t
    assert np.array_equal(listed.policy(0), scanned.policy(0))


@pytest.mark.parametrize("threads", [2, 3])
def test_listed_spheres_over_threads(threads):
    problem = _moving_spheres()
    one = gbe.solve(problem, device="cpu", keep="final", threads=1)
    many = gbe.solve(problem, device="cpu", keep="final", threads=threads)
    assert np.array_equal(one.value(0), many.value(0))


def test_listed_static_spheres_give_the_full_scan_bit_for_bit(monkeypatch):
    """Static spheres: one block of lists serves every step (list_stride 0)."""
    moving = _moving_spheres()
    problem = moving.replace(obstacles=gbe.Region(spheres=tuple(
        gbe.Sphere(s.center, s.radius) for s in moving.obstacles.spheres)))
    plan = plan_step(problem, "cpu", obstacles="cull")
    assert layer_lists.layer_lists_apply(problem, plan, "cpu", None)
    listed = gbe.solve(problem, device="cpu", keep="values", plan=plan, threads=1)
    monkeypatch.setattr(sweep_module, "layer_lists_apply", lambda *args: False)
    scanned = gbe.solve(problem, device="cpu", keep="values", plan=plan, threads=1)
    for t in range(problem.horizon + 1):
        assert np.array_equal(listed.value(t), scanned.value(t)), t


def test_the_memory_plan_counts_the_lists():
    """The solve's memory plan counts the bytes the lists allocate: every step's, one block, and the
    row lists' block."""
    problem = _moving_spheres()
    plan = plan_step(problem, "cpu")
    from gbe_warp.args import axis_tables_args

    for p in (problem, problem.replace(obstacles=gbe.Region(spheres=tuple(
            gbe.Sphere(s.center, s.radius) for s in problem.obstacles.spheres)))):
        rows = layer_lists.row_lists_apply(p, plan)
        assert rows  # the stencil's cull on 3 axes
        lists = layer_lists.LayerLists(p, axis_tables_args(p, plan, "cpu"), "cpu", rows)
        assert layer_lists.lists_bytes(p, plan) == lists.array.numpy().nbytes + lists.row_array.numpy().nbytes > 0
    assert layer_lists.lists_bytes(problem, plan_step(problem, "cpu", obstacles="each")) == 0
