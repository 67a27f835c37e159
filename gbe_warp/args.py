"""The device-side arguments of a problem — the one host→device packing, shared by the sweep,
the rollout and the masks: inputs, the `Scene` struct (grid, regions, parameters) and the
`AxisTables` a plan needs."""

from __future__ import annotations

import functools

import numpy as np
import warp as wp

from . import _warp
from .grid import Grid
from .kernels.plan import StepPlan
from .plan import cartesian_points
from .problem import Problem
from .regions import Region
from .shapes import SHAPES


class DeviceArgs:
    """`inputs` (K, m) and `scene` of a problem on a device, with the plan's no-input index; with a
    slab's `window`, the scene's grid is the nodes that window holds."""

    def __init__(self, problem: Problem, device: str, plan: StepPlan, window=None):
        from .kernels.scene import scene_struct
        from .kernels.types import input_type

        n, m = problem.state_dim, problem.input_dim
        self.inputs = wp.array(problem.inputs.astype(np.float32), dtype=input_type(m), device=device)
        scene = scene_struct(n)()
        scene.grid = grid_args(problem.grid, window)
        scene.obstacles = region_args(problem.hard_obstacles, n, device)
        scene.target = region_args(problem.target, n, device)
        scene.keep_in = region_args(problem.keep_in, n, device)
        levels = problem.objective.obstacles_are_levels
        scene.avoid = region_args(problem.obstacles if levels else Region(), n, device)
        D = problem.disturbance
        scene.disturbances = _warp.float_array(D.values.ravel() if D is not None else (0.0,), device)
        scene.disturbance_weights = _warp.float_array(D.weights if D is not None else (1.0,), device)
        scene.disturbance_count = D.count if D is not None else 1
        scene.dynamics_params = _warp.float_array(problem.dynamics.params, device)
        scene.objective_params = _warp.float_array(problem.objective.kernel_params(n, m, problem.horizon), device)
        scene.no_input = plan.policy.no_input
        self.scene = scene
        self.no_input = plan.policy.no_input


def grid_args(grid: Grid, window=None):
    """The kernels' `GridArgs` of a grid, or of one slab's `window` of it (slabs.Window: the nodes
    a rank holds)."""
    from .kernels.fastdiv import divisor_magic
    from .kernels.status import MAX_INDEX
    from .kernels.types import grid_struct, index_type, multiplier_type, state_type

    n = grid.ndim
    vec, ivec = state_type(n), index_type(n)
    g = grid_struct(n)()
    magic = [divisor_magic(p) for p in grid.points]
    g.lower = vec(*grid.lower)
    g.upper = vec(*grid.upper)
    g.spacing = vec(*grid.spacing)
    g.inv_spacing = vec(*[1.0 / s for s in grid.spacing])
    g.points = ivec(*grid.points)
    g.points_magic = multiplier_type(n)(*[m for m, _ in magic])
    g.points_shift = ivec(*[s for _, s in magic])
    g.strides = ivec(*grid.strides)
    g.periodic = ivec(*[1 if p else 0 for p in grid.periodic])
    g.clamped = ivec(*[1 if c else 0 for c in grid.clamped])
    g.nodes = min(grid.size, MAX_INDEX) if window is None else window.nodes
    g.window_start = 0 if window is None else window.start
    return g


def region_args(region: Region, n: int, device: str):
    """The kernels' `Regions` of a region: every shape in one table, the rows of each kind, and
    each mesh shape's `wp.Mesh` on this device (built once per mesh and device, then reused)."""
    from .kernels.regions import regions_struct, starts_type

    table, starts = region.packed(n)
    r = regions_struct()()
    r.rows = wp.array(table, dtype=wp.float32, device=device)
    r.starts = starts_type()(*starts)
    ids = [device_mesh(s, str(device)).id if s.reads_meshes else 0 for kind in SHAPES for s in region.of_kind(kind)]
    r.meshes = wp.array(ids or [0], dtype=wp.uint64, device=device)
    return r


@functools.lru_cache(maxsize=32)
def device_mesh(shape, device: str):
    """The `wp.Mesh` (a BVH, with winding-number support) of a mesh shape on a device; the cache
    keeps it alive while kernels hold its id."""
    return wp.Mesh(points=wp.array(shape.vertices.astype(np.float32), dtype=wp.vec3, device=device),
                   indices=wp.array(shape.faces.astype(np.int32).ravel(), dtype=wp.int32, device=device),
                   support_winding_number=True)


def axis_tables_args(problem: Problem, plan: StepPlan | None, device: str, mask_words: int = 0,
                     nodes: int | None = None, node_flags: bool = False):
    """The `AxisTables` struct for `plan` (None: the empty tables of an off-grid rollout): axis
    tables of the plan's table axes, a feasibility mask of `mask_words` words a node, a byte a
    node for the mask's or the `node_flags`' node tests, and room for the input runs (one
    placeholder entry where there are none). `nodes`: the nodes the device holds (default the
    grid's; a slab's window in a distributed solve)."""
    from .kernels.plan import Interpolation
    from .kernels.types import AxisTables

    points = max(problem.grid.points) if plan is not None and plan.table_axes else 0
    size = problem.state_dim * points * problem.input_count
    nodes = (problem.grid.size if nodes is None else nodes) if mask_words or node_flags else 0
    run_inputs = problem.input_count if plan is not None and plan.interpolation is Interpolation.RUNS else 0
    tables = AxisTables()
    tables.cells = wp.zeros(max(1, size), dtype=wp.vec4, device=device)
    tables.states = wp.zeros(max(1, size), dtype=wp.float32, device=device)
    tables.points = int(points)
    tables.feasible = wp.zeros(max(1, mask_words * nodes), dtype=wp.int32, device=device)
    tables.words = int(mask_words)
    tables.blocked = wp.zeros(max(1, nodes), dtype=wp.uint8, device=device)
    tables.runs = wp.zeros(max(1, run_inputs * points), dtype=wp.vec4i, device=device)
    tables.run_weights = wp.zeros(max(1, run_inputs * points), dtype=wp.vec2, device=device)
    tables.run_counts = wp.zeros(max(1, points if run_inputs else 0), dtype=wp.int32, device=device)
    tables.listed = wp.zeros((1, 1), dtype=wp.int32, device=device)  # layer_lists.LayerLists replaces it
    tables.layers = 0
    tables.list_stride = 0
    tables.row_listed = wp.zeros((1, 1), dtype=wp.int32, device=device)  # layer_lists.LayerLists replaces it
    tables.row_lists = 0
    ranges = problem.state_dim * points if plan is not None and plan.input_points else 0
    tables.ranges = wp.zeros(max(1, ranges), dtype=wp.vec2, device=device)
    tables.box_inputs = wp.array(box_inputs(problem) if plan is not None else np.zeros(0, dtype=np.int32),
                                 dtype=wp.int32, device=device)
    return tables


def box_inputs(problem: Problem) -> np.ndarray:
    """The inputs whose next states bound every input's, for the box of a node's next states the
    mask and the cull build (kernels/tables.py, obstacle_tests.py):
    with a block-separable f (`Dynamics.blocks`: each block's next coordinates read the block and
    one input component) on a Cartesian input grid, input i of these steps every component to
    its value min(i, count - 1) at once, so max(counts) inputs give every block every next
    coordinate it takes over all the inputs — the same box, in 3 evaluations of f instead of 27
    (the 6-D). Empty: every input."""
    points = cartesian_points(problem.inputs)
    if not problem.dynamics.blocks or points is None:
        return np.zeros(0, dtype=np.int32)
    strides = [int(np.prod(points[c + 1:], dtype=np.int64)) for c in range(len(points))]
    samples = [sum(min(i, count - 1) * stride for count, stride in zip(points, strides)) for i in range(max(points))]
    return np.asarray(samples, dtype=np.int32)


def mask_words(problem: Problem) -> int:
    """32-bit words per node of the feasibility mask: one bit per input."""
    return -(-problem.input_count // 32)
