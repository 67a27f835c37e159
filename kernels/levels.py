"""The node terms every objective map reads, computed once per node (not per input):
`in_target` and `levels` = (g_t(x) of the keep-in regions, the signed distance l(x) to the
target, the avoid level −(signed distance to the avoid set)). The two distances are computed
only for plans whose objective reads them (the level-set objectives, `StepPlan.distances`)."""

import functools

import warp as wp

from .regions import region_funcs
from .scene import scene_struct
from .types import state_type


@functools.cache
def node_levels_func(n: int, distances: bool, meshes: bool = False):
    """`node_levels(scene, x, t) -> vec3`."""
    vec = state_type(n)
    Scene = scene_struct(n)
    regions = region_funcs(n, meshes)
    keep_in_value, signed_distance = regions.keep_in_value, regions.signed_distance
    DISTANCES = bool(distances)

    @wp.func
    def node_levels(scene: Scene, x: vec, t: float) -> wp.vec3:
        levels = wp.vec3(keep_in_value(scene.keep_in, x, t), 0.0, 0.0)
        if wp.static(DISTANCES):
            levels[1] = signed_distance(scene.target, x, t)
            levels[2] = -signed_distance(scene.avoid, x, t)
        return levels

    return node_levels
