"""The block passes: V(f(x, u), t + 1) for a block-separable f, one block of axes at a time.

When the state axes fall into blocks whose next coordinates read only their own block and one
input component (the 6-D double integrator's (p_i, v_i) pairs, each driven by u_i), the
multilinear weights of a next state are a product of one factor per block, and so is the sum
over its 2^n corners:

    V(f(x, u)) = W_1(u_1) W_2(u_2) … W_k(u_k) V,   W_b(u_b) acting on block b's axes only.

So V is interpolated over the whole grid one block at a time: the first pass applies W_1(r) to
V for each value r of u_1 (2^|b| corners a node), the next W_2 to that, and the last pass — the
minimising one — applies W_k for each of its values, takes φ_t and keeps the best input. A node's
inputs then cost Σ_b 2^|b| reads each level instead of 2^n each input (the 6-D: 3·4 + 9·4 + 27·4
= 156 against 27·64 = 1,728). Each pass works on (Σ w·v, Σ w) pairs, so that corners without a
value (+inf) are left out and the rest renormalised as the blend does (interpolation.py); Σ w is
exactly 1.0 where no corner below was left out, and then the value is not divided. A pass value
with Σ w < 0 marks a next state outside the grid on a block already applied. Another order of the
blend's sums: float32 rounding only (docs/kernels.md).

`gbe_block_table` tabulates, once per solve for a time-invariant f (else every step), each
block's corners per (value of its input, node of the block's own axes) — each corner's weight and
its offset in the grid, so that a pass reads them instead of working them out; `gbe_block_pass` is one
pass into a (Σ w·v, Σ w) array; `gbe_block_minimise` is the last pass, which also tests Γ and
stores V(·, t) and the policy after its final launch (each launch keeps the best so far in
value_out and policy_out, ties to the lowest input index, as one input loop would)."""

import functools

import warp as wp

from .fastdiv import Divisor, divide, fast_div
from .floats import infinite
from .geometry import index_state_func, node_index_func, window_layer_func, wrap_func
from .interpolation import locate_func, renormalised
from .levels import node_levels_func
from .obstacle_tests import obstacle_test_funcs
from .options import KERNEL_OPTIONS, module_options
from .plan import ObstacleTest, StepPlan
from .regions import candidate_type, region_funcs
from .scene import scene_struct
from .types import AxisTables, disturbance_type, grid_struct, index_type, input_type, state_type

#: Outside the grid on a block already applied: the pass value's Σ w.
OUTSIDE = -1.0

#: CUDA launch bounds of the minimising pass: 256 threads a block, 5 blocks an SM, so at most 51
#: registers. Left alone it took 81 and ran at 23 % occupancy, latency-bound on its corner loads;
#: capped, the 6-D's launch takes 48.7 ms against 61.0 (H200, BENCHMARKS.md run 13; 4 blocks an SM:
#: 50.8 ms, 6: 49.2 ms).
MINIMISE_BOUNDS = (256, 5)


def _minimise_options() -> dict:
    """The shared kernel options with the minimising pass's launch bounds (read when it is built)."""
    return {**KERNEL_OPTIONS, "launch_bounds": MINIMISE_BOUNDS}


@wp.struct
class BlockShape:
    """A block of axes as its kernels index it (gbe_warp/block_passes.py fills it): the axes (padded
    to 3), their strides and point counts in the grid, and fastdiv.py's multipliers and shifts for
    both. The kernels index these by the unrolled j, never the grid's vectors by axes[j]: that
    indexes them at run time and puts a copy of them in each thread's local memory (the 6-D passes
    were L2-bound on it: BENCHMARKS.md, runs 9 and 10)."""

    axes: wp.vec3i
    strides: wp.vec3i
    points: wp.vec3i
    stride_magic: wp.vec3ui
    stride_shift: wp.vec3i
    point_magic: wp.vec3ui
    point_shift: wp.vec3i


def corner_types(size: int) -> tuple:
    """The table's entry types for a block of `size` axes: 2^size weights, 2^size offsets."""
    corners = 1 << int(size)
    return wp.types.vector(length=corners, dtype=wp.float32), wp.types.vector(length=corners, dtype=wp.int32)


@functools.cache
def build_block_table_kernel(n: int, m: int, dynamics, size: int):
    """Kernel `gbe_block_table`, one thread per (value r of the block's input, node q of the block's
    own axes, the last fastest): the 2^size corners of the cell of y = f(x, u) on the block's axes,
    x's block coordinates at node q (the others at `lower`: the block does not read them) and u the
    input `r · input_stride`, at entry r · Q + q — each corner's weight (the product of its axes'
    fractions, axis by axis, the order the corner blend multiplies in) and its offset from the node
    with the block's coordinates at 0 (axis 0's layers in a slab's window); corner 0's weight is
    OUTSIDE where the cell is outside the grid."""
    uvec = input_type(m)
    Scene = scene_struct(n)
    wrap = wrap_func(n)
    locate = locate_func(n)
    window_layer = window_layer_func(n)
    weights_type, offsets_type = corner_types(size)
    SIZE = int(size)
    CORNERS = 1 << SIZE

    @wp.kernel(module_options=module_options(n), **KERNEL_OPTIONS)
    def gbe_block_table(shape: BlockShape, input_stride: int, inputs: wp.array(dtype=uvec), t: int, scene: Scene,
                        weights_out: wp.array(dtype=weights_type), offsets_out: wp.array(dtype=offsets_type)):
        tid = wp.tid()
        grid = scene.grid
        block_nodes = int(1)
        for j in range(SIZE):
            block_nodes = block_nodes * shape.points[j]
        r = tid / block_nodes
        rest = tid - r * block_nodes
        x = grid.lower
        for jj in range(SIZE):
            j = SIZE - 1 - jj
            c = rest % shape.points[j]
            rest = rest / shape.points[j]
            x[shape.axes[j]] = grid.lower[shape.axes[j]] + float(c) * grid.spacing[shape.axes[j]]
        y = wrap(grid, dynamics(x, inputs[r * input_stride], t, scene.dynamics_params))
        low = wp.vec3i()
        high = wp.vec3i()
        frac = wp.vec3()
        inside = int(1)
        for j in range(SIZE):
            cell = locate(grid, shape.axes[j], y[shape.axes[j]])
            if cell[0] == 0.0:
                inside = 0
            lo = int(cell[1])
            hi = int(cell[2])
            if shape.axes[j] == 0:  # grid layers of axis 0 in a slab's window (the whole grid: the same)
                lo = window_layer(grid, lo)
                hi = window_layer(grid, hi)
            low[j] = lo * shape.strides[j]
            high[j] = hi * shape.strides[j]
            frac[j] = cell[3]
        weights = weights_type()
        offsets = offsets_type()
        for c in range(CORNERS):
            w = float(1.0)
            offset = int(0)
            for j in range(SIZE):
                if (c >> j) & 1 != 0:
                    w = w * frac[j]
                    offset = offset + high[j]
                else:
                    w = w * (1.0 - frac[j])
                    offset = offset + low[j]
            weights[c] = w
            offsets[c] = offset
        if inside == 0:
            weights[0] = OUTSIDE
        weights_out[tid] = weights
        offsets_out[tid] = offsets

    return gbe_block_table


@functools.cache
def _block_cell_func(n: int, size: int):
    """`block_cell(i, grid, shape) -> vec2i(q, base)`: node i's index q among the nodes of the
    block's own axes (the last fastest, as `gbe_block_table` lays them out) and i with those
    coordinates at 0."""
    Grid = grid_struct(n)
    SIZE = int(size)

    @wp.func
    def block_cell(i: int, grid: Grid, shape: BlockShape) -> wp.vec2i:
        q = int(0)
        base = i
        for j in range(SIZE):
            above = fast_div(i, shape.stride_magic[j], shape.stride_shift[j])  # i // strides[j]
            c = above - fast_div(above, shape.point_magic[j], shape.point_shift[j]) * shape.points[j]
            base = base - c * shape.strides[j]
            if shape.axes[j] == 0:  # a slab's local layer c is grid layer c + window_start (node_index)
                c = c + grid.window_start
                if c >= shape.points[j]:
                    c = c - shape.points[j]
                elif c < 0:
                    c = c + shape.points[j]
            q = q * shape.points[j] + c
        return wp.vec2i(q, base)

    return block_cell


@functools.cache
def _corner_sum_func(n: int, size: int, from_values: bool):
    """`block_sum(source, weights, offsets, entry, base) -> vec2(Σ w·v, Σ w)` over the block's 2^size
    corners of table entry `entry` (`gbe_block_table`'s weights and offsets from `base`), skipping
    zero weights; from V (`from_values`: +inf corners left out) or from an earlier pass's pairs.
    Σ w is exactly 1.0 when no corner here or below was left out, OUTSIDE when the cell or an
    earlier block's is outside the grid."""
    FROM_VALUES = bool(from_values)
    source_type = wp.float32 if FROM_VALUES else wp.vec2
    weights_type, offsets_type = corner_types(size)
    CORNERS = 1 << int(size)

    @wp.func
    def block_sum(source: wp.array(dtype=source_type), weights: wp.array(dtype=weights_type),
                  offsets: wp.array(dtype=offsets_type), entry: int, base: int) -> wp.vec2:
        corner_weights = weights[entry]
        if corner_weights[0] < 0.0:
            return wp.vec2(0.0, OUTSIDE)
        corner_offsets = offsets[entry]
        inside = int(1)
        total = float(0.0)
        weight = float(0.0)
        left_out = int(0)
        for c in range(CORNERS):
            w = corner_weights[c]
            if w > 0.0:
                idx = base + corner_offsets[c]
                if wp.static(FROM_VALUES):
                    v = source[idx]
                    if infinite(v):
                        left_out = 1
                    else:
                        total = total + w * v
                        weight = weight + w
                else:
                    s = source[idx]
                    if s[1] < 0.0:
                        inside = 0
                    if s[1] != 1.0:
                        left_out = 1
                    total = total + w * s[0]
                    weight = weight + w * s[1]
        if inside == 0:
            return wp.vec2(0.0, OUTSIDE)
        if left_out == 0:
            weight = 1.0
        return wp.vec2(total, weight)

    return block_sum


@functools.cache
def build_block_pass_kernel(n: int, size: int, from_values: bool):
    """Kernel `gbe_block_pass`: one block's weights applied at every node, from V (`from_values`)
    or from the previous level's pass array, into `pass_out`. Thread g = first + tid (the CPU
    splits a launch over threads) is node i = g mod `slice_nodes` of combination c = g div
    `slice_nodes`: c = p · values + r, r this block's input value and p the combination of the
    earlier blocks' values, whose slice of `source` it reads (both divisions fastdiv.py's). A
    launch of the tree (block_passes.py) has one combination (values = 1, its value's entries from
    `at`); a level's launch has them all."""
    Grid = grid_struct(n)
    block_cell = _block_cell_func(n, size)
    block_sum = _corner_sum_func(n, size, from_values)
    source_type = wp.float32 if from_values else wp.vec2
    weights_type, offsets_type = corner_types(size)

    @wp.kernel(module_options=module_options(n), **KERNEL_OPTIONS)
    def gbe_block_pass(source: wp.array(dtype=source_type), pass_out: wp.array(dtype=wp.vec2), grid: Grid,
                       shape: BlockShape, weights: wp.array(dtype=weights_type), offsets: wp.array(dtype=offsets_type),
                       at: int, block_nodes: int, values: Divisor, slice_nodes: Divisor, first: int):
        g = first + wp.tid()
        c = divide(g, slice_nodes)
        i = g - c * slice_nodes.d
        p = divide(c, values)
        r = c - p * values.d
        cell = block_cell(i, grid, shape)
        pass_out[g] = block_sum(source, weights, offsets, at + r * block_nodes + cell[0], cell[1] + p * slice_nodes.d)

    return gbe_block_pass


#: The most values a packed level carries in a node's vector (2 floats each: registers and loads).
MAX_PACKED = 8

@functools.cache
def packed_type(packed: int):
    """A packed level's entry: the (Σ w·v, Σ w) pairs of `packed` values of one node, side by side."""
    return wp.types.vector(length=2 * int(packed), dtype=wp.float32)


@functools.cache
def _packed_sum_func(size: int, packed: int):
    """`packed_sum(source, weights, offsets, entry, base) -> packed_type`: `block_sum` from a packed
    level, for each of its `packed` pairs at once — the corners' table entry and loads shared by
    all of them, each pair's sums in block_sum's order (the same floats bit for bit)."""
    pack_type = packed_type(packed)
    flags_type = wp.types.vector(length=int(packed), dtype=wp.int32)
    weights_type, offsets_type = corner_types(size)
    CORNERS = 1 << int(size)
    PACKED = int(packed)

    @wp.func
    def packed_sum(source: wp.array(dtype=pack_type), weights: wp.array(dtype=weights_type),
                   offsets: wp.array(dtype=offsets_type), entry: int, base: int) -> pack_type:
        sums = pack_type()
        corner_weights = weights[entry]
        if corner_weights[0] < 0.0:
            for p in range(PACKED):
                sums[2 * p + 1] = OUTSIDE
            return sums
        corner_offsets = offsets[entry]
        outside = flags_type()
        left_out = flags_type()
        for c in range(CORNERS):
            w = corner_weights[c]
            if w > 0.0:
                s = source[base + corner_offsets[c]]
                for p in range(PACKED):
                    if s[2 * p + 1] < 0.0:
                        outside[p] = 1
                    if s[2 * p + 1] != 1.0:
                        left_out[p] = 1
                    sums[2 * p] = sums[2 * p] + w * s[2 * p]
                    sums[2 * p + 1] = sums[2 * p + 1] + w * s[2 * p + 1]
        for p in range(PACKED):
            if outside[p] != 0:
                sums[2 * p] = 0.0
                sums[2 * p + 1] = OUTSIDE
            elif left_out[p] == 0:
                sums[2 * p + 1] = 1.0
        return sums

    return packed_sum


@functools.cache
def build_block_pack_kernel(n: int, size: int, from_values: bool, packed: int):
    """Kernel `gbe_block_pack`: one block's weights for each of its `packed` input values applied at
    a node, from V (`from_values`) or from the previous level's pass array, into the node's packed
    entry — the last level before the minimising pass, which that pass then reads whole
    (block_passes.py). Thread g = first + tid is node i = g mod `slice_nodes` of slice q = g div
    `slice_nodes`: the combination of the earlier blocks' values whose slice of `source` it reads
    (a tree's launch: one)."""
    Grid = grid_struct(n)
    block_cell = _block_cell_func(n, size)
    block_sum = _corner_sum_func(n, size, from_values)
    source_type = wp.float32 if from_values else wp.vec2
    weights_type, offsets_type = corner_types(size)
    pack_type = packed_type(packed)
    PACKED = int(packed)

    @wp.kernel(module_options=module_options(n), **KERNEL_OPTIONS)
    def gbe_block_pack(source: wp.array(dtype=source_type), pass_out: wp.array(dtype=pack_type), grid: Grid,
                       shape: BlockShape, weights: wp.array(dtype=weights_type), offsets: wp.array(dtype=offsets_type),
                       block_nodes: int, slice_nodes: Divisor, first: int):
        g = first + wp.tid()
        q = divide(g, slice_nodes)
        i = g - q * slice_nodes.d
        cell = block_cell(i, grid, shape)
        base = cell[1] + q * slice_nodes.d
        sums = pack_type()
        for r in range(PACKED):
            s = block_sum(source, weights, offsets, r * block_nodes + cell[0], base)
            sums[2 * r] = s[0]
            sums[2 * r + 1] = s[1]
        pass_out[g] = sums

    return gbe_block_pack


@functools.cache
def build_block_minimise_kernel(n: int, m: int, size: int, dynamics, stage, empty, plan: StepPlan, packed: int = 0):
    """Kernel `gbe_block_minimise`: the last block's pass for `combos` combinations p of the earlier
    blocks' values (slice p of `source`; a tree's launch has one, a level's launch all) and its own
    `values` input values r (input index combo_base[combo_first + p] + r · input_stride), Γ's
    obstacle test per input (the plan's, at y = f(x, u)), φ_t, and the best input kept in
    value_out / policy_out across the step's launches (`opening`: the first, which starts from
    none; `closing`: the last, which stores the objective's empty value where no input was
    admissible). A split plan (`plan.split`, by levels only) returns (`gbe_block_partial`,
    `gbe_block_combine`) instead: one thread per (block of combinations, node) keeping its block's
    best in `partial_out`, then one per node taking the first block holding the minimum (ties
    still go to the lowest input index) and storing it, as the split step does (step.py). With
    `packed` > 0 the source is a packed level (`gbe_block_pack`): its `packed` pairs a node are the
    launch's `combos` combinations, read in one load a corner and summed by one table entry."""
    from .step import _node_funcs, policy_dtype

    uvec = input_type(m)
    vec = state_type(n)
    ivec = index_type(n)
    dvec = disturbance_type(plan.disturbance_dim)
    Scene = scene_struct(n)
    wrap = wrap_func(n)
    node_index = node_index_func(n)
    index_state = index_state_func(n)
    contains = region_funcs(n, plan.meshes).contains
    node_levels = node_levels_func(n, plan.distances, plan.meshes)
    node_blocked, store, store_infeasible = _node_funcs(n, empty, plan.policy, plan.obstacles, plan.meshes,
                                                        flags=plan.node_flags)
    prepare, blocked = obstacle_test_funcs(plan.obstacles, n, m, dynamics, (), (), plan.meshes,
                                           node_flags=plan.node_flags)
    block_cell = _block_cell_func(n, size)
    block_sum = _corner_sum_func(n, size, False)
    dtype = policy_dtype(plan.policy)
    weights_type, offsets_type = corner_types(size)
    HOIST = plan.obstacles is ObstacleTest.HOIST
    NEED_Y = plan.obstacles in (ObstacleTest.CULL, ObstacleTest.EACH)
    cvec = candidate_type()
    PACKED = int(packed)
    SLICE_COMBOS = max(PACKED, 1)  # the combinations a slice of the source holds
    source_array = wp.array(dtype=packed_type(packed)) if PACKED else wp.array(dtype=wp.vec2)
    packed_sum = _packed_sum_func(size, packed) if PACKED else None

    @wp.func
    def node_candidates(x: vec, node: ivec, inputs: wp.array(dtype=uvec), combo_base: wp.array(dtype=wp.int32),
                        combo_first: int, t: int, scene: Scene, tables: AxisTables) -> cvec:
        """Γ's part for the node (obstacle_tests.py `prepare`): the hoisted test at the next state of
        the launch's first input (cand[0] = 1: all blocked), the mask's node, the cull's shapes."""
        y = x
        if wp.static(HOIST):
            y = wrap(scene.grid, dynamics(x, inputs[combo_base[combo_first]], t, scene.dynamics_params))
        return prepare(x, y, node, 0, inputs.shape[0], t, inputs, scene, tables)

    @wp.func
    def all_blocked(cand: cvec) -> int:
        """1 where the hoisted test blocks every input of the node (cand[0] is the mask's node otherwise)."""
        if wp.static(HOIST):
            return cand[0]
        return 0

    @wp.func
    def best_of_slices(source: wp.array(dtype=wp.vec2), inputs: wp.array(dtype=uvec), t: int, scene: Scene,
                tables: AxisTables, shape: BlockShape, weights: wp.array(dtype=weights_type),
                offsets: wp.array(dtype=offsets_type), at: int, block_nodes: int, values: int, input_stride: int,
                combo_base: wp.array(dtype=wp.int32), combo_first: int, combos: int, first_slice: int,
                slice_nodes: int, i: int, node: ivec, x: vec, in_target: int, levels: wp.vec3, best: float,
                best_k: int) -> wp.vec2:
        """(best, its input index; -1: none) over the combinations combo_first.. combo_first +
        combos, from the best so far; combination combo_first + p is slice first_slice + p of
        `source` (a tree's launch holds one slice)."""
        grid = scene.grid
        y = x
        cand = node_candidates(x, node, inputs, combo_base, combo_first, t, scene, tables)
        if all_blocked(cand) == 0:
            cell = block_cell(i, grid, shape)
            for p in range(combos):
                base_k = combo_base[combo_first + p]
                for r in range(values):
                    k = base_k + r * input_stride
                    if wp.static(NEED_Y):
                        y = wrap(grid, dynamics(x, inputs[k], t, scene.dynamics_params))
                    if blocked(cand, k, y, t, scene, tables) != 0:
                        continue
                    s = block_sum(source, weights, offsets, at + r * block_nodes + cell[0],
                                  cell[1] + (first_slice + p) * slice_nodes)
                    if s[1] < 0.0:
                        continue
                    z = renormalised(s[0], s[1])
                    if infinite(z):
                        continue
                    c = stage(x, inputs[k], dvec(), t, z, in_target, levels, scene.objective_params)
                    if c < best or (c == best and best_k >= 0 and k < best_k):
                        best = c
                        best_k = k
        return wp.vec2(best, float(best_k))

    @wp.func
    def best_of_packed(source: source_array, inputs: wp.array(dtype=uvec), t: int, scene: Scene,
                       tables: AxisTables, shape: BlockShape, weights: wp.array(dtype=weights_type),
                       offsets: wp.array(dtype=offsets_type), at: int, block_nodes: int, values: int,
                       input_stride: int, combo_base: wp.array(dtype=wp.int32), combo_first: int, combos: int,
                       first_slice: int, slice_nodes: int, i: int, node: ivec, x: vec, in_target: int,
                       levels: wp.vec3, best: float, best_k: int) -> wp.vec2:
        """best_of_slices over a packed source: combination combo_first + q · PACKED + j is pair j
        of slice first_slice + q (`combos` a multiple of PACKED), a slice's pairs read at once for
        each value r of the last block (after Γ's tests of those inputs)."""
        grid = scene.grid
        y = x
        cand = node_candidates(x, node, inputs, combo_base, combo_first, t, scene, tables)
        if all_blocked(cand) == 0:
            cell = block_cell(i, grid, shape)
            for q in range(combos / PACKED):
                first_combo = combo_first + q * PACKED
                base = cell[1] + (first_slice + q) * slice_nodes
                for r in range(values):
                    open_bits = int(0)
                    for p in range(PACKED):
                        k = combo_base[first_combo + p] + r * input_stride
                        if wp.static(NEED_Y):
                            y = wrap(grid, dynamics(x, inputs[k], t, scene.dynamics_params))
                        if blocked(cand, k, y, t, scene, tables) == 0:
                            open_bits = open_bits | (1 << p)
                    if open_bits == 0:
                        continue
                    s = packed_sum(source, weights, offsets, at + r * block_nodes + cell[0], base)
                    for p in range(PACKED):
                        if (open_bits >> p) & 1 != 0 and s[2 * p + 1] >= 0.0:
                            z = renormalised(s[2 * p], s[2 * p + 1])
                            if not infinite(z):
                                k = combo_base[first_combo + p] + r * input_stride
                                c = stage(x, inputs[k], dvec(), t, z, in_target, levels,
                                          scene.objective_params)
                                if c < best or (c == best and best_k >= 0 and k < best_k):
                                    best = c
                                    best_k = k
        return wp.vec2(best, float(best_k))

    best_of = best_of_packed if PACKED else best_of_slices

    if plan.split:
        @wp.kernel(module_options=module_options(n), **KERNEL_OPTIONS)
        def gbe_block_partial(source: source_array, partial_out: wp.array(dtype=wp.vec2),
                              inputs: wp.array(dtype=uvec), t: int, scene: Scene, tables: AxisTables, shape: BlockShape,
                              weights: wp.array(dtype=weights_type), offsets: wp.array(dtype=offsets_type), at: int,
                              block_nodes: int, values: int, input_stride: int,
                              combo_base: wp.array(dtype=wp.int32), per_block: int, slice_nodes: Divisor, first: int):
            g = first + wp.tid()
            b = divide(g, slice_nodes)
            i = g - b * slice_nodes.d
            grid = scene.grid
            node = node_index(grid, i)
            x = index_state(grid, node)
            # No obstacle test at the node here: the combine makes it once a node.
            now = float(t)
            begin = b * per_block
            count = wp.min(per_block, combo_base.shape[0] - begin)
            if count <= 0:  # a block past the combinations (split_blocks makes none; a hand-made plan may)
                partial_out[g] = wp.vec2(wp.inf, -1.0)
            else:
                partial_out[g] = best_of(source, inputs, t, scene, tables, shape, weights, offsets, at,
                                         block_nodes, values, input_stride, combo_base, begin, count,
                                         begin / SLICE_COMBOS,
                                         slice_nodes.d, i, node, x, contains(scene.target, x, now),
                                         node_levels(scene, x, now), wp.inf, -1)

        @wp.kernel(module_options=module_options(n), **KERNEL_OPTIONS)
        def gbe_block_combine(partial_in: wp.array(dtype=wp.vec2), value_out: wp.array(dtype=wp.float32),
                              policy_out: wp.array(dtype=dtype), blocks: int, t: int, scene: Scene,
                              tables: AxisTables, slice_nodes: int, first: int):
            i = first + wp.tid()
            grid = scene.grid
            x = index_state(grid, node_index(grid, i))
            if node_blocked(i, x, t, scene, tables) != 0:
                store_infeasible(value_out, policy_out, i, scene)
                return
            now = float(t)
            best = wp.vec2(wp.inf, -1.0)
            for b in range(blocks):
                r = partial_in[b * slice_nodes + i]
                if r[1] >= 0.0 and (best[1] < 0.0 or r[0] < best[0] or (r[0] == best[0] and r[1] < best[1])):
                    best = r
            store(value_out, policy_out, i, x, t, contains(scene.target, x, now), node_levels(scene, x, now), best,
                  scene)

        return gbe_block_partial, gbe_block_combine

    @wp.kernel(module_options=module_options(n), **_minimise_options())
    def gbe_block_minimise(source: source_array, value_out: wp.array(dtype=wp.float32),
                           policy_out: wp.array(dtype=dtype), inputs: wp.array(dtype=uvec), t: int, scene: Scene,
                           tables: AxisTables, shape: BlockShape, weights: wp.array(dtype=weights_type),
                           offsets: wp.array(dtype=offsets_type), at: int, block_nodes: int, values: int, input_stride: int,
                           combo_base: wp.array(dtype=wp.int32), combo_first: int, combos: int, first_slice: int,
                           slice_nodes: int, opening: int, closing: int, first: int):
        i = first + wp.tid()
        grid = scene.grid
        node = node_index(grid, i)
        x = index_state(grid, node)  # node_state's x, from the indices decoded once
        if node_blocked(i, x, t, scene, tables) != 0:
            if opening != 0:
                store_infeasible(value_out, policy_out, i, scene)
            return
        now = float(t)
        in_target = contains(scene.target, x, now)
        levels = node_levels(scene, x, now)
        best = float(wp.inf)
        best_k = int(-1)
        if opening == 0:
            kept = int(policy_out[i])
            if kept != scene.no_input:
                best = value_out[i]
                best_k = kept
        found = best_of(source, inputs, t, scene, tables, shape, weights, offsets, at, block_nodes, values,
                        input_stride, combo_base, combo_first, combos, first_slice, slice_nodes, i, node, x,
                        in_target, levels, best, best_k)
        if closing != 0:
            store(value_out, policy_out, i, x, t, in_target, levels, found, scene)
        else:
            value_out[i] = found[0]
            if found[1] >= 0.0:
                policy_out[i] = dtype(int(found[1]))
            else:
                policy_out[i] = dtype(scene.no_input)

    return gbe_block_minimise
