"""The `STENCIL` interpolation of the step plan: V(·, t + 1) read one axis at a time over the
node's window of cells, for every input of the node at once.

When every state axis is separable and driven by the input axis of the same number, and the
inputs are the Cartesian product of per-axis values (the integrator: the paper's point mass),
the cell and weight of axis a depend on x_a and on the value of input axis a alone (the axis
tables). A node's next states then read V on a small window of cells (at most WINDOW per axis),
and the multilinear blends of all its inputs factor into one pass per axis, the fastest input
axis first: for 5³ inputs and a 3-cell window, 3·3·5 + 3·5·5 + 125 one-axis lerps a node instead
of 125 eight-corner blends.

Corners without a value (+inf, docs/semantics.md) are left out as the blend leaves them out:
where the first pass reads such a cell, each pass also carries Σ w, the weight of the corners that
hold a value, and the value is divided by it only where some corner was left out (Σ w is then
below 1; it is exactly 1 otherwise, since weights are snapped away from 0 and 1, types.SNAP). A
node whose window is wider than WINDOW on some axis (a large input, a periodic seam) returns
ok = 0 and takes the layer cache instead (input_search.py). The sums are the blend's in another
order: float32 rounding only (tests/test_plans.py, against the float64 reference).

The loops over the values of an input axis run to the plan's `input_points`, compile-time
constants, as `while` loops: Warp leaves them alone and the C++ compiler unrolls them and keeps
the partial sums in registers (2.7× faster on the CPU backend than the same loops over a count
read at run time, BENCHMARKS.md); the last pass's innermost loop, over the fastest input axis,
is unrolled by Warp itself, so that its values' cells are constant offsets.
So a new input grid shape compiles a new kernel; new values of the inputs do not.

With the cull, a node's next states are tested against its candidate shapes from their per-axis
shares (obstacle_tests.AxisShares) inside the last pass."""

import functools

import warp as wp

from .floats import infinite
from .loads import load_contiguous
from .geometry import window_layer_func
from .regions import candidate_type
from .scene import scene_struct
from .types import AxisTables, grid_struct, index_type, input_type, state_type

#: Cells per axis a node's next states may span for the stencil (wider: the layer cache).
WINDOW = 4

#: The most values an input axis may have for the stencil (its partial sums are
#: WINDOW · values^(n − 1) floats a node: 1 KB at 3 axes of 8 values).
MAX_VALUES = {2: 16, 3: 8}


@functools.cache
def stencil_search_func(n: int, points: tuple, slab: bool, consider, axis_shares=None, masked: bool = False):
    """`stencil_search(value_next, base, inputs, k_begin, k_end, x, y0, node, t, in_target, levels,
    scene, tables, cand) -> vec3(ok, best value, best input or -1)` over the inputs k_begin..k_end − 1,
    `points[c]` values of input axis c (the last fastest in the input index), each driving state
    axis c. `consider(best, k, z, x, y0, node, t, in_target, levels, scene, tables, inputs, cand)
    -> best` is the plan's per-input part (obstacle test, φ_t, the strict < that keeps the lowest
    index); it sees only inputs whose next state reads a value. ok = 0: a window is too wide and
    nothing was searched. One function, so that the node's partial sums stay in its frame (a
    wp.func takes its arguments by value). `axis_shares` (obstacle_tests.AxisShares, the cull's
    separable test): where a node's candidate shapes all have one, its next states are tested from
    the shapes' per-axis shares here, and `consider` is told not to test (its last argument 0).
    `masked` (the solve's feasibility mask, cand[0] the node's index in it): a row of inputs takes
    its bits from the mask at once, and `consider` is told not to test either."""
    if n not in MAX_VALUES or len(points) != n or max(points) > MAX_VALUES[n]:
        raise ValueError(f"the stencil takes 2 or 3 axes of at most {MAX_VALUES.get(n)} values, got {points}")
    THREE = n == 3
    M0, M1 = int(points[0]), int(points[1])
    M2 = int(points[2]) if THREE else 1
    MLAST = M2 if THREE else M1
    MID, INNER = (M1, M2) if THREE else (1, M1)
    LAST = n - 1
    CAP = MAX_VALUES[n]
    Cells = wp.types.vector(length=n * CAP, dtype=wp.int32)
    Weights = wp.types.vector(length=n * CAP, dtype=wp.float32)
    FirstSums = wp.types.vector(length=WINDOW * WINDOW * CAP if THREE else WINDOW * CAP, dtype=wp.float32)
    RowBits = wp.types.vector(length=CAP * CAP if THREE else CAP, dtype=wp.int32)
    SecondSums = wp.types.vector(length=WINDOW * CAP * CAP if THREE else 1, dtype=wp.float32)
    POINTS = wp.constant(wp.vec3i(M0, M1, M2))
    vec = state_type(n)
    ivec = index_type(n)
    uvec = input_type(n)
    Scene = scene_struct(n)
    Grid = grid_struct(n)
    cvec = candidate_type()
    window_layer = window_layer_func(n)
    SLAB = bool(slab)
    SHARED = axis_shares is not None
    MASKED = bool(masked)
    shares = axis_shares.shares if SHARED else None
    S_STRIDE = axis_shares.stride if SHARED else 0
    S_BOUNDS = axis_shares.bounds if SHARED else 0
    S_FLAG = axis_shares.flag if SHARED else 0
    S_FIRST, S_MID = (axis_shares.offsets[0], axis_shares.offsets[1]) if SHARED else (0, 0)
    S_LAST = axis_shares.offsets[LAST] if SHARED else 0

    @wp.func
    def layer_offset(grid: Grid, j: int) -> int:
        """Where layer j of axis 0 is in V: a slab reads it through its window of layers."""
        if wp.static(SLAB):
            return window_layer(grid, j) * grid.strides[0]
        return j * grid.strides[0]

    @wp.func
    def pass_value(s_low: float, s_high: float, f: float) -> float:
        """between_layers without its branches (on the CPU they cost 7-12 % of the point masses'
        step): a weight of 0 or 1 has both cells the same (the window's low = high there), so
        s_low + f (s_high - s_low) is then s_low exactly; the values are finite (a cell without a
        value is read as 0 of weight 0 first)."""
        return s_low + f * (s_high - s_low)

    @wp.func
    def mask_row(feasible: wp.array(dtype=wp.int32), nodes: int, at: int, k: int) -> int:
        """The mask's bits of inputs k .. k + INNER - 1 of node `at` (bit k % 32 of word k / 32), in
        bits 0 ..: the first word shifted down — its sign fills the top — and, where the row goes on
        in the next word, cut to its 32 - k % 32 bits below the next word's."""
        word = k / 32
        shift = k & 31
        bits = feasible[word * nodes + at] >> shift
        if shift + INNER > 32:
            bits = (bits & ((1 << (32 - shift)) - 1)) | (feasible[(word + 1) * nodes + at] << (32 - shift))
        return bits

    @wp.func
    def stencil_search(value_next: wp.array(dtype=wp.float32), base: int, inputs: wp.array(dtype=uvec), k_begin: int,
                       k_end: int, x: vec, y0: vec, node: ivec, t: int, in_target: int, levels: wp.vec3,
                       scene: Scene, tables: AxisTables, cand: cvec) -> wp.vec3:
        grid = scene.grid
        count = inputs.shape[0]
        if k_begin != 0 or k_end != count:  # the stencil searches every input of a node (one block)
            return wp.vec3(0.0, wp.inf, -1.0)
        low = Cells()
        high = Cells()
        frac = Weights()
        start = wp.vec3i()
        width = wp.vec3i()
        # Per input axis c: each value's cells relative to the window (frac −1: it leaves the grid).
        stride = count
        for c in range(n):
            m = POINTS[c]
            stride = stride / m
            first = int(2147483647)
            last = int(-1)
            v = int(0)
            while v < m:
                cell = tables.cells[(c * count + v * stride) * tables.points + node[c]]
                q = c * CAP + v
                frac[q] = -1.0
                if cell[0] != 0.0:
                    f = cell[3]
                    if f < 1.0:
                        first = wp.min(first, int(cell[1]))
                        last = wp.max(last, int(cell[1]))
                    if f > 0.0:
                        first = wp.min(first, int(cell[2]))
                        last = wp.max(last, int(cell[2]))
                    # Both cells in the window: the one a weight of 0 or 1 leaves out is the other.
                    low[q] = int(cell[1])
                    high[q] = int(cell[2])
                    if f >= 1.0:
                        low[q] = high[q]
                    if f <= 0.0:
                        high[q] = low[q]
                    frac[q] = f
                v = v + 1
            if last < first:  # every value of this input axis leaves the grid: no input is admissible
                return wp.vec3(1.0, wp.inf, -1.0)
            if last - first + 1 > WINDOW:
                return wp.vec3(0.0, wp.inf, -1.0)
            start[c] = first
            width[c] = last - first + 1
            v = int(0)
            while v < m:
                low[c * CAP + v] = low[c * CAP + v] - first
                high[c * CAP + v] = high[c * CAP + v] - first
                v = v + 1
        stride_1 = grid.strides[1]
        stride_last = grid.strides[LAST]
        # First pass, over the fastest input axis: part[(i0 · WINDOW + i1) · CAP + v] (three axes)
        # or part[i0 · CAP + v] (two). Made as if every cell it reads held a value, summing the
        # lerps: a lerp that read an empty cell (+inf) is +inf or NaN (0 · inf at a weight of 0), and
        # so is then the sum. Where the sum is not finite the pass is made again carrying Σ w
        # (`holes`). Where no cell read was empty both ways give the same sums bit for bit (every
        # weight is then exactly 1), so the second way is only slower (a sum that overflowed
        # would only take it needlessly).
        part = FirstSums()
        part_w = FirstSums()
        rows = 1
        if wp.static(THREE):
            rows = width[1]
        holes = int(0)
        total = float(0.0)
        while holes < 2:
            for i0 in range(width[0]):
                for i1 in range(rows):
                    row = base + layer_offset(grid, start[0] + i0) + start[LAST] * stride_last
                    slot = i0 * CAP
                    if wp.static(THREE):
                        row = row + (start[1] + i1) * stride_1
                        slot = (i0 * WINDOW + i1) * CAP
                    # Unrolled; a value that leaves the grid reads nothing (its cells mean nothing).
                    for v in range(MLAST):
                        f = frac[LAST * CAP + v]
                        if f >= 0.0:
                            z_low = load_contiguous(value_next, row + low[LAST * CAP + v] * stride_last)
                            z_high = load_contiguous(value_next, row + high[LAST * CAP + v] * stride_last)
                            if holes == 0:
                                lerp = pass_value(z_low, z_high, f)
                                part[slot + v] = lerp
                                total = total + lerp
                            else:
                                w_low = float(1.0)
                                w_high = float(1.0)
                                if infinite(z_low):
                                    z_low = 0.0
                                    w_low = 0.0
                                if infinite(z_high):
                                    z_high = 0.0
                                    w_high = 0.0
                                part[slot + v] = pass_value(z_low, z_high, f)
                                part_w[slot + v] = pass_value(w_low, w_high, f)
            if holes != 0 or total - total == 0.0:  # finite: no cell read was empty
                break
            holes = 1
        # Second pass (three axes), over the middle input axis: sums[(i0 · CAP + v1) · CAP + v2].
        sums = SecondSums()
        sums_w = SecondSums()
        if wp.static(THREE):
            for i0 in range(width[0]):
                v1 = int(0)
                while v1 < M1:
                    f = frac[CAP + v1]
                    if f >= 0.0:
                        at_low = (i0 * WINDOW + low[CAP + v1]) * CAP
                        at_high = (i0 * WINDOW + high[CAP + v1]) * CAP
                        out = (i0 * CAP + v1) * CAP
                        # Every value of the fastest axis (unrolled): both cells are in the
                        # window, and the last pass reads only the values that stay on the grid.
                        for v2 in range(M2):
                            sums[out + v2] = pass_value(part[at_low + v2], part[at_high + v2], f)
                        if holes != 0:
                            for v2 in range(M2):
                                sums_w[out + v2] = pass_value(part_w[at_low + v2], part_w[at_high + v2], f)
                    v1 = v1 + 1
        # The last pass, over the slowest input axis, input by input in index order; the fastest
        # input axis innermost, its loop unrolled (its values' cells are then constant offsets).
        best = wp.vec2(wp.inf, -1.0)
        SIZE = CAP
        if wp.static(THREE):
            SIZE = CAP * CAP
        # Whether the rows below test the next states against the obstacles — from the mask, or from
        # the candidate shapes' per-axis shares (a sum and a compare a next state) — so that
        # `consider` need not.
        tested_here = int(0)
        if wp.static(MASKED):
            tested_here = 1
        n_shapes = int(0)
        if wp.static(SHARED):
            sh = shares(cand, node, t, inputs, scene, tables)
            if sh[S_FLAG] != 0.0:
                tested_here = 1
                n_shapes = cand[1]
        inner_ok = int(0)  # bit vi: value vi of the fastest input axis keeps the next state on the grid
        vi = int(0)
        while vi < INNER:
            if frac[LAST * CAP + vi] >= 0.0:
                inner_ok = inner_ok | (1 << vi)
            vi = vi + 1
        # Each row of inputs' admissible values of the fastest input axis, bit vi: on the grid, and
        # outside the obstacles by the mask's bits k .. k + INNER - 1 or by the candidates' shares
        # ((s_0 + s_1) + s_last[vi] < bound, the shape's own sum in its order, clears bit vi). Once a
        # row, not once an input, and an input whose bit is clear reads no value.
        rows_ok = RowBits()
        v0 = int(0)
        while v0 < M0:
            v1 = int(0)
            while v1 < MID:
                k = (v0 * MID + v1) * INNER
                row_ok = inner_ok
                if wp.static(MASKED):
                    row_ok = row_ok & mask_row(tables.feasible, grid.nodes, cand[0], k)
                if wp.static(SHARED):
                    for c in range(n_shapes):
                        share = sh[c * S_STRIDE + S_FIRST + v0]
                        if wp.static(THREE):
                            share = share + sh[c * S_STRIDE + S_MID + v1]
                        bound = sh[S_BOUNDS + c]
                        for vj in range(INNER):  # unrolled by Warp
                            if share + sh[c * S_STRIDE + S_LAST + vj] < bound:
                                row_ok = row_ok & ~(1 << vj)
                rows_ok[v0 * MID + v1] = row_ok
                v1 = v1 + 1
            v0 = v0 + 1
        # The rows' bases below are wp.max(·, 0) of cells that are never negative: so the C++
        # compiler knows the vector indices are not, and drops each read's negative-index wrap
        # (113 instructions fewer; the moving point mass 0.96×, BENCHMARKS.md; the same at the
        # second pass or the first: no gain).
        if holes == 0:  # two copies of the loop: one test of `holes` a node, not one an input
            v0 = int(0)
            while v0 < M0:
                f = frac[v0]
                if f >= 0.0:
                    base_low = wp.max(low[v0], 0) * SIZE
                    base_high = wp.max(high[v0], 0) * SIZE
                    v1 = int(0)
                    while v1 < MID:
                        slot = int(0)
                        if wp.static(THREE):
                            slot = v1 * CAP
                        if not wp.static(THREE) or frac[CAP + v1] >= 0.0:
                            k = (v0 * MID + v1) * INNER
                            row_ok = rows_ok[v0 * MID + v1]
                            for vi in range(INNER):  # unrolled by Warp
                                if (row_ok >> vi) & 1 != 0:
                                    at_low = base_low + slot + vi
                                    at_high = base_high + slot + vi
                                    z = float(0.0)
                                    if wp.static(THREE):
                                        z = pass_value(sums[at_low], sums[at_high], f)
                                    else:
                                        z = pass_value(part[at_low], part[at_high], f)
                                    best = consider(best, k + vi, z, x, y0, node, t, in_target, levels, scene,
                                                    tables, inputs, cand, 1 - tested_here)
                        v1 = v1 + 1
                v0 = v0 + 1
        else:  # Σ w only where the first pass read a cell without a value
            v0 = int(0)
            while v0 < M0:
                f = frac[v0]
                if f >= 0.0:
                    base_low = wp.max(low[v0], 0) * SIZE
                    base_high = wp.max(high[v0], 0) * SIZE
                    v1 = int(0)
                    while v1 < MID:
                        slot = int(0)
                        if wp.static(THREE):
                            slot = v1 * CAP
                        if not wp.static(THREE) or frac[CAP + v1] >= 0.0:
                            k = (v0 * MID + v1) * INNER
                            row_ok = rows_ok[v0 * MID + v1]
                            for vi in range(INNER):  # unrolled by Warp
                                if (row_ok >> vi) & 1 != 0:
                                    at_low = base_low + slot + vi
                                    at_high = base_high + slot + vi
                                    z = float(0.0)
                                    weight = float(0.0)
                                    if wp.static(THREE):
                                        z = pass_value(sums[at_low], sums[at_high], f)
                                        weight = pass_value(sums_w[at_low], sums_w[at_high], f)
                                    else:
                                        z = pass_value(part[at_low], part[at_high], f)
                                        weight = pass_value(part_w[at_low], part_w[at_high], f)
                                    if weight > 0.0:  # else every corner of this next state holds no value
                                        if weight != 1.0:
                                            z = z / weight
                                        best = consider(best, k + vi, z, x, y0, node, t, in_target, levels,
                                                        scene, tables, inputs, cand, 1 - tested_here)
                        v1 = v1 + 1
                v0 = v0 + 1
        return wp.vec3(1.0, best[0], best[1])

    return stencil_search
