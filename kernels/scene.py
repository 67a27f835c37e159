"""The `Scene` struct: everything a step reads besides the values and the inputs, by role."""

import functools

import warp as wp

from .regions import regions_struct
from .types import grid_struct


@functools.cache
def scene_struct(n: int):
    """The grid, the obstacles that carve X_t, the target S, the keep-in sets of g_t, the avoid
    set of the level-set objectives (their obstacles, which then carve nothing), the numbers of
    the dynamics and of the objective, the disturbance set D (J rows of q numbers, flat, and
    their weights: probabilities, or 1 in a worst-case game), and the no-input index."""
    Grid = grid_struct(n)
    Regions = regions_struct()

    @wp.struct
    class Scene:
        grid: Grid
        obstacles: Regions
        target: Regions
        keep_in: Regions
        avoid: Regions
        dynamics_params: wp.array(dtype=wp.float32)
        objective_params: wp.array(dtype=wp.float32)
        disturbances: wp.array(dtype=wp.float32)
        disturbance_weights: wp.array(dtype=wp.float32)
        disturbance_count: wp.int32
        no_input: wp.int32

    return Scene
