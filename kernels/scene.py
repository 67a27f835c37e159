"""The `Scene` struct: everything a step reads besides the values and the inputs, by role."""

import functools

import warp as wp

from .regions import regions_struct
from .types import grid_struct


@functools.cache
def scene_struct(n: int):
    """The grid, the obstacles that carve X_t, the target S, the keep-in sets of g_t, the numbers
    of the dynamics and of the objective, what an infeasible node holds, and the no-input index."""
    Grid = grid_struct(n)
    Regions = regions_struct()

    @wp.struct
    class Scene:
        grid: Grid
        obstacles: Regions
        target: Regions
        keep_in: Regions
        dynamics_params: wp.array(dtype=wp.float32)
        objective_params: wp.array(dtype=wp.float32)
        no_input: wp.int32

    return Scene
