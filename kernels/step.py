"""One step of the Generalized Bellman Equation (paper eqn. generalize Bellman):

    V(x, t) = min over u in Γ(x, t) of φ_t(x, u, V(f(x, u, t), t + 1))

as kernels built from a `StepPlan`: `gbe_step` (one thread per node, all inputs), or for small
grids `gbe_step_partial` (one thread per (input block, node)) then `gbe_step_combine` (the
minimum over the blocks, ties to the lowest input index); `gbe_terminal` for V(·, T) and
`region_mask` for viewers. Γ is tested at the exact next state (input_search.py)."""

import functools

import warp as wp

from .games import disturbance_func
from .geometry import node_index_func, node_state_func
from .input_search import minimise_func
from .levels import node_levels_func
from .options import KERNEL_OPTIONS, module_options
from .plan import Game, Interpolation, ObstacleTest, PolicyType, StepPlan
from .regions import region_funcs, regions_struct
from .scene import scene_struct
from .types import AxisTables, disturbance_type, grid_struct, input_type, state_type

_POLICY_DTYPES = {PolicyType.UINT8: wp.uint8, PolicyType.UINT16: wp.uint16}


def policy_dtype(policy: PolicyType):
    return _POLICY_DTYPES[policy]


#: CUDA launch bounds of the step over input runs (Dubins-like problems), one thread a node or a
#: (block, node): 256 threads a block, 5 blocks an SM, so at most 51 registers. Left alone it took
#: 92 and ran at 21 % occupancy, latency-bound on its dependent loads; capped, Dubins 60³ × 100
#: sweeps 1.43× and 128³ × 100 1.46× faster, and its inputs split in 3 or 5 1.24× (H200,
#: BENCHMARKS.md run 17). The layer cache's split step is slower under the same cap (the moving
#: point mass 0.80×), so only the runs take it.
RUNS_BOUNDS = (256, 5)


def _step_options(plan: StepPlan) -> dict:
    """The shared kernel options, with RUNS_BOUNDS for a plan over input runs (read when built)."""
    if plan.interpolation is Interpolation.RUNS and RUNS_BOUNDS:
        return {"launch_bounds": RUNS_BOUNDS, **KERNEL_OPTIONS}
    return KERNEL_OPTIONS


@functools.cache
def _node_funcs(n: int, empty, policy: PolicyType, obstacles: ObstacleTest, meshes: bool, rows: bool = False,
                flags: bool = False):
    """What every step kernel does at a node before and after the minimisation; `rows`: the plan
    may list spheres per (axis-0, axis-1) row (the stencil's cull: gbe_warp/layer_lists.py);
    `flags`: the node's test is bit 0 of its byte in `tables.blocked` (`StepPlan.node_flags`)."""
    vec = state_type(n)
    Scene = scene_struct(n)
    regions = region_funcs(n, meshes)
    contains, contains_listed = regions.contains, regions.contains_listed
    dtype = policy_dtype(policy)
    MASK = obstacles is ObstacleTest.MASK
    NONE = obstacles is ObstacleTest.NONE
    CULL = obstacles is ObstacleTest.CULL
    ROWS = bool(rows) and n >= 3
    FLAGS = bool(flags)

    @wp.func
    def blocked(i: int, x: vec, t: int, scene: Scene, tables: AxisTables) -> int:
        """1 when node i is inside an obstacle at t: from the solve's mask or node flags when there
        are some, from the rows listed for its (axis-0, axis-1) row or its axis-0 layer when a cull
        lists them."""
        if wp.static(MASK):
            return int(tables.blocked[i])
        if wp.static(FLAGS):
            return int(tables.blocked[i]) & 1
        if wp.static(NONE):
            return 0
        if wp.static(CULL):
            if wp.static(ROWS):
                if tables.row_lists > 0:
                    return contains_listed(scene.obstacles, tables.row_listed, i / scene.grid.strides[1], x, float(t))
            if tables.layers > 0:
                return contains_listed(scene.obstacles, tables.listed, t * tables.list_stride + i / scene.grid.strides[0],
                                       x, float(t))
        return contains(scene.obstacles, x, float(t))

    @wp.func
    def store(value_out: wp.array(dtype=wp.float32), policy_out: wp.array(dtype=dtype), i: int, x: vec, t: int,
              in_target: int, levels: wp.vec3, best: wp.vec2, scene: Scene):
        """V(x, t) and the argmin; where Γ(x, t) is empty, the objective's empty value."""
        if best[1] < 0.0:
            value_out[i] = empty(x, t, in_target, levels, scene.objective_params)
            policy_out[i] = dtype(scene.no_input)
        else:
            value_out[i] = best[0]
            policy_out[i] = dtype(int(best[1]))

    @wp.func
    def store_infeasible(value_out: wp.array(dtype=wp.float32), policy_out: wp.array(dtype=dtype), i: int,
                         scene: Scene):
        """A node outside X_t: no value (+inf, which the interpolation leaves out) and no input."""
        value_out[i] = wp.inf
        policy_out[i] = dtype(scene.no_input)

    return blocked, store, store_infeasible


@functools.cache
def build_step_kernels(n: int, m: int, dynamics, stage, empty, plan: StepPlan) -> tuple:
    """The step's kernels for `plan.kernel_key`: (`gbe_step`,) or (`gbe_step_partial`, `gbe_step_combine`)."""
    plan = plan.kernel_key
    if plan.split:
        return _split_step_kernels(n, m, dynamics, stage, empty, plan)
    return (_step_kernel(n, m, dynamics, stage, empty, plan),)


class _Pieces:
    """The `wp.func`s and types every step kernel of a plan is built from."""

    def __init__(self, n: int, m: int, dynamics, stage, empty, plan: StepPlan):
        self.uvec = input_type(m)
        self.Scene = scene_struct(n)
        self.node_state = node_state_func(n)
        self.node_index = node_index_func(n)
        self.contains = region_funcs(n, plan.meshes).contains
        self.node_levels = node_levels_func(n, plan.distances, plan.meshes)
        self.minimise = minimise_func(n, m, dynamics, stage, plan)
        self.blocked, self.store, self.store_infeasible = _node_funcs(n, empty, plan.policy, plan.obstacles,
                                                                      plan.meshes, bool(plan.input_points),
                                                                      plan.node_flags)
        self.dtype = policy_dtype(plan.policy)


@functools.cache
def _step_kernel(n: int, m: int, dynamics, stage, empty, plan: StepPlan):
    p = _Pieces(n, m, dynamics, stage, empty, plan)
    uvec, Scene, dtype, node_state, node_index = p.uvec, p.Scene, p.dtype, p.node_state, p.node_index
    contains, node_levels, minimise = p.contains, p.node_levels, p.minimise
    blocked, store, store_infeasible = p.blocked, p.store, p.store_infeasible

    @wp.kernel(module_options=module_options(n), **_step_options(plan))
    def gbe_step(
        value_in: wp.array(dtype=wp.float32),
        value_out: wp.array(dtype=wp.float32),
        policy_out: wp.array(dtype=dtype),
        inputs: wp.array(dtype=uvec),
        t: int,
        scene: Scene,
        tables: AxisTables,
        first: int,
    ):
        i = first + wp.tid()  # nodes first.. (a slab of the grid: the CPU splits a step over threads)
        x = node_state(scene.grid, i)
        now = float(t)
        if blocked(i, x, t, scene, tables) != 0:
            store_infeasible(value_out, policy_out, i, scene)
            return
        in_target = contains(scene.target, x, now)
        levels = node_levels(scene, x, now)
        best = minimise(value_in, 0, inputs, 0, inputs.shape[0], x, node_index(scene.grid, i), t, in_target, levels,
                        scene, tables)
        store(value_out, policy_out, i, x, t, in_target, levels, best, scene)

    return gbe_step


@functools.cache
def _split_step_kernels(n: int, m: int, dynamics, stage, empty, plan: StepPlan):
    """The inputs in contiguous blocks, one thread per (block, node), so small grids fill the GPU.
    The combine pass takes the first block holding the minimum (ties still go to the lowest
    index), and it alone tests whether the node itself is inside an obstacle."""
    p = _Pieces(n, m, dynamics, stage, empty, plan)
    uvec, Scene, dtype, node_state, node_index = p.uvec, p.Scene, p.dtype, p.node_state, p.node_index
    contains, node_levels, minimise = p.contains, p.node_levels, p.minimise
    blocked, store, store_infeasible = p.blocked, p.store, p.store_infeasible

    @wp.kernel(module_options=module_options(n), **_step_options(plan))
    def gbe_step_partial(
        value_in: wp.array(dtype=wp.float32),
        partial_out: wp.array(dtype=wp.vec2),
        inputs: wp.array(dtype=uvec),
        block: int,
        t: int,
        scene: Scene,
        tables: AxisTables,
    ):
        tid = wp.tid()
        nodes = scene.grid.nodes
        s = tid / nodes
        i = tid - s * nodes
        x = node_state(scene.grid, i)
        now = float(t)
        # No obstacle test at the node here: the combine pass makes it once per node, not once
        # per block (with 35 spheres and 8 inputs a block, it cost as much as the inputs).
        k_begin = s * block
        k_end = wp.min(k_begin + block, inputs.shape[0])
        partial_out[tid] = minimise(value_in, 0, inputs, k_begin, k_end, x, node_index(scene.grid, i), t,
                                    contains(scene.target, x, now), node_levels(scene, x, now), scene, tables)

    @wp.kernel(module_options=module_options(n), **KERNEL_OPTIONS)
    def gbe_step_combine(
        partial_in: wp.array(dtype=wp.vec2),
        value_out: wp.array(dtype=wp.float32),
        policy_out: wp.array(dtype=dtype),
        blocks: int,
        t: int,
        scene: Scene,
        tables: AxisTables,
    ):
        i = wp.tid()
        x = node_state(scene.grid, i)
        now = float(t)
        if blocked(i, x, t, scene, tables) != 0:
            store_infeasible(value_out, policy_out, i, scene)
            return
        best = wp.vec2(wp.inf, -1.0)
        for s in range(blocks):
            r = partial_in[s * scene.grid.nodes + i]
            if r[1] >= 0.0 and (best[1] < 0.0 or r[0] < best[0] or (r[0] == best[0] and r[1] < best[1])):
                best = r
        store(value_out, policy_out, i, x, t, contains(scene.target, x, now), node_levels(scene, x, now), best, scene)

    return gbe_step_partial, gbe_step_combine


@functools.cache
def build_terminal_kernel(n: int, terminal, distances: bool = False, fold: Game = Game.NONE, q: int = 0,
                          meshes: bool = False):
    """Kernel `gbe_terminal`: V(x, T) = φ_T(x), infeasible inside obstacles at T; a terminal map that
    reads d is folded over D as the game folds the stage (`fold`: max or mean). Thread i is node
    first + i (the CPU launches pieces of the nodes from a pool, as the step)."""
    Scene = scene_struct(n)
    node_state = node_state_func(n)
    contains = region_funcs(n, meshes).contains
    node_levels = node_levels_func(n, distances, meshes)
    dvec = disturbance_type(q)
    disturbance = disturbance_func(n, q)
    FOLD, WORST = fold is not Game.NONE, fold is Game.WORST

    @wp.kernel(module_options=module_options(n), **KERNEL_OPTIONS)
    def gbe_terminal(value_out: wp.array(dtype=wp.float32), horizon: int, scene: Scene, first: int):
        i = wp.tid() + first
        x = node_state(scene.grid, i)
        now = float(horizon)
        if contains(scene.obstacles, x, now) != 0:
            value_out[i] = wp.inf
            return
        in_target = contains(scene.target, x, now)
        levels = node_levels(scene, x, now)
        if wp.static(FOLD):
            worst = float(-wp.inf)
            total = float(0.0)
            for j in range(scene.disturbance_count):
                v = terminal(x, disturbance(scene, j), horizon, in_target, levels, scene.objective_params)
                worst = wp.max(worst, v)
                total += scene.disturbance_weights[j] * v
            if wp.static(WORST):
                value_out[i] = worst
            else:
                value_out[i] = total
        else:
            value_out[i] = terminal(x, dvec(), horizon, in_target, levels, scene.objective_params)

    return gbe_terminal


@functools.cache
def build_node_mask_kernel(n: int, meshes: bool = False):
    """Kernel `region_mask`: 1 on grid nodes inside a region at time t (for masks and viewers)."""
    Grid = grid_struct(n)
    Regions = regions_struct()
    node_state = node_state_func(n)
    contains = region_funcs(n, meshes).contains

    @wp.kernel(module_options=module_options(n), **KERNEL_OPTIONS)
    def region_mask(mask_out: wp.array(dtype=wp.uint8), t: int, grid: Grid, region: Regions):
        i = wp.tid()
        mask_out[i] = wp.uint8(contains(region, node_state(grid, i), float(t)))

    return region_mask
