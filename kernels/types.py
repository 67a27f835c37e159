"""Warp types shared by all kernels, made once per dimension and cached so they are identical objects.
(The region and scene structs are in regions.py and scene.py.)"""


import functools

import warp as wp

#: Fractional grid coordinates within this many cells of a node count as on the node. It makes
#: moves that land on nodes exact (no 1e-7 weight on a neighbour, which could be +inf).
SNAP = 1.0e-4


@functools.cache
def state_type(n: int):
    """The `wp.vec` of a state with n coordinates (wp.vec2/3/4 are the same types for n = 2..4)."""
    return wp.types.vector(length=n, dtype=wp.float32)


@functools.cache
def input_type(m: int):
    return wp.types.vector(length=m, dtype=wp.float32)


@functools.cache
def index_type(n: int):
    return wp.types.vector(length=n, dtype=wp.int32)


@functools.cache
def multiplier_type(n: int):
    """A vector of fastdiv.py's multipliers, one an axis."""
    return wp.types.vector(length=n, dtype=wp.uint32)


@functools.cache
def grid_struct(n: int):
    """Kernel view of a `Grid`: origin, spacing, node counts, row-major strides, periodic flags.

    `nodes` are the nodes this device holds: all of them, or one slab's window of axis-0 layers
    in a distributed solve (gbe_warp/slabs.py), whose local layer 0 is grid layer `window_start`
    (mod the axis: a periodic axis 0 wraps), 0 for a whole grid. Only window-local flat indices
    appear in the kernels, so a grid of more than 2³¹ nodes runs when each window has fewer.
    `points_magic` and `points_shift` divide by each axis's node count (fastdiv.py)."""
    vec = state_type(n)
    ivec = index_type(n)
    uvec = multiplier_type(n)

    @wp.struct
    class GridArgs:
        lower: vec
        upper: vec
        spacing: vec
        inv_spacing: vec
        points: ivec
        points_magic: uvec
        points_shift: ivec
        strides: ivec
        periodic: ivec
        clamped: ivec
        nodes: wp.int32
        window_start: wp.int32

    return GridArgs


@wp.struct
class AxisTables:
    """What the solver tabulates ahead of the step kernel (kernels/sweep.py).

    Per step, for the separable axes (`gbe_axis_table`): grid cell (in_bounds, low, high, frac)
    and next coordinate, at [(axis · K + input) · points + node index]. Once per solve, for
    static obstacles and time-invariant dynamics (`gbe_feasible_mask`): bit k % 32 of
    `feasible[(k / 32) · nodes + node]` is 1 when f(x, u_k) is outside every obstacle, and
    `blocked[node]` is 1 when the node itself is inside one (with the hoisted test's node flags
    instead: bit 0 that, bit 1 the node's next state inside one). Once per solve, for the input runs
    (`gbe_input_runs`): run r of node index j on the moving axis is `runs[r · points + j]` =
    (first input, last input, low node, high node), `run_weights` at the same place the weights of
    its first and last input (read once a run, not from `cells`), `run_counts[j]` of them. Per step, the
    layer lists of a cull (`listed`), every step's at once where they fit; with them the stencil's
    per-axis ranges of the next states (`ranges`)."""

    cells: wp.array(dtype=wp.vec4)
    states: wp.array(dtype=wp.float32)
    points: int
    feasible: wp.array(dtype=wp.int32)
    words: int
    blocked: wp.array(dtype=wp.uint8)
    runs: wp.array(dtype=wp.vec4i)
    run_weights: wp.array(dtype=wp.vec2)  # each run's first and last input's weight, beside `runs`
    run_counts: wp.array(dtype=wp.int32)
    #: For a cull of spheres (gbe_warp/layer_lists.py): at step t, row t · list_stride + L + j
    #: holds (count, rows...) of the obstacle rows that may meet a next state of axis-0 layer j at
    #: t + 1, row t · list_stride + j those that may hold one of its nodes at t; `layers` = L, 0
    #: when not listed; `list_stride` = 2L when every step's lists are held, 0 when one block
    #: serves (static spheres, or refilled each step).
    listed: wp.array2d(dtype=wp.int32)
    layers: int
    list_stride: int
    #: The same for each (axis-0, axis-1) row of the grid (`gbe_row_lists`, refilled each step from
    #: the layer lists): row j0 · P1 + j1 for its nodes at t, R + that row for its next states at
    #: t + 1; `row_lists` = R = P0 · P1, 0 when not listed.
    row_listed: wp.array2d(dtype=wp.int32)
    row_lists: int
    #: For the stencil's cull (`gbe_axis_ranges`): the least and greatest next coordinate of axis a
    #: over the values of input axis a, at node index j: `ranges[a · points + j]`.
    ranges: wp.array(dtype=wp.vec2)
    #: Inputs whose next states span every input's (a block-separable f on a Cartesian input grid:
    #: gbe_warp/args.py `box_inputs`), for the box of a node's next states that the mask and the
    #: cull build; empty: every input's.
    box_inputs: wp.array(dtype=wp.int32)


@functools.cache
def disturbance_type(q: int):
    """The `wp.vec` of a disturbance with q coordinates (length 1, all zero, for a problem without one)."""
    return wp.types.vector(length=max(int(q), 1), dtype=wp.float32)
