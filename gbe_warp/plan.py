"""Choosing a solve's `StepPlan` (kernels/plan.py) from the Problem and the device — once, here.

`plan_step` picks the fastest exact strategy of each kind, or takes overrides (ablations,
tests); `all_plans` lists every plan `plan_step` can return for a problem, so that each can be
checked against the exact references. What each strategy does: docs/kernels.md."""

from __future__ import annotations

import itertools
import numbers

import numpy as np

from .errors import ProblemError
from .kernels.plan import Game, Interpolation, ObstacleTest, PolicyType, StepPlan
from .kernels.status import MAX_INDEX
from .kernels.stencil import MAX_VALUES as STENCIL_VALUES
from .problem import Problem

__all__ = ["Game", "Interpolation", "ObstacleTest", "PolicyType", "StepPlan", "all_plans", "plan_step"]

#: On a GPU, grids below SPLIT_BELOW nodes get their inputs split into blocks so that about
#: GPU_THREADS threads run. Measured on an H100 (BENCHMARKS.md): the 40³ point mass gains 1.21×
#: with 16 blocks, while the 60³ Dubins car (216,000 nodes) is 12 % slower with 5 blocks.
GPU_THREADS = 1 << 20
SPLIT_BELOW = 1 << 17


def plan_step(
    problem: Problem,
    device: str = "auto",
    *,
    obstacles: str | ObstacleTest | None = None,
    interpolation: str | Interpolation | None = None,
    tables: bool | None = None,
    input_blocks: int | None = None,
    graph: bool | None = None,
    mask_fits: bool = True,
    passes_ok: bool = True,
    pass_levels: bool | None = None,
    pass_packed: bool | None = None,
    node_flags: bool | None = None,
) -> StepPlan:
    """The plan for `problem` on `device`; each override None means the engine's choice, and an
    override that does not fit the problem raises ProblemError. `mask_fits` and `passes_ok` (the
    solver's memory plan) let the default take the feasibility mask and the block passes;
    `pass_levels` (the block passes only) runs each level of the passes in one launch, by default
    where its index fits int32 (the solver turns it off where its arrays do not fit);
    `pass_packed` packs the last level before the minimising pass into each node's entry, by
    default where it has at most MAX_PACKED values; `node_flags` makes the hoisted obstacle test
    once per solve, by default where it gives the same answer at every t. A game
    (a problem with a disturbance set) takes games.py's piece: obstacles tested at every next
    state, the corner blend."""
    _is_cuda(device)  # its name checked, whichever choices below ask
    if problem.disturbance is not None:
        if node_flags:
            raise ProblemError("plan.node_flags", "a game tests its obstacles at every next state")
        return _game_plan(problem, device, obstacles, interpolation, tables, input_blocks, graph)
    free = tuple(problem.dynamics.input_free_axes)
    table_axes = tabulable_axes(problem) if tables is None or tables else ()
    choices = obstacle_tests(problem)
    test = _pick(obstacles, ObstacleTest, choices, "obstacles")
    if test is None:
        test = next(c for c in (ObstacleTest.HOIST, ObstacleTest.MASK, ObstacleTest.CULL, ObstacleTest.NONE)
                    if c in choices and (c is not ObstacleTest.MASK or mask_fits))
    _check_blocks(input_blocks)
    ways = interpolations(problem, test, table_axes)
    way = _pick(interpolation, Interpolation, ways, "interpolation")
    if way is None:
        if Interpolation.RUNS in ways:
            way = Interpolation.RUNS
        elif Interpolation.STENCIL in ways and not _is_cuda(device) and not (input_blocks or 1) > 1:
            way = Interpolation.STENCIL  # CUDA: 3.3x slower than the layer cache (BENCHMARKS.md run 13)
        elif (Interpolation.PASSES in ways and passes_ok and _is_cuda(device)
              and _pass_levels(problem, Interpolation.PASSES, pass_levels) and _passes_fill_a_gpu(problem)
              and (test is ObstacleTest.MASK or (test is ObstacleTest.CULL
                                                 and _pass_packed(problem, Interpolation.PASSES, pass_packed)))):
            # By levels on a GPU: the point mass's sweep 1.33x the layer cache's with the mask, the
            # moving one's 1.30x with the cull and a packed level (BENCHMARKS.md runs 13, 15).
            way = Interpolation.PASSES
        elif Interpolation.LAYERS in ways and layers_pay(problem):
            way = Interpolation.LAYERS
        elif Interpolation.PASSES in ways and passes_ok:
            way = Interpolation.PASSES
        else:
            way = Interpolation.BLEND
    levels = _pass_levels(problem, way, pass_levels)
    packed = _pass_packed(problem, way, pass_packed)
    if way is Interpolation.STENCIL or (way is Interpolation.PASSES and not levels):
        if input_blocks is not None and input_blocks > 1:
            raise ProblemError("plan.input_blocks", "the stencil and the block passes' tree serve all of a node's "
                                                    "inputs: they take one block")
        input_blocks = 1
    if way is Interpolation.PASSES:
        table_axes = ()  # the passes read their own per-block tables
    order = pass_order(problem) if way is Interpolation.PASSES else ((), ())
    if levels:  # the minimising pass split over blocks of the earlier blocks' combinations (whole entries)
        whole = packed_values(problem) if packed else 1
        blocks, size = split_blocks(problem, level_combinations(problem) // whole, device, input_blocks)
        size *= whole
        if blocks == 1 and packed and pass_packed is None and split_blocks(
                problem, level_combinations(problem), device, input_blocks)[0] > 1:
            packed = False  # a split asked for (or a GPU's small grid) that whole entries cannot give
            blocks, size = split_blocks(problem, level_combinations(problem), device, input_blocks)
    else:
        blocks, size = split_blocks(problem, problem.input_count, device, input_blocks, input_run(problem.inputs))
    return StepPlan(obstacles=test, interpolation=way, free_axes=free, table_axes=table_axes, input_blocks=blocks,
                    block_size=size, policy=PolicyType.for_inputs(problem.input_count),
                    graph=True if graph is None else bool(graph), distances=problem.objective.obstacles_are_levels,
                    meshes=problem.has_meshes,
                    input_points=cartesian_points(problem.inputs) if way is Interpolation.STENCIL else (),
                    pass_blocks=order[0], pass_inputs=order[1], pass_levels=levels, pass_packed=packed,
                    node_flags=_node_flags(problem, test, node_flags))


def _node_flags(problem: Problem, test: ObstacleTest, asked: bool | None) -> bool:
    """The hoisted test once per solve (`StepPlan.node_flags`): where its answers hold at every t."""
    if asked is not None and not isinstance(asked, (bool, np.bool_)):
        raise ProblemError("plan.node_flags", f"must be True or False, got {asked!r}")
    fits = test is ObstacleTest.HOIST and flags_hold(problem)
    if asked and not fits:
        raise ProblemError("plan.node_flags", "the node flags hold the hoisted test of static obstacles under an f "
                                              "that ignores t")
    return fits if asked is None else bool(asked)


def flags_hold(problem: Problem) -> bool:
    """The obstacle tests at a node give the same answers at every t: static obstacles, f ignoring t."""
    return problem.dynamics.time_invariant and not problem.hard_obstacles.moving


def _passes_fill_a_gpu(problem: Problem) -> bool:
    """The passes' minimising pass has threads enough for a GPU: a grid the fused step would not
    split, or combinations to split it over (one, and a small grid's few nodes would run alone)."""
    return problem.grid.size >= SPLIT_BELOW or level_combinations(problem) > packed_values(problem)


def packed_values(problem: Problem) -> int:
    """The values of the block before the minimising one: what a packed level carries a node."""
    inputs = pass_order(problem)[1]
    return cartesian_points(problem.inputs)[inputs[-2]] if len(inputs) > 1 and inputs[-2] >= 0 else 1


def _pass_packed(problem: Problem, way: Interpolation, asked: bool | None) -> bool:
    from .kernels.passes import MAX_PACKED

    if asked is not None and not isinstance(asked, (bool, np.bool_)):
        raise ProblemError("plan.pass_packed", f"must be True or False, got {asked!r}")
    if way is not Interpolation.PASSES:
        if asked:
            raise ProblemError("plan.pass_packed", "only the block passes pack a level")
        return False
    fits = len(pass_order(problem)[0]) > 1 and packed_values(problem) <= MAX_PACKED
    if asked and not fits:
        raise ProblemError("plan.pass_packed", f"{packed_values(problem)} values to pack; at most {MAX_PACKED}")
    return fits if asked is None else bool(asked)


def _pass_levels(problem: Problem, way: Interpolation, asked: bool | None) -> bool:
    if asked is not None and not isinstance(asked, (bool, np.bool_)):
        raise ProblemError("plan.pass_levels", f"must be True or False, got {asked!r}")
    if way is not Interpolation.PASSES:
        if asked:
            raise ProblemError("plan.pass_levels", "only the block passes run by levels")
        return False
    fits = levels_fit(problem)
    if asked and not fits:
        raise ProblemError("plan.pass_levels", f"{level_combinations(problem):,} combinations × "
                                               f"{problem.grid.size:,} nodes exceed {MAX_INDEX:,} threads")
    return fits if asked is None else bool(asked)


def level_combinations(problem: Problem) -> int:
    """The combinations of the earlier blocks' values the minimising pass reads (the largest
    level's pass array, in nodes' slices)."""
    points = cartesian_points(problem.inputs)
    return int(np.prod([points[c] if c >= 0 else 1 for c in pass_order(problem)[1][:-1]], dtype=np.int64))


def levels_fit(problem: Problem) -> bool:
    """A level's launch indexes its pass array in int32."""
    return level_combinations(problem) * problem.grid.size <= MAX_INDEX


def _game_plan(problem: Problem, device: str, obstacles, interpolation, tables, input_blocks, graph) -> StepPlan:
    test = _pick(obstacles, ObstacleTest, obstacle_tests(problem), "obstacles") or obstacle_tests(problem)[0]
    _pick(interpolation, Interpolation, [Interpolation.BLEND], "interpolation")
    if tables:
        raise ProblemError("plan.tables", "a game's step reads no axis tables")
    _check_blocks(input_blocks)
    blocks, size = split_blocks(problem, problem.input_count, device, input_blocks)
    D = problem.disturbance
    return StepPlan(obstacles=test, interpolation=Interpolation.BLEND, input_blocks=blocks, block_size=size,
                    policy=PolicyType.for_inputs(problem.input_count), graph=True if graph is None else bool(graph),
                    game=Game(D.mode), disturbance_dim=D.dim, disturbed_dynamics=problem.dynamics.disturbance_dim > 0,
                    distances=problem.objective.obstacles_are_levels, meshes=problem.has_meshes)


def all_plans(problem: Problem, input_blocks=(1, 2)) -> list[StepPlan]:
    """Every plan `plan_step` can return for `problem` on the CPU, one per kernel structure (its
    `kernel_key`), with the split plans at `input_blocks` > 1 — each one `solve(plan=...)` takes."""
    plans: dict = {}

    def add(plan: StepPlan) -> None:
        plans.setdefault(plan.kernel_key, plan)

    if problem.disturbance is not None:
        for test in obstacle_tests(problem):
            for blocks in input_blocks:
                add(plan_step(problem, "cpu", obstacles=test, input_blocks=blocks))
        return sorted(plans.values(), key=lambda p: str(p.kernel_key.as_dict()))
    for tables, test, blocks in itertools.product((False, True), obstacle_tests(problem), input_blocks):
        table_axes = tabulable_axes(problem) if tables else ()
        for way in interpolations(problem, test, table_axes):
            if way is Interpolation.STENCIL and blocks > 1:
                continue
            plan = plan_step(problem, "cpu", obstacles=test, interpolation=way, tables=tables, input_blocks=blocks)
            add(plan)
            if plan.pass_packed:  # the memory plan's fallback: the passes without their packed level
                add(plan_step(problem, "cpu", obstacles=test, interpolation=way, tables=tables, input_blocks=blocks,
                              pass_packed=False))
    default = plan_step(problem, "cpu")
    if default.node_flags:  # the hoisted test made each step: once, in the default's plan
        add(plan_step(problem, "cpu", node_flags=False))
    return sorted(plans.values(), key=lambda p: str(p.kernel_key.as_dict()))


def check_plan(problem: Problem, plan: StepPlan) -> StepPlan:
    """A plan given to `solve` must be one `plan_step` could choose for this problem."""
    if not isinstance(plan, StepPlan):
        raise ProblemError("plan", f"expected a StepPlan (gbe_warp.plan_step), got {type(plan).__name__}")
    own = plan_step(problem, "cpu", obstacles=plan.obstacles if plan.obstacles in obstacle_tests(problem) else None)
    for key in ("game", "disturbance_dim", "disturbed_dynamics", "distances", "meshes"):
        if getattr(plan, key) != getattr(own, key):
            raise ProblemError(f"plan.{key}", f"must be {getattr(own, key)!r} for this problem")
    if problem.disturbance is not None:
        if plan.obstacles not in obstacle_tests(problem) or plan.interpolation is not Interpolation.BLEND \
                or plan.free_axes or plan.table_axes:
            raise ProblemError("plan", "a game's plan is one plan_step chose for it")
    elif plan.free_axes != tuple(problem.dynamics.input_free_axes):
        raise ProblemError("plan.free_axes", f"must be the dynamics' input-free axes {problem.dynamics.input_free_axes}")
    elif plan.table_axes not in ((), tabulable_axes(problem)):
        raise ProblemError("plan.table_axes", f"must be () or {tabulable_axes(problem)}")
    elif plan.obstacles not in obstacle_tests(problem):
        raise ProblemError("plan.obstacles", _unfit(plan.obstacles, obstacle_tests(problem)))
    elif plan.interpolation not in interpolations(problem, plan.obstacles, plan.table_axes):
        raise ProblemError("plan.interpolation",
                           _unfit(plan.interpolation, interpolations(problem, plan.obstacles, plan.table_axes)))
    if plan.input_points != (cartesian_points(problem.inputs) if plan.interpolation is Interpolation.STENCIL else ()):
        raise ProblemError("plan.input_points", "must be the input grid's values per axis for the stencil, () otherwise")
    if (plan.pass_blocks, plan.pass_inputs) != (pass_order(problem) if plan.interpolation is Interpolation.PASSES
                                                else ((), ())):
        raise ProblemError("plan.pass_blocks", "must be the dynamics' blocks in pass order for the block passes, () "
                                               "otherwise")
    for key in ("pass_levels", "pass_packed", "graph", "node_flags"):
        if not isinstance(getattr(plan, key), (bool, np.bool_)):
            raise ProblemError(f"plan.{key}", f"must be True or False, got {getattr(plan, key)!r}")
    if plan.pass_packed:
        _pass_packed(problem, plan.interpolation, True)
        if plan.split and plan.block_size % packed_values(problem):
            raise ProblemError("plan.block_size", f"a packed level's minimising pass splits whole entries: "
                                                  f"a multiple of {packed_values(problem)} combinations")
    if plan.node_flags:
        _node_flags(problem, plan.obstacles, True)
    if plan.pass_levels:
        _pass_levels(problem, plan.interpolation, True)
        if plan.slab:
            raise ProblemError("plan.pass_levels", "a slab runs the passes' tree (docs/distributed.md)")
    if plan.policy is not PolicyType.for_inputs(problem.input_count):
        raise ProblemError("plan.policy", f"{problem.input_count} inputs take a "
                                          f"{PolicyType.for_inputs(problem.input_count).value} policy")
    items, what = ((level_combinations(problem), "combinations of the passes' values") if plan.pass_levels
                   else (problem.input_count, "inputs"))
    if plan.input_blocks < 1 or (plan.split and plan.block_size * plan.input_blocks < items):
        raise ProblemError("plan.input_blocks", f"{plan.input_blocks} blocks of {plan.block_size} do not cover "
                                                f"{items} {what}")
    if plan.split and plan.interpolation is Interpolation.PASSES and not plan.pass_levels:
        raise ProblemError("plan.input_blocks", "the block passes' tree takes one block")
    if problem.grid.size * plan.input_blocks > MAX_INDEX:
        raise ProblemError("plan.input_blocks", f"{plan.input_blocks} blocks × {problem.grid.size:,} nodes exceed "
                                                f"{MAX_INDEX:,} threads")
    return plan


# ---- what fits a problem --------------------------------------------------------------------------

def tabulable_axes(problem: Problem) -> tuple[int, ...]:
    """Separable axes that move with the input: tabulated per (node index, input) once per step."""
    dynamics = problem.dynamics
    return tuple(sorted(set(dynamics.separable_axes) - set(dynamics.input_free_axes)))


def moving_axes(problem: Problem) -> list[int]:
    """Axes of f(x, u) that move with the input, in order (Dubins: the heading)."""
    return [a for a in range(problem.state_dim) if a not in problem.dynamics.input_free_axes]


def obstacle_tests(problem: Problem) -> list[ObstacleTest]:
    """The exact obstacle tests for this problem, fastest first (a game's: at each next state)."""
    obstacles = problem.hard_obstacles
    if not obstacles:
        return [ObstacleTest.NONE]
    if problem.disturbance is not None:
        return [ObstacleTest.EACH]
    tests = []
    if obstacles.tested_axes <= set(problem.dynamics.input_free_axes):
        tests.append(ObstacleTest.HOIST)
    if flags_hold(problem):
        tests.append(ObstacleTest.MASK)
    return tests + [ObstacleTest.CULL, ObstacleTest.EACH]


def interpolations(problem: Problem, test: ObstacleTest, table_axes: tuple[int, ...]) -> list[Interpolation]:
    """Blend always; layers with an axis that moves; runs with exactly one, tabulated, no
    per-input obstacle test, f ignoring t and φ ignoring u (docs/kernels.md: why that is exact);
    the stencil where `stencil_fits`."""
    moving = moving_axes(problem)
    ways = [Interpolation.BLEND]
    if moving:
        ways.append(Interpolation.LAYERS)
    if (len(moving) == 1 and moving[0] in table_axes and test in (ObstacleTest.HOIST, ObstacleTest.NONE)
            and problem.dynamics.time_invariant and problem.objective.ignores_input):
        ways.append(Interpolation.RUNS)
    if stencil_fits(problem, table_axes):
        ways.append(Interpolation.STENCIL)
    if passes_fit(problem):
        ways.append(Interpolation.PASSES)
    return ways


#: The block passes' largest block: its 2^size corners are unrolled in the pass kernels.
MAX_PASS_BLOCK = 3


def passes_fit(problem: Problem) -> bool:
    """The block passes (kernels/passes.py): f in two blocks or more of at most MAX_PASS_BLOCK
    axes, every input axis driving one of them, the inputs a Cartesian grid."""
    dynamics = problem.dynamics
    if problem.disturbance is not None or len(dynamics.blocks) < 2:
        return False
    if max(len(b) for b in dynamics.blocks) > MAX_PASS_BLOCK:
        return False
    if sorted(c for c in dynamics.block_inputs if c >= 0) != list(range(problem.input_dim)):
        return False
    return cartesian_points(problem.inputs) is not None


def pass_order(problem: Problem) -> tuple[tuple[tuple[int, ...], ...], tuple[int, ...]]:
    """The blocks and their input axes in the order the passes apply them: fewest input values first,
    so that the minimising pass (the last) loops over the most inputs and the launches a step
    (one per combination of the earlier blocks' values, at each level) are fewest."""
    dynamics = problem.dynamics
    points = cartesian_points(problem.inputs)
    values = [points[c] if c >= 0 else 1 for c in dynamics.block_inputs]
    order = sorted(range(len(dynamics.blocks)), key=lambda b: (values[b], b))
    return tuple(dynamics.blocks[b] for b in order), tuple(dynamics.block_inputs[b] for b in order)


def stencil_fits(problem: Problem, table_axes: tuple[int, ...]) -> bool:
    """The stencil (kernels/stencil.py): 2 or 3 state axes, every one tabulated and driven by the
    input axis of the same number, the inputs a Cartesian grid of at most 16 (2-D) or 8 (3-D)
    values an axis."""
    n = problem.state_dim
    dynamics = problem.dynamics
    if n not in (2, 3) or problem.input_dim != n or tuple(table_axes) != tuple(range(n)):
        return False
    if dynamics.input_free_axes or tuple(dynamics.axis_inputs) != tuple(range(n)):
        return False
    points = cartesian_points(problem.inputs)
    return points is not None and max(points) <= STENCIL_VALUES[n]


def cartesian_points(inputs: np.ndarray) -> tuple[int, ...] | None:
    """The values per axis when `inputs` are the Cartesian product of per-axis values, the last
    axis fastest (gbe_warp.input_grid's order); else None."""
    inputs = np.asarray(inputs)
    axes = [np.unique(inputs[:, c]) for c in range(inputs.shape[1])]
    if int(np.prod([a.size for a in axes])) != inputs.shape[0]:
        return None
    mesh = np.meshgrid(*axes, indexing="ij")
    if not np.array_equal(np.stack([a.reshape(-1) for a in mesh], axis=1), inputs):
        return None
    return tuple(int(a.size) for a in axes)


def layers_pay(problem: Problem) -> bool:
    """Whether the layer cache should hit often: one axis moves with the input (Dubins), or every
    moving axis is separable and driven by an input axis of its own (the integrator). Elsewhere
    (the 6-D double integrator: u_z moves p_z and v_z) almost every input would miss."""
    moving = moving_axes(problem)
    if len(moving) == 1:
        return True
    return len(moving) == problem.input_dim and set(moving) <= set(problem.dynamics.separable_axes)


def split_blocks(problem: Problem, count: int, device: str, input_blocks: int | None, run: int = 1) -> tuple[int, int]:
    """(number of blocks, items per block) for `count` inputs a node: on a GPU and a grid below
    SPLIT_BELOW nodes, enough (block, node) threads to fill it, blocks rounded up to whole runs of
    `run` inputs (the layer cache's hits); one block on the CPU backend unless asked."""
    if input_blocks is None:
        if not _is_cuda(device) or problem.grid.size >= SPLIT_BELOW:
            return 1, count
        input_blocks = -(-GPU_THREADS // problem.grid.size)
    blocks = max(1, min(int(input_blocks), count))
    if problem.grid.size * blocks > MAX_INDEX:
        blocks = max(1, MAX_INDEX // problem.grid.size)
    block = -(-count // blocks)
    if 1 < run < block:
        block = -(-block // run) * run
    return -(-count // block), block


def input_run(inputs: np.ndarray) -> int:
    """How many leading inputs differ only in their last component (a Cartesian input grid's last
    axis): consecutive inputs the layer cache serves from the same cells of the other axes."""
    if inputs.shape[1] < 2:
        return 1
    same = np.all(inputs[:, :-1] == inputs[0, :-1], axis=1)
    return int(np.argmin(same)) if not same.all() else int(inputs.shape[0])


def _is_cuda(device: str) -> bool:
    """Whether `device` names a CUDA device; the name's form is checked, not that the device is
    here (a CUDA plan is planned, and its kernels compiled, on machines without a GPU too)."""
    name = str(device)
    if name == "auto":
        from . import _warp

        name = _warp.resolve_device("auto")
    if name != "cpu" and name != "cuda" and not (name.startswith("cuda:") and name[5:].isdigit()):
        raise ProblemError("device", f"expected 'auto', 'cpu', 'cuda' or 'cuda:N', got {device!r}")
    return name.startswith("cuda")


def _check_blocks(input_blocks) -> None:
    if input_blocks is not None and (isinstance(input_blocks, bool) or not isinstance(input_blocks, numbers.Real)
                                     or int(input_blocks) != input_blocks or input_blocks < 1):
        raise ProblemError("plan.input_blocks", f"must be a whole number >= 1, got {input_blocks!r}")


def _pick(value, enum, choices: list, key: str):
    if value is None:
        return None
    try:
        choice = value if isinstance(value, enum) else enum(str(value))
    except ValueError:
        raise ProblemError(f"plan.{key}", f"unknown {key} {value!r}; expected one of "
                                          f"{', '.join(e.value for e in enum)}") from None
    if choice not in choices:
        raise ProblemError(f"plan.{key}", _unfit(choice, choices))
    return choice


def _unfit(choice, choices) -> str:
    return f"{choice.value!r} does not fit this problem; it takes {', '.join(repr(c.value) for c in choices)}"
