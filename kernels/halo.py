"""How far along axis 0 a step reads V: the halo a slab of the grid needs from its neighbours
(gbe_warp/slabs.py). Exact, not estimated: every (node, input, disturbance) of the slab is moved
by f and the cell its interpolation reads is located as the step locates it."""

import functools

import warp as wp

from .games import disturbance_func
from .geometry import node_index_func, node_state_func, wrap_func
from .interpolation import locate_func
from .options import KERNEL_OPTIONS, module_options
from .scene import scene_struct
from .types import grid_struct, input_type


@functools.cache
def build_layer_reach_kernel(n: int, m: int, dynamics, disturbed: bool, q: int):
    """Kernel `gbe_layer_reach`, one thread per node first..: `reach_out[0]` (`[1]`) becomes at
    least how many axis-0 layers behind (ahead of) the node's own layer a next state's cell
    reaches, its zero-weight corner included. Next states outside the grid read nothing; on a
    periodic axis 0 a move counts the short way round."""
    uvec = input_type(m)
    Grid = grid_struct(n)
    Scene = scene_struct(n)
    node_state = node_state_func(n)
    node_index = node_index_func(n)
    wrap = wrap_func(n)
    locate = locate_func(n)
    disturbance = disturbance_func(n, q)
    DISTURBED = bool(disturbed)

    @wp.func
    def layer_offset(grid: Grid, own: int, j: int) -> int:
        d = j - own
        if grid.periodic[0] != 0:
            p = grid.points[0]
            if 2 * d > p:
                d = d - p
            elif 2 * d < -p:
                d = d + p
        return d

    @wp.kernel(module_options=module_options(n), **KERNEL_OPTIONS)
    def gbe_layer_reach(inputs: wp.array(dtype=uvec), t: int, scene: Scene, reach_out: wp.array(dtype=wp.int32),
                        first: int):
        i = first + wp.tid()
        grid = scene.grid
        x = node_state(grid, i)
        own = node_index(grid, i)[0]
        behind = int(0)
        ahead = int(0)
        count = int(1)
        if wp.static(DISTURBED):
            count = scene.disturbance_count
        for k in range(inputs.shape[0]):
            for jd in range(count):
                y = x
                if wp.static(DISTURBED):
                    y = wrap(grid, dynamics(x, inputs[k], disturbance(scene, jd), t, scene.dynamics_params))
                else:
                    y = wrap(grid, dynamics(x, inputs[k], t, scene.dynamics_params))
                cell = locate(grid, 0, y[0])
                if cell[0] != 0.0:
                    for c in range(2):
                        d = layer_offset(grid, own, int(cell[1 + c]))
                        behind = wp.max(behind, -d)
                        ahead = wp.max(ahead, d)
        wp.atomic_max(reach_out, 0, behind)
        wp.atomic_max(reach_out, 1, ahead)

    return gbe_layer_reach
