"""The plan's obstacle tests, one piece per `ObstacleTest`, all with the same two `wp.func`s:

    prepare(x, y0, node, k_begin, k_end, t, inputs, scene, tables) -> cand
        once per node: cand[0] = 1 when every next state is blocked (HOIST); the mask's base
        index (MASK); the cull's candidate shapes (CULL)
    blocked(cand, k, y, t, scene, tables) -> int
        per input: 1 when y = f(x, u_k, t) lies inside an obstacle at t + 1

Each is exact: the cull lists every shape that meets the box of all the node's next states."""

import functools

import warp as wp

from .geometry import node_lookup_funcs
from .moves import move_funcs
from .plan import ObstacleTest
from .regions import CANDIDATES, candidate_type, region_funcs
from .scene import scene_struct
from .types import AxisTables, index_type, input_type, state_type


@functools.cache
def obstacle_test_funcs(test: ObstacleTest, n: int, m: int, dynamics, free_axes: tuple, table_axes: tuple,
                        meshes: bool = False, input_points: tuple = (), node_flags: bool = False):
    """`input_points` (the stencil's Cartesian inputs, input axis a driving state axis a): the
    cull's box of all next states is the product of each axis's range over its own values,
    read from the per-axis ranges (tables.build_axis_ranges_kernel: n loads a node instead of Π of
    the values; the same box). `node_flags`: the hoisted test is bit 1 of the node's byte in
    `tables.blocked` (`StepPlan.node_flags`: the same test, made once per solve)."""
    vec = state_type(n)
    ivec = index_type(n)
    uvec = input_type(m)
    Scene = scene_struct(n)
    cvec = candidate_type()
    regions = region_funcs(n, meshes)
    contains, candidates, in_candidates = regions.contains, regions.candidates, regions.in_candidates
    candidates_listed = regions.candidates_listed
    next_state, _ = move_funcs(n, m, dynamics, free_axes, table_axes)
    _, local_index = node_lookup_funcs(n)
    TEST = test
    PER_AXIS = len(input_points) == n
    ROWS = PER_AXIS and n >= 3  # the row lists (gbe_warp/layer_lists.py) exist for the stencil's cull only
    FLAGS = bool(node_flags)

    @wp.func
    def prepare(x: vec, y0: vec, node: ivec, k_begin: int, k_end: int, t: int, inputs: wp.array(dtype=uvec),
                scene: Scene, tables: AxisTables) -> cvec:
        cand = cvec()
        if wp.static(TEST == ObstacleTest.HOIST):
            if wp.static(FLAGS):
                cand[0] = (int(tables.blocked[local_index(scene.grid, node)]) >> 1) & 1
            else:
                cand[0] = contains(scene.obstacles, y0, float(t + 1))
        if wp.static(TEST == ObstacleTest.MASK):
            cand[0] = local_index(scene.grid, node)  # the node's index in the device's nodes (a slab's window)
        if wp.static(TEST == ObstacleTest.CULL):
            lo = vec()
            hi = vec()
            for a in range(n):
                lo[a] = wp.inf
                hi[a] = -wp.inf
            if wp.static(PER_AXIS):
                for a in range(n):
                    box = tables.ranges[a * tables.points + node[a]]
                    lo[a] = box[0]
                    hi[a] = box[1]
            else:
                # Over every input: the few whose next states span them all (args.py box_inputs), if any.
                samples = tables.box_inputs.shape[0]
                count = k_end - k_begin
                if samples > 0 and k_begin == 0 and k_end == inputs.shape[0]:
                    count = samples
                else:
                    samples = 0
                for s in range(count):
                    k = k_begin + s
                    if samples > 0:
                        k = tables.box_inputs[s]
                    y = next_state(x, y0, node, k, t, inputs, scene, tables)
                    for a in range(n):
                        lo[a] = wp.min(lo[a], y[a])
                        hi[a] = wp.max(hi[a], y[a])
            listed = int(0)
            if wp.static(ROWS):
                if tables.row_lists > 0:  # the rows that can meet this grid row's next states (the same list)
                    at = tables.row_lists + node[0] * scene.grid.points[1] + node[1]
                    cand = candidates_listed(scene.obstacles, tables.row_listed, at, lo, hi, float(t + 1))
                    listed = 1
            if listed == 0:
                if tables.layers > 0:  # the rows that can meet this layer's next states (the same list)
                    at = t * tables.list_stride + tables.layers + node[0]
                    cand = candidates_listed(scene.obstacles, tables.listed, at, lo, hi, float(t + 1))
                else:
                    cand = candidates(scene.obstacles, lo, hi, float(t + 1))
        return cand

    @wp.func
    def blocked(cand: cvec, k: int, y: vec, t: int, scene: Scene, tables: AxisTables) -> int:
        if wp.static(TEST == ObstacleTest.MASK):
            return 1 - ((tables.feasible[(k / 32) * scene.grid.nodes + cand[0]] >> (k & 31)) & 1)
        if wp.static(TEST == ObstacleTest.CULL):
            return in_candidates(scene.obstacles, cand, y, float(t + 1))
        if wp.static(TEST == ObstacleTest.EACH):
            return contains(scene.obstacles, y, float(t + 1))
        return 0

    return prepare, blocked


class AxisShares:
    """The cull's separable test for the stencil (`input_points`: input axis a drives state axis a
    through the axis tables). For each candidate shape c of a node, `shares(cand, node, t, inputs,
    scene, tables)` returns its share at every value v of every axis a, at
    `c * stride + offsets[a] + v`, its bound at `bounds + c`, and at `flag` 1 when every candidate
    has such a test (spheres, boxes; shapes/base.py) — 0 (test each next state instead) otherwise
    or when the candidate list overflowed. The next state of input (v_0, v_1, …) is then inside
    candidate c exactly when ((s_0[v_0] + s_1[v_1]) + …) < bound: the shape's own sum, bit for bit;
    a node's V^n next states cost n · V shares a candidate instead of V^n tests."""

    def __init__(self, n: int, m: int, input_points: tuple, meshes: bool):
        ivec = index_type(n)
        uvec = input_type(m)
        regions = region_funcs(n, meshes)
        axis_term_row, term_bound_row = regions.axis_term_row, regions.term_bound_row
        Scene = scene_struct(n)
        cvec = candidate_type()
        points = [int(p) for p in input_points]
        self.offsets = tuple(sum(points[:a]) for a in range(n))
        self.stride = sum(points)
        self.bounds = CANDIDATES * self.stride
        self.flag = self.bounds + CANDIDATES
        Shares = wp.types.vector(length=self.flag + 1, dtype=wp.float32)
        POINTS = wp.constant(wp.vec4i(*(points + [1] * 4)[:4]))
        OFFSETS = wp.constant(wp.vec4i(*(list(self.offsets) + [0] * 4)[:4]))
        STRIDE, BOUNDS, FLAG = self.stride, self.bounds, self.flag

        @wp.func
        def shares(cand: cvec, node: ivec, t: int, inputs: wp.array(dtype=uvec), scene: Scene,
                   tables: AxisTables) -> Shares:
            out = Shares()
            count = cand[1]
            if count < 0:
                return out
            if count == 0:  # most nodes: nothing to test
                out[FLAG] = 1.0
                return out
            at = float(t + 1)
            for c in range(count):
                bound = term_bound_row(scene.obstacles, cand[2 + c], at)
                if bound == -wp.inf:
                    return out
                out[BOUNDS + c] = bound
            n_inputs = inputs.shape[0]
            stride = n_inputs
            for a in range(n):
                stride = stride / POINTS[a]
                v = int(0)
                while v < POINTS[a]:
                    ya = tables.states[(a * n_inputs + v * stride) * tables.points + node[a]]
                    for c in range(count):
                        out[c * STRIDE + OFFSETS[a] + v] = axis_term_row(scene.obstacles, cand[2 + c], a, ya, at)
                    v = v + 1
            out[FLAG] = 1.0
            return out

        self.shares = shares


@functools.cache
def axis_shares(n: int, m: int, input_points: tuple, meshes: bool = False) -> AxisShares:
    return AxisShares(n, m, input_points, meshes)
