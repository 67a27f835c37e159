"""The block passes (kernels/passes.py, gbe_warp/block_passes.py): what tests/test_plans.py's
float64 comparison cannot see — moves off the grid that would look attractive, exact ties, an f
that reads t — and the blocks' hints, the plan's rules and the fallbacks."""

import numpy as np
import pytest
import warp as wp

import gbe_warp as gbe
from gbe_warp import dynamics as dyn
from gbe_warp import objectives as obj
from gbe_warp.errors import ProblemError
from gbe_warp.plan import Interpolation, ObstacleTest

from _reference import integrator_model, linear_model, solve_reference
from test_solver import assert_values_close


def _passes(problem, device, **overrides):
    plan = gbe.plan_step(problem, device, interpolation="passes", **overrides)
    assert plan.interpolation is Interpolation.PASSES
    return plan


def test_a_move_off_the_grid_is_no_input(device):
    """The target lies at the low end of axis 0; from the high end a move off the grid would read
    the low end's cells if the passes did not drop it (the value would be 1, not the reference's)."""
    grid = gbe.Grid([0, 0], [1, 1], [6, 5])
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.3, -0.2], [0.3, 0.2], [3, 3]),
                          dynamics=dyn.integrator(2), objective=obj.min_time(), horizon=6,
                          target=gbe.Region(boxes=(gbe.Box([-0.1, -0.1], [0.05, 1.1]),)))
    ref, ref_policy = solve_reference(problem, integrator_model)
    solution = gbe.solve(problem, device=device, keep="values", plan=_passes(problem, device))
    for t in range(problem.horizon + 1):
        assert_values_close(solution.value(t), ref[t])
    assert ref[0][-1, 2] > 4  # the high end is several steps away, not the one a move off the grid would claim


def test_ties_go_to_the_lowest_input_index(device):
    """A step cost alone and V(·, T) = 0: every admissible input ties exactly, so the policy is the
    lowest admissible index at every node and step — the reference's, and the blend's."""
    A, B = np.diag([1.0, 0.95]), np.diag([0.2, 0.25])
    problem = gbe.Problem(grid=gbe.Grid([-1, -1], [1, 1], [7, 9]), inputs=gbe.input_grid([-1, -1], [1, 1], [3, 5]),
                          dynamics=dyn.linear(A, B), objective=obj.additive(step_cost=1.0), horizon=3)
    _, ref_policy = solve_reference(problem, linear_model(np.float32(A), np.float32(B)))
    passes = gbe.solve(problem, device=device, keep="policy", plan=_passes(problem, device))
    blend = gbe.solve(problem, device=device, keep="policy", plan=gbe.plan_step(problem, device,
                                                                                interpolation="blend"))
    for t in range(problem.horizon):
        p = passes.policy(t).astype(np.int64)
        assert np.array_equal(p, blend.policy(t).astype(np.int64))
        p[p == passes.plan.policy.no_input] = -1
        assert np.array_equal(p, ref_policy[t])
        assert len(np.unique(p)) > 3  # the edges' lowest admissible inputs differ: the check compares


@wp.func
def _drifting(x: wp.vec2, u: wp.vec2, t: int, params: wp.array(dtype=wp.float32)) -> wp.vec2:
    return wp.vec2(x[0] + params[0] * u[0] * (1.0 + 0.5 * float(t)), 0.9 * x[1] + params[1] * u[1])


def test_an_f_that_reads_t_gets_its_tables_every_step(device):
    """The cells of a time-varying f are tabulated again before each step (a table built once would
    move the first axis by the last step's amount)."""
    dynamics = dyn.custom(_drifting, 2, 2, params=(0.1, 0.2), name="drifting", blocks=((0,), (1,)),
                          block_inputs=(0, 1))
    problem = gbe.Problem(grid=gbe.Grid([-1, -1], [1, 1], [9, 8]), inputs=gbe.input_grid([-1, -1], [1, 1], [3, 3]),
                          dynamics=dynamics, objective=obj.additive(step_cost=0.1, state_weight=[1.0, 0.5]),
                          horizon=4, obstacles=gbe.Region(spheres=(gbe.Sphere([0.3, 0.2], 0.25),)))
    model = lambda x, u, t: np.stack([x[:, 0] + np.float32(0.1) * u[:, 0] * (1.0 + 0.5 * t),  # noqa: E731
                                      0.9 * x[:, 1] + np.float32(0.2) * u[:, 1]], axis=1)
    ref, _ = solve_reference(problem, model)
    plan = gbe.plan_step(problem, device)
    assert plan.interpolation is Interpolation.PASSES  # the blend's place: nothing else fits a custom f
    solution = gbe.solve(problem, device=device, keep="values", plan=plan)
    for t in range(problem.horizon + 1):
        assert_values_close(solution.value(t), ref[t])
    start = np.array([0.6, -0.5])
    trajectory = solution.rollout([start])[0]  # the rollout re-optimises with the blend (plan.for_rollout)
    assert np.array_equal(trajectory.states[0], start.astype(np.float32)) and trajectory.states.shape[0] > 1


def test_linear_maps_find_their_blocks():
    """A's coupled axes form a block with the one column of B its rows read; two columns in one
    block, or one column in two blocks, is no block structure."""
    dt = 0.1
    A = np.block([[np.eye(2), dt * np.eye(2)], [np.zeros((2, 2)), np.eye(2)]])
    B = np.vstack([0.5 * dt * dt * np.eye(2), dt * np.eye(2)])
    d = dyn.linear(A, B)
    assert d.blocks == ((0, 2), (1, 3)) and d.block_inputs == (0, 1)
    assert dyn.linear(np.diag([0.9, 1.0, 1.1]), np.array([[0.0], [0.3], [0.0]])).block_inputs == (-1, 0, -1)
    assert dyn.linear(A, np.vstack([np.ones((2, 2)), np.eye(2)])).blocks == ()
    assert dyn.linear(np.eye(2), np.array([[1.0], [1.0]])).blocks == ()
    assert dyn.double_integrator(3).blocks == ((0, 3), (1, 4), (2, 5))
    assert dyn.integrator(3).blocks == ((0,), (1,), (2,))
    assert dyn.dubins(0.3, 0.5).blocks == ()


@pytest.mark.parametrize("blocks, inputs, key", [
    (((0,), (0, 1)), (0, 1), "dynamics.blocks"),       # an axis twice
    (((0,),), (0,), "dynamics.blocks"),                # an axis missing
    (((0,), (1,)), (0,), "dynamics.block_inputs"),     # one entry short
    (((0,), (1,)), (1, 1), "dynamics.block_inputs"),   # one input driving two blocks
    (((0,), (1,)), (0, 2), "dynamics.block_inputs"),   # no such input
    ((), (0,), "dynamics.block_inputs"),               # inputs without blocks
    (((0, "a"), (1,)), (0, 1), "dynamics.blocks"),     # not an axis number
    (5, (0,), "dynamics.blocks"),                      # not a list of blocks
    (((0,), (1.5,)), (0, 1), "dynamics.blocks"),       # not a whole number
    (((0,), (1,)), "01", "dynamics.block_inputs"),     # a string
])
def test_wrong_block_hints_are_refused(blocks, inputs, key):
    with pytest.raises(ProblemError) as error:
        dyn.custom(_drifting, 2, 2, params=(0.1, 0.2), blocks=blocks, block_inputs=inputs)
    assert error.value.key == key


def test_a_false_block_hint_is_caught_by_sampling():
    """continuous() samples the integrated map: the double integrator's p does read v."""
    from gbe_warp.kernels.continuous import double_integrator_field

    with pytest.raises(ProblemError) as error:
        dyn.continuous(double_integrator_field(1), 2, 1, 0.1, blocks=((0,), (1,)), block_inputs=(-1, 0))
    assert error.value.key == "dynamics.blocks"


def _double_integrator() -> gbe.Problem:
    """A 2-D double integrator, (p, v) pairs in blocks of two, 5 × 3 inputs."""
    A = np.block([[np.eye(2), 0.1 * np.eye(2)], [np.zeros((2, 2)), np.eye(2)]])
    B = np.vstack([0.005 * np.eye(2), 0.1 * np.eye(2)])
    return gbe.Problem(grid=gbe.Grid([-1] * 4, [1] * 4, [4, 5, 4, 5]), inputs=gbe.input_grid([-1, -1], [1, 1], [5, 3]),
                       dynamics=dyn.linear(A, B), objective=obj.min_time(), horizon=2,
                       target=gbe.Region(boxes=(gbe.Box([0, 0], [1, 1]),)))


def test_the_plan_rules_of_the_block_passes():
    """Default where only the blend would fit; fewest input values first; the tree never split; on
    a slab too; the rollout's plan is the blend; a plan with other blocks is refused."""
    problem = _double_integrator()
    plan = gbe.plan_step(problem, "cpu")
    assert plan.interpolation is Interpolation.PASSES and plan.table_axes == ()
    assert plan.pass_blocks == ((1, 3), (0, 2)) and plan.pass_inputs == (1, 0)  # 3 values, then 5
    assert gbe.plan_step(problem, "cpu", passes_ok=False).interpolation is Interpolation.BLEND
    assert plan.for_rollout().interpolation is Interpolation.BLEND and plan.for_rollout().pass_blocks == ()
    assert plan.for_slab().interpolation is Interpolation.PASSES and plan.for_slab().slab  # test_distributed.py
    with pytest.raises(ProblemError) as error:
        gbe.plan_step(problem, "cpu", interpolation="passes", pass_levels=False, input_blocks=2)
    assert error.value.key == "plan.input_blocks"
    split = gbe.plan_step(problem, "cpu", interpolation="passes", input_blocks=2)
    assert split.split and split.pass_levels and split.block_size == 2  # 3 combinations before the last pass
    assert plan.pass_packed and not split.pass_packed  # a packed level's 3 combinations are one entry: no split
    import dataclasses

    with pytest.raises(ProblemError) as error:
        gbe.solve(problem, device="cpu", plan=dataclasses.replace(plan, pass_blocks=plan.pass_blocks[::-1]))
    assert error.value.key == "plan.pass_blocks"
    assert "block passes over 2 blocks" in plan.describe() and plan.as_dict()["pass_blocks"] == [[1, 3], [0, 2]]


def _point_mass() -> gbe.Problem:
    """Three blocks of one axis (a point mass, 3 × 4 × 5 inputs: 3 + 12 pass launches and 12
    minimising ones a step in the tree, 3 by levels) among a moving sphere, one axis periodic."""
    return gbe.Problem(grid=gbe.Grid([-1] * 3, [1] * 3, [7, 6, 7], periodic=[False, True, False]),
                       inputs=gbe.input_grid([-0.3] * 3, [0.3] * 3, [3, 4, 5]), dynamics=dyn.integrator(3),
                       objective=obj.additive(step_cost=0.2, state_weight=[1.0, 0.5, 0.3], input_weight=0.4),
                       horizon=4, obstacles=gbe.Region(spheres=(gbe.Sphere([0.2, 0.1, 0.0], 0.35,
                                                                           velocity=[0.1, 0.0, -0.05]),)))


SCHEDULES = {"tree": {"pass_levels": False, "pass_packed": False}, "levels": {"pass_packed": False},
             "split": {"pass_packed": False, "input_blocks": 2}, "packed tree": {"pass_levels": False},
             "packed levels": {}, "packed split": {"input_blocks": 2}}


@pytest.mark.parametrize("build", [_double_integrator, _point_mass])
def test_every_schedule_of_the_passes_gives_the_tree_bit_for_bit(monkeypatch, device, build):
    """The levels' launches (pass arrays of every combination so far), unsplit and with the
    minimising pass split over blocks of combinations, and each with its last level packed (a
    node's values side by side, summed by one table entry), against the tree's (one launch a
    value): the same sums in the same order, so the same V and policy bit for bit, in the launches
    each schedule promises."""
    from gbe_warp import sweep as sweep_module
    from gbe_warp.block_passes import pass_blocks

    problem = build()
    launches = []
    real = sweep_module.Sweep._launch_pieces
    monkeypatch.setattr(sweep_module.Sweep, "_launch_pieces",
                        lambda self, kernel, *rest, **kw: (launches.append(kernel.key), real(self, kernel, *rest, **kw)))
    solved = {}
    for way, overrides in SCHEDULES.items():
        plan = _passes(problem, device, **overrides)
        # Two blocks: the packed level is one entry, and the split asked for wins over the packing.
        packs = way.startswith("packed") and not (way == "packed split" and len(plan.pass_blocks) == 2)
        assert (plan.pass_levels, plan.split, plan.pass_packed) == (not way.endswith("tree"), way.endswith("split"),
                                                                    packs), way
        launches.clear()
        values = gbe.solve(problem, device=device, keep="values", plan=plan)
        solved[way] = (values, gbe.solve(problem, device=device, keep="policy", plan=plan),
                       sum("gbe_block" in key for key in launches) // (2 * problem.horizon))  # a step's
    values = [b.values for b in pass_blocks(problem, solved["tree"][0].plan)]
    combos = np.cumprod(values[:-1])  # the combinations so far at each level: the tree's launches there
    levels = len(values)
    outer = int(combos[-2]) if levels > 2 else 1  # the combinations before the packed level
    tree_launches = int(combos.sum() + combos[-1])  # each level's passes, and a minimising one a combination
    packed_tree_launches = int(combos[:-1].sum()) + 2 * outer  # a pack and a minimising launch each
    assert [solved[way][2] for way in SCHEDULES] == [tree_launches, levels, levels + 1, packed_tree_launches, levels,
                                                      levels + 1]
    tree, tree_policy, _ = solved["tree"]
    for way, (other, other_policy, _) in solved.items():
        for t in range(problem.horizon + 1):
            assert np.array_equal(tree.value(t), other.value(t)), (way, t)
        for t in range(problem.horizon):
            assert np.array_equal(tree_policy.policy(t), other_policy.policy(t)), (way, t)
    assert np.isfinite(tree.value(0)).any() and len(np.unique(tree_policy.policy(0))) > 3


def test_the_plan_rules_of_a_launch_a_level():
    """By default where its int32 index fits; only for the block passes; never on a slab; the
    same kernels as the tree (the cache key ignores it)."""
    import dataclasses

    from gbe_warp import plan as plan_module

    problem = _point_mass()
    plan = gbe.plan_step(problem, "cpu", interpolation="passes")
    assert plan.pass_levels and "a launch a level" in plan.describe() and plan.as_dict()["pass_levels"] is True
    assert plan.kernel_key == gbe.plan_step(problem, "cpu", interpolation="passes", pass_levels=False).kernel_key
    assert not plan.for_slab().pass_levels and not plan.for_rollout().pass_levels
    for bad, overrides in (("blend", {"pass_levels": True}), ("passes", {"pass_levels": "yes"})):
        with pytest.raises(ProblemError) as error:
            gbe.plan_step(problem, "cpu", interpolation=bad, **overrides)
        assert error.value.key == "plan.pass_levels"
    with pytest.raises(ProblemError) as error:
        plan_module.check_plan(problem, dataclasses.replace(plan.for_slab(), pass_levels=True))
    assert error.value.key == "plan.pass_levels"
    assert plan_module.level_combinations(problem) == 12  # 3 × 4 before the minimising 5
    huge = problem.replace(grid=gbe.Grid([-1] * 3, [1] * 3, [1200, 1200, 200], periodic=[False, True, False]))
    assert not plan_module.levels_fit(huge) and not gbe.plan_step(huge, "cpu", interpolation="passes").pass_levels
    with pytest.raises(ProblemError) as error:
        gbe.plan_step(huge, "cpu", interpolation="passes", pass_levels=True)
    assert error.value.key == "plan.pass_levels" and "exceed" in str(error.value)


def test_the_plan_rules_of_a_packed_level():
    """By default where the level has at most MAX_PACKED values and a level comes before the
    minimising one; by levels or the tree; only for the block passes; its own kernels (the cache
    key keeps it); a split's blocks are whole entries."""
    import dataclasses

    from gbe_warp import plan as plan_module
    from gbe_warp.kernels.passes import MAX_PACKED

    problem = _point_mass()  # 3, then 4 values packed, then the minimising 5
    plan = gbe.plan_step(problem, "cpu", interpolation="passes")
    assert plan.pass_packed and "the last level packed" in plan.describe() and plan.as_dict()["pass_packed"] is True
    assert plan_module.packed_values(problem) == 4
    tree = gbe.plan_step(problem, "cpu", interpolation="passes", pass_levels=False)
    assert tree.pass_packed and not tree.pass_levels and tree.kernel_key == plan.kernel_key
    unpacked = gbe.plan_step(problem, "cpu", interpolation="passes", pass_packed=False)
    assert not unpacked.pass_packed and unpacked.kernel_key != plan.kernel_key
    assert not plan.for_rollout().pass_packed and plan.for_slab().pass_packed == tree.for_slab().pass_packed
    split = gbe.plan_step(problem, "cpu", interpolation="passes", input_blocks=2)
    assert split.pass_packed and split.split and split.block_size == 8  # 3 entries of 4 combinations: 2 + 1
    for bad, overrides in (("blend", {"pass_packed": True}), ("passes", {"pass_packed": 1})):
        with pytest.raises(ProblemError) as error:
            gbe.plan_step(problem, "cpu", interpolation=bad, **overrides)
        assert error.value.key == "plan.pass_packed"
    with pytest.raises(ProblemError) as error:
        plan_module.check_plan(problem, dataclasses.replace(split, block_size=6, input_blocks=2))
    assert error.value.key == "plan.block_size"
    for key in ("pass_packed", "pass_levels", "graph"):
        with pytest.raises(ProblemError) as error:
            gbe.solve(problem, device="cpu", plan=dataclasses.replace(plan, **{key: "yes"}))
        assert error.value.key == f"plan.{key}"
    with pytest.raises(ProblemError) as error:
        gbe.solve(problem, device="cpu", plan=dataclasses.replace(gbe.plan_step(problem, "cpu", interpolation="blend"),
                                                                  pass_packed=True))
    assert error.value.key == "plan.pass_packed"
    # A GPU takes the packed levels with the cull too (the moving point mass: 1.30x the layer cache), not unpacked.
    on_gpu = gbe.plan_step(problem, "cuda:0")
    assert problem.obstacles.shapes[0].velocity is not None and on_gpu.obstacles is ObstacleTest.CULL
    assert on_gpu.interpolation is Interpolation.PASSES and on_gpu.pass_levels and on_gpu.pass_packed
    assert gbe.plan_step(problem, "cuda:0", pass_packed=False).interpolation is Interpolation.LAYERS
    # Not where the minimising pass could not split over a small grid's few nodes (one combination).
    lone = problem.replace(inputs=gbe.input_grid([-0.3] * 3, [0.3] * 3, [1, 4, 5]))
    assert gbe.plan_step(lone, "cuda:0").interpolation is Interpolation.LAYERS
    wide = problem.replace(inputs=gbe.input_grid([-0.3] * 3, [0.3] * 3, [3, MAX_PACKED + 1, MAX_PACKED + 2]))
    assert plan_module.packed_values(wide) == MAX_PACKED + 1
    assert not gbe.plan_step(wide, "cpu", interpolation="passes").pass_packed
    assert gbe.plan_step(wide, "cuda:0").interpolation is Interpolation.LAYERS
    with pytest.raises(ProblemError) as error:
        gbe.plan_step(wide, "cpu", interpolation="passes", pass_packed=True)
    assert error.value.key == "plan.pass_packed" and str(MAX_PACKED) in str(error.value)


@pytest.mark.parametrize("overrides", [{}, {"pass_levels": False}, {"pass_packed": False},
                                       {"pass_levels": False, "pass_packed": False}])
def test_the_pass_arrays_allocated_are_the_planned_ones(monkeypatch, overrides):
    """Every device array the block passes allocate, summed, is what the memory plan counted — no
    array of another level's layout on the way (a packed level's pairs once allocated unpacked
    first: 3 · 32⁶ pairs, past Warp's int32 shapes)."""
    from gbe_warp import block_passes
    from gbe_warp.block_passes import BlockPasses, passes_bytes

    problem = _point_mass()
    plan = _passes(problem, "cpu", **overrides)
    passes = BlockPasses(problem, "cpu", plan, *problem.objective.funcs(3, 3, 0)[::2])
    allocated = []
    real = block_passes.wp.empty
    monkeypatch.setattr(block_passes.wp, "empty", lambda shape, dtype, **kw: (
        allocated.append(int(np.prod(shape)) * wp.types.type_size_in_bytes(dtype)), real(shape, dtype=dtype, **kw))[1])
    passes.allocate(problem.grid.size)
    combos = 4 * len(passes.bases)  # the combinations' first inputs, an array made by wp.array
    assert sum(allocated) + combos == passes_bytes(problem, plan) and len(allocated) == 2 * 3 + len(passes.slices)


@pytest.mark.parametrize("device_name", ["cpu", "cuda"])
def test_the_mask_of_a_block_separable_f_culls_from_a_few_inputs_bit_for_bit(monkeypatch, device_name):
    """A block-separable f on a Cartesian input grid: the mask's cull box from max(counts) inputs
    that step every component at once (args.py box_inputs) spans every input's next states,
    so the mask is bit for bit the one from every input's (a box a 32-input word), for a CPU
    thread's words of a node and a GPU thread's one word (the launch split the CUDA way), with a
    periodic and a clamped axis and shapes at the grid's edges."""
    from gbe_warp import args, sweep as sweep_module
    from gbe_warp.memory import plan_memory

    grid = gbe.Grid([-1] * 3, [1] * 3, [9, 8, 7], periodic=[False, True, False], clamped=[True, False, False])
    obstacles = gbe.Region(spheres=(gbe.Sphere([0.9, -0.95, 0.1], 0.3), gbe.Sphere([-0.2, 0.3, -0.8], 0.25)),
                           boxes=(gbe.Box([-1.2, 0.6, -0.2], [-0.6, 1.2, 0.3]),))
    problem = gbe.Problem(grid=grid, inputs=gbe.input_grid([-0.3] * 3, [0.3] * 3, [3, 4, 5]),
                          dynamics=dyn.integrator(3), objective=obj.additive(step_cost=1.0), horizon=2,
                          obstacles=obstacles)
    samples = args.box_inputs(problem)
    assert list(samples) == [0, 26, 52, 58, 59]  # (0,0,0), (1,1,1), (2,2,2), (2,3,3), (2,3,4)
    plan = gbe.plan_step(problem, "cpu", obstacles="mask", interpolation="blend")
    memory = plan_memory(problem, 1 << 30, "final", None, "cpu", 0)
    def mask_bits(box_inputs):
        monkeypatch.setattr(args, "box_inputs", lambda p: box_inputs)
        sweep = sweep_module.Sweep(problem, "cpu", plan, memory, threads=1)
        assert sweep.words == 2 and sweep.mask_words_a_thread == 2
        if device_name == "cuda":  # a GPU's launch: a thread a (node, word), on this CPU
            sweep.mask_words_a_thread = 1
        sweep.prepare()
        return sweep.tables.feasible.numpy(), sweep.tables.blocked.numpy()

    few, every = mask_bits(samples), mask_bits(np.zeros(0, dtype=np.int32))
    assert np.array_equal(few[0], every[0]) and np.array_equal(few[1], every[1])
    bits = np.unpackbits(every[0].view(np.uint8)).reshape(-1)
    assert 0 < bits.mean() < 1 and every[1].any()  # some (node, input) pairs blocked, some nodes inside
    assert len(args.box_inputs(problem.replace(dynamics=dyn.dubins(0.3, 0.5), grid=gbe.Grid(
        [-1, -1, 0], [1, 1, 6.28], [5, 5, 5], periodic=[False, False, True]), inputs=gbe.input_grid([-1], [1], [5]),
        obstacles=gbe.Region()))) == 0  # no blocks: every input


@pytest.mark.parametrize("interpolation, blocks", [("passes", 1), ("layers", 1), ("blend", 1), ("blend", 2)])
def test_the_cull_of_a_block_separable_f_boxes_a_few_inputs_bit_for_bit(monkeypatch, interpolation, blocks):
    """The cull's box over all of a node's inputs from args.py box_inputs (moving spheres: a box
    every step) gives the same V and policy bit for bit as the box of every input, in the plans
    that build it over all the inputs (the passes' minimising pass, the fused step unsplit) and
    in a split one (each block's own inputs: every input's box, as before)."""
    from gbe_warp import args

    problem = _point_mass()
    plan = gbe.plan_step(problem, "cpu", obstacles="cull", interpolation=interpolation, input_blocks=blocks,
                         tables=False)
    assert len(args.box_inputs(problem)) == 5 < problem.input_count
    few = gbe.solve(problem, device="cpu", keep="policy", plan=plan)
    monkeypatch.setattr(args, "box_inputs", lambda p: np.zeros(0, dtype=np.int32))
    every = gbe.solve(problem, device="cpu", keep="policy", plan=plan)
    for t in range(problem.horizon):
        assert np.array_equal(few.policy(t), every.policy(t)), t
    assert np.array_equal(few.value(0), every.value(0))
    assert np.isinf(few.value(0)).any() and np.isfinite(few.value(0)).any()


def test_the_mask_is_kept_before_a_packed_level(monkeypatch):
    """Where the packed tree's arrays fit but not with the mask beside them, the solve unpacks the
    tree and keeps the mask (the same values bit for bit)."""
    from gbe_warp import solver
    from gbe_warp.block_passes import passes_bytes
    from gbe_warp.fitting import free_bytes_for, mask_bytes

    dt, eye = 0.5, np.eye(3)
    A, B = np.block([[eye, dt * eye], [0 * eye, eye]]), np.vstack([0.5 * dt * dt * eye, dt * eye])
    problem = gbe.Problem(grid=gbe.Grid([-1] * 6, [1] * 6, [5, 4, 5, 4, 5, 4]), inputs=gbe.input_grid(
        [-1] * 3, [1] * 3, [3] * 3), dynamics=dyn.linear(A, B), objective=obj.min_time(), horizon=2,
        obstacles=gbe.Region(spheres=(gbe.Sphere([0.2, 0.1, -0.3], 0.4),)),
        target=gbe.Region(boxes=(gbe.Box([0.3] * 3, [1.0] * 3),)))
    roomy = gbe.solve(problem, device="cpu", keep="final")
    assert roomy.plan.pass_packed and roomy.plan.pass_levels and roomy.plan.obstacles is ObstacleTest.MASK
    packed_tree = dataclasses_replace(roomy.plan, pass_levels=False)
    tree = dataclasses_replace(packed_tree, pass_packed=False)
    mask = mask_bytes(problem, roomy.plan)
    spare = passes_bytes(problem, packed_tree) + mask - 1
    assert passes_bytes(problem, tree) + mask <= spare < passes_bytes(problem, roomy.plan)
    own = roomy.memory.device_bytes - passes_bytes(problem, roomy.plan) - mask
    monkeypatch.setattr(solver, "available_bytes", lambda device: free_bytes_for(own, spare))
    tight = gbe.solve(problem, device="cpu", keep="final")
    assert (tight.plan.interpolation, tight.plan.obstacles, tight.plan.pass_levels, tight.plan.pass_packed) == (
        Interpolation.PASSES, ObstacleTest.MASK, False, False), tight.plan.describe()
    monkeypatch.setattr(solver, "available_bytes", lambda device: free_bytes_for(own, spare + 1))  # just enough
    assert gbe.solve(problem, device="cpu", keep="final").plan.pass_packed
    assert np.array_equal(tight.value(0), roomy.value(0)) and np.isfinite(roomy.value(0)).any()


def test_without_memory_for_a_launch_a_level_the_solve_takes_the_tree(monkeypatch):
    """The levels' arrays are the larger: where only the tree's fit, the default plan runs the
    tree (the same values bit for bit)."""
    from gbe_warp import solver
    from gbe_warp.block_passes import passes_bytes
    from gbe_warp.fitting import free_bytes_for

    problem = _double_integrator()
    roomy = gbe.solve(problem, device="cpu", keep="final")
    assert roomy.plan.pass_levels
    tree_plan = dataclasses_replace(roomy.plan, pass_levels=False, pass_packed=False)
    levels_bytes, tree_bytes = passes_bytes(problem, roomy.plan), passes_bytes(problem, tree_plan)
    assert levels_bytes > tree_bytes + 1
    # The spare share of what is left beyond the solve's own arrays holds the tree's arrays, not the levels'.
    own = roomy.memory.device_bytes - levels_bytes
    monkeypatch.setattr(solver, "available_bytes", lambda device: free_bytes_for(own, tree_bytes + 1))
    tight = gbe.solve(problem, device="cpu", keep="final")
    assert tight.plan.interpolation is Interpolation.PASSES and not tight.plan.pass_levels
    assert np.array_equal(tight.value(0), roomy.value(0))


def test_a_converging_solve_fits_the_pass_arrays_as_solve_does(monkeypatch):
    """A converging solve (one V, iterated) counts the block passes' arrays in its memory plan and,
    where they do not fit, runs the tree (the same fixed point) — its memory plan counted neither."""
    from gbe_warp import convergence
    from gbe_warp.block_passes import passes_bytes
    from gbe_warp.fitting import free_bytes_for

    problem = _double_integrator()
    roomy = gbe.solve(problem, device="cpu", until_converged=True, max_steps=2000)
    assert roomy.plan.pass_levels and roomy.converged
    levels_bytes = passes_bytes(problem, roomy.plan)
    tree_bytes = passes_bytes(problem, dataclasses_replace(roomy.plan, pass_levels=False, pass_packed=False))
    assert roomy.memory.device_bytes >= levels_bytes > tree_bytes + 1
    own = roomy.memory.device_bytes - levels_bytes
    monkeypatch.setattr(convergence, "available_bytes", lambda device: free_bytes_for(own, tree_bytes + 1))
    tight = gbe.solve(problem, device="cpu", until_converged=True, max_steps=2000)
    assert tight.plan.interpolation is Interpolation.PASSES and not tight.plan.pass_levels
    assert tight.converged == roomy.converged and np.array_equal(tight.value(0), roomy.value(0))


def dataclasses_replace(plan, **changes):
    import dataclasses

    return dataclasses.replace(plan, **changes)


def test_without_memory_for_the_pass_arrays_the_solve_takes_the_blend(monkeypatch):
    """The pass arrays are an optimisation: with too little free memory the default plan is the
    blend, and the values are the same within float32 rounding."""
    from gbe_warp import solver

    problem = _double_integrator()
    roomy = gbe.solve(problem, device="cpu", keep="final")
    assert roomy.plan.interpolation is Interpolation.PASSES
    from gbe_warp.block_passes import passes_bytes

    from gbe_warp.fitting import free_bytes_for

    arrays = passes_bytes(problem, roomy.plan)
    smallest = passes_bytes(problem, dataclasses_replace(roomy.plan, pass_levels=False, pass_packed=False))
    assert arrays >= smallest > 0
    # What the solve needs besides the pass arrays, and a byte too little for the smallest of them (the tree's).
    own = roomy.memory.device_bytes - arrays
    monkeypatch.setattr(solver, "available_bytes", lambda device: free_bytes_for(own, smallest) - 1)
    tight = gbe.solve(problem, device="cpu", keep="final")
    assert tight.plan.interpolation is Interpolation.BLEND
    assert_values_close(tight.value(0), roomy.value(0).astype(np.float64))


def test_min_time_around_an_obstacle_matches_the_reference(device):
    """min_time to a box with a sphere in the way (reported as the cap where the target is out of
    reach or inside the sphere), the integrated double integrator: the float64 reference at every t."""
    dt = 0.2
    problem = gbe.Problem(grid=gbe.Grid([-1] * 4, [1] * 4, [9, 7, 7, 5]), inputs=gbe.input_grid([-1, -1], [1, 1], [3, 3]),
                          dynamics=dyn.double_integrator(2, dt=dt), objective=obj.min_time(), horizon=5,
                          target=gbe.Region(boxes=(gbe.Box([-0.3] * 4, [0.3] * 4),)),
                          obstacles=gbe.Region(spheres=(gbe.Sphere([0.5, 0.5], 0.3),)))
    A = np.block([[np.eye(2), dt * np.eye(2)], [np.zeros((2, 2)), np.eye(2)]])
    B = np.vstack([0.5 * dt * dt * np.eye(2), dt * np.eye(2)])
    ref, _ = solve_reference(problem, linear_model(A, B))
    solution = gbe.solve(problem, device=device, keep="values")
    assert solution.plan.interpolation is Interpolation.PASSES
    for t in range(problem.horizon + 1):
        assert_values_close(solution.value(t), ref[t])
    v0 = ref[0]
    assert (v0 == 0).any() and (v0 == problem.horizon).any() and ((v0 > 0) & (v0 < problem.horizon)).any()
