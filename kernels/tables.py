"""What the solver tabulates once per step or once per solve, ahead of the step kernel
(the `AxisTables` struct, kernels/types.py): axis tables of the separable axes, the
feasibility mask of static obstacles (or the hoisted test's node flags), and the input runs of the
moving axis."""

import functools

import warp as wp

from .geometry import index_state_func, node_index_func, node_state_func, wrap_func
from .interpolation import locate_func
from .obstacle_tests import axis_shares
from .options import KERNEL_OPTIONS as _OPTIONS, module_options as _module_options
from .regions import region_funcs
from .scene import scene_struct
from .types import AxisTables, input_type, state_type


@functools.cache
def build_axis_table_kernel(n: int, m: int, dynamics):
    """Kernel `gbe_axis_table`: for each tabulated axis a, node index j on it and input k, the next
    coordinate y_a = f(x, u_k, t)_a at x_a = node j (other coordinates at `lower`: a separable
    axis does not read them) and its grid cell, laid out [(a · K + k) · points + j] so that
    neighbouring threads (neighbouring nodes) read neighbouring entries. Threads first.. (the CPU
    splits it over the step's threads)."""
    uvec = input_type(m)
    Scene = scene_struct(n)
    wrap = wrap_func(n)
    locate = locate_func(n)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_axis_table(table_axes: int, inputs: wp.array(dtype=uvec), t: int, scene: Scene, tables: AxisTables,
                       first: int):
        tid = first + wp.tid()
        grid = scene.grid
        count = inputs.shape[0]
        a = tid / (tables.points * count)
        rest = tid - a * tables.points * count
        k = rest / tables.points
        j = rest - k * tables.points
        if (table_axes >> a) & 1 == 0 or j >= grid.points[a]:
            return
        x = grid.lower
        x[a] = grid.lower[a] + float(j) * grid.spacing[a]
        y = wrap(grid, dynamics(x, inputs[k], t, scene.dynamics_params))
        tables.cells[tid] = locate(grid, a, y[a])
        tables.states[tid] = y[a]

    return gbe_axis_table


@functools.cache
def build_axis_ranges_kernel(points: tuple):
    """Kernel `gbe_axis_ranges`, one thread per (axis a, node index j), for the stencil's cull
    (inputs the product of `points[a]` values per axis, input axis a driving state axis a): the
    least and greatest next coordinate of axis a over its values, from the axis tables — the box
    of all of a node's next states is their product (obstacle_tests.py), read in n loads."""
    n = len(points)
    POINTS = wp.constant(wp.vec4i(*(list(points) + [1] * 4)[:4]))

    @wp.kernel(**_OPTIONS)
    def gbe_axis_ranges(count: int, tables: AxisTables):
        tid = wp.tid()
        a = tid / tables.points
        j = tid - a * tables.points
        stride = count
        for b in range(n):
            stride = stride / POINTS[b]
            if b == a:
                break
        lo = float(wp.inf)
        hi = float(-wp.inf)
        for v in range(POINTS[a]):
            y = tables.states[(a * count + v * stride) * tables.points + j]
            lo = wp.min(lo, y)
            hi = wp.max(hi, y)
        tables.ranges[tid] = wp.vec2(lo, hi)

    return gbe_axis_ranges


@functools.cache
def build_row_lists_kernel(n: int):
    """Kernel `gbe_row_lists`, one thread per (half h, grid row j0 · P1 + j1) (n >= 3, spheres
    listed per axis-0 layer: gbe_warp/layer_lists.py): the layer list's rows that meet the row's
    box at t + h — axes 0 and 1 the row's nodes (h = 0) or their next states' ranges (h = 1, the
    stencil's `ranges`), every other axis unbounded — in the layer list's order. The box holds
    every point the kernels then test against the list (a node of the row at t; the box of a
    node's next states at t + 1), and the cull test of a larger box accepts whatever a smaller
    one does (its clamped point is nearer the centre, and float32 rounding is monotone), so the
    kernels' answers are the layer list's (docs/kernels.md). Threads first.. (the CPU splits it
    over the step's threads: a serial launch each step is what many cores wait on)."""
    vec = state_type(n)
    Scene = scene_struct(n)
    meets_row = region_funcs(n).meets_row

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_row_lists(t: int, scene: Scene, tables: AxisTables, first: int):
        tid = first + wp.tid()
        grid = scene.grid
        rows = tables.row_lists
        h = tid / rows
        row = tid - h * rows
        j = wp.vec2i(row / grid.points[1], row - (row / grid.points[1]) * grid.points[1])
        lo = vec()
        hi = vec()
        for a in range(n):
            lo[a] = -wp.inf
            hi[a] = wp.inf
        for a in range(2):
            if h == 0:
                lo[a] = grid.lower[a] + float(j[a]) * grid.spacing[a]  # geometry.node_state's coordinate
                hi[a] = lo[a]
            else:
                box = tables.ranges[a * tables.points + j[a]]
                lo[a] = box[0]
                hi[a] = box[1]
        layer = t * tables.list_stride + h * tables.layers + j[0]
        count = int(0)
        for q in range(tables.listed[layer, 0]):
            r = tables.listed[layer, 1 + q]
            if meets_row(scene.obstacles, r, lo, hi, float(t + h)) != 0:
                tables.row_listed[tid, 1 + count] = r
                count = count + 1
        tables.row_listed[tid, 0] = count

    return gbe_row_lists


@functools.cache
def build_input_runs_kernel():
    """Kernel `gbe_input_runs`, one thread per node index j of the moving axis: splits the inputs
    (in index order) into runs that share that axis's cell, with non-decreasing weights, from the
    axis tables. An input outside the grid ends a run and joins none; one at weight 1 (the last
    cell of a bounded axis) is a run of its own whose low and high layers are both its node."""

    @wp.kernel(**_OPTIONS)
    def gbe_input_runs(axis: int, count: int, tables: AxisTables):
        j = wp.tid()
        r = int(0)
        open_run = int(0)
        first = int(0)
        low = int(0)
        high = int(0)
        first_f = float(0.0)
        last_f = float(0.0)
        for k in range(count):
            cell = tables.cells[(axis * count + k) * tables.points + j]
            lo = int(cell[1])
            hi = int(cell[2])
            f = cell[3]
            if open_run != 0 and (cell[0] == 0.0 or f >= 1.0 or lo != low or hi != high or f < last_f):
                tables.runs[r * tables.points + j] = wp.vec4i(first, k - 1, low, high)
                tables.run_weights[r * tables.points + j] = wp.vec2(first_f, last_f)
                r = r + 1
                open_run = 0
            if cell[0] == 0.0:
                continue
            if f >= 1.0:
                tables.runs[r * tables.points + j] = wp.vec4i(k, k, hi, hi)
                tables.run_weights[r * tables.points + j] = wp.vec2(f, f)
                r = r + 1
                continue
            if open_run == 0:
                open_run = 1
                first = k
                first_f = f
                low = lo
                high = hi
            last_f = f
        if open_run != 0:
            tables.runs[r * tables.points + j] = wp.vec4i(first, count - 1, low, high)
            tables.run_weights[r * tables.points + j] = wp.vec2(first_f, last_f)
            r = r + 1
        tables.run_counts[j] = r

    return gbe_input_runs


@functools.cache
def build_feasible_mask_kernel(n: int, m: int, dynamics, meshes: bool = False, input_points: tuple = ()):
    """Kernel `gbe_feasible_mask`, one thread per (node, `per` words of 32 inputs): bit k of the
    node's mask is 1 when f(x, u_k) lies outside every obstacle, and the node's `blocked` flag is 1
    when it lies inside one. Valid for every step when the obstacles are static and f ignores t
    (the solver checks both). The box of the thread's next states culls the obstacles once for
    its words (the cull's exact candidate list: the bits are the full test's for any box holding
    them), so a CPU thread takes all of a node's words (one cull, not one a word) and a GPU
    thread one word (four times the threads). Where `tables.box_inputs` lists inputs (a block-separable
    f on a Cartesian input grid: gbe_warp/args.py `box_inputs`), the box is theirs: their next
    states span every input's on every block, in a few evaluations of f instead of one an input.
    `input_points` (the stencil's Cartesian inputs, input axis a driving state axis a, the axis
    tables and their ranges built first): the box is the ranges' product and the bits come from
    the candidates' per-axis shares (obstacle_tests.AxisShares, the stencil's cull: the shape's own
    sum, bit for bit) — n · V shares a candidate instead of V^n evaluations of f and tests, and
    nothing at a node no candidate meets; a candidate without shares is tested input by input.
    Threads first.. (a slab: the CPU splits the build over threads)."""
    uvec = input_type(m)
    Scene = scene_struct(n)
    node_index = node_index_func(n)
    index_state = index_state_func(n)
    wrap = wrap_func(n)
    regions = region_funcs(n, meshes)
    contains, candidates, in_candidates = regions.contains, regions.candidates, regions.in_candidates
    vec = state_type(n)
    SHARED = len(input_points) == n
    THREE = n == 3
    if SHARED:
        split = axis_shares(n, m, tuple(input_points), meshes)
        shares = split.shares
        S_STRIDE, S_BOUNDS, S_FLAG = split.stride, split.bounds, split.flag
        S_FIRST, S_MID, S_LAST = split.offsets[0], split.offsets[1], split.offsets[n - 1]
        M0, INNER = int(input_points[0]), int(input_points[n - 1])
        MID = int(input_points[1]) if THREE else 1
        COUNT = M0 * MID * INNER
    else:
        shares, S_STRIDE, S_BOUNDS, S_FLAG, S_FIRST, S_MID, S_LAST = None, 0, 0, 0, 0, 0, 0
        M0, INNER, MID, COUNT = 1, 1, 1, 1
    WORDS = -(-COUNT // 32)
    Words = wp.types.vector(length=WORDS, dtype=wp.int32)

    @wp.func
    def all_outside(count: int) -> int:
        """The bits of `count` (1..32) inputs none of which is blocked."""
        if count >= 32:
            return ~0
        return (1 << count) - 1

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_feasible_mask(inputs: wp.array(dtype=uvec), scene: Scene, tables: AxisTables, per: int, first: int):
        tid = first + wp.tid()
        group = tid / scene.grid.nodes
        i = tid - group * scene.grid.nodes
        node = node_index(scene.grid, i)
        x = index_state(scene.grid, node)
        k_begin = group * per * 32
        k_end = wp.min(k_begin + per * 32, inputs.shape[0])
        if group == 0:
            tables.blocked[i] = wp.uint8(contains(scene.obstacles, x, 0.0))
        lo = vec()
        hi = vec()
        for a in range(n):
            lo[a] = wp.inf
            hi[a] = -wp.inf
        if wp.static(SHARED):
            for a in range(n):
                box = tables.ranges[a * tables.points + node[a]]
                lo[a] = box[0]
                hi[a] = box[1]
            cand = candidates(scene.obstacles, lo, hi, 1.0)
            sh = shares(cand, node, 0, inputs, scene, tables)
            if sh[S_FLAG] != 0.0:  # input k = (v_0 · MID + v_1) · INNER + v_last; the node's words at once
                words = Words()
                for w in range(WORDS):
                    words[w] = all_outside(COUNT - 32 * w)
                for c in range(cand[1]):
                    bound = sh[S_BOUNDS + c]
                    v0 = int(0)
                    while v0 < M0:
                        v1 = int(0)
                        while v1 < MID:
                            share = sh[c * S_STRIDE + S_FIRST + v0]
                            if wp.static(THREE):
                                share = share + sh[c * S_STRIDE + S_MID + v1]
                            k = (v0 * MID + v1) * INNER
                            for vj in range(INNER):  # unrolled by Warp
                                if share + sh[c * S_STRIDE + S_LAST + vj] < bound:
                                    words[(k + vj) / 32] = words[(k + vj) / 32] & ~(1 << ((k + vj) & 31))
                            v1 = v1 + 1
                        v0 = v0 + 1
                word = group * per
                while word * 32 < k_end:
                    tables.feasible[word * scene.grid.nodes + i] = words[word]
                    word = word + 1
                return
            for a in range(n):
                lo[a] = wp.inf
                hi[a] = -wp.inf
        samples = tables.box_inputs.shape[0]
        count = k_end - k_begin
        if samples > 0:
            count = samples
        for s in range(count):
            k = k_begin + s
            if samples > 0:
                k = tables.box_inputs[s]
            y = wrap(scene.grid, dynamics(x, inputs[k], 0, scene.dynamics_params))
            for a in range(n):
                lo[a] = wp.min(lo[a], y[a])
                hi[a] = wp.max(hi[a], y[a])
        cand = candidates(scene.obstacles, lo, hi, 1.0)
        word = group * per
        while word * 32 < k_end:
            bits = int(0)
            for k in range(word * 32, wp.min(word * 32 + 32, k_end)):
                y = wrap(scene.grid, dynamics(x, inputs[k], 0, scene.dynamics_params))
                if in_candidates(scene.obstacles, cand, y, 1.0) == 0:
                    bits = bits | (1 << (k - word * 32))
            tables.feasible[word * scene.grid.nodes + i] = bits
            word = word + 1

    return gbe_feasible_mask


@functools.cache
def build_node_flags_kernel(n: int, m: int, dynamics, meshes: bool = False):
    """Kernel `gbe_node_flags` (`StepPlan.node_flags`): the hoisted obstacle test's two answers
    a node, once per solve — bit 0 of `tables.blocked[i]` is 1 when node i is inside an obstacle,
    bit 1 when its next state's input-free axes (the same for every input) are. The step makes
    these tests at t and t + 1 with the same arithmetic; static obstacles and an f that ignores t
    (the plan checks both) give the same answers at every t. Threads first.. (a slab: the CPU
    splits the build over threads)."""
    uvec = input_type(m)
    Scene = scene_struct(n)
    node_state = node_state_func(n)
    wrap = wrap_func(n)
    contains = region_funcs(n, meshes).contains

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_node_flags(inputs: wp.array(dtype=uvec), scene: Scene, tables: AxisTables, first: int):
        i = first + wp.tid()
        x = node_state(scene.grid, i)
        y0 = wrap(scene.grid, dynamics(x, inputs[0], 0, scene.dynamics_params))
        inside = contains(scene.obstacles, x, 0.0)
        tables.blocked[i] = wp.uint8(inside | (contains(scene.obstacles, y0, 1.0) << 1))

    return gbe_node_flags
