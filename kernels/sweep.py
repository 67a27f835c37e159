"""One step of the Generalized Bellman Equation as one fused kernel (paper eqn. generalize Bellman):

    V(x, t) = min over u in Γ(x,t) of φ_t(x, u, V(f(x, u, t), t + 1))

one thread per grid node, all inputs in a loop; Γ is tested at the exact next state
y = f(x, u, t): inside the non-periodic bounds, outside every obstacle at t + 1, and with a
finite interpolated value. Ties go to the lowest input index."""


import functools

import warp as wp

from .geometry import node_state_func, region_funcs, wrap_func
from .interpolation import interpolate_func
from .types import Regions, grid_struct, input_type

_OPTIONS = {"enable_backward": False, "module": "unique"}


def _module_options(n: int) -> dict:
    return {"max_unroll": max(2**n, 64)}


@functools.cache
def build_step_kernel(n: int, m: int, dynamics, stage, empty, policy_dtype=wp.int32):
    """Kernel `gbe_step` for state dimension n, input dimension m and the given `wp.func`s."""
    uvec = input_type(m)
    Grid = grid_struct(n)
    node_state = node_state_func(n)
    wrap = wrap_func(n)
    contains, keep_in_value = region_funcs(n)
    interpolate = interpolate_func(n)
    P = wp.array(dtype=wp.float32)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_step(
        value_next: wp.array(dtype=wp.float32),
        value_out: wp.array(dtype=wp.float32),
        policy_out: wp.array(dtype=policy_dtype),
        inputs: wp.array(dtype=uvec),
        t: int,
        grid: Grid,
        obstacles: Regions,
        target: Regions,
        keep_in: Regions,
        dynamics_params: P,
        objective_params: P,
        infeasible_value: float,
        no_input: int,
    ):
        i = wp.tid()
        x = node_state(grid, i)
        now = float(t)
        if contains(obstacles, x, now) != 0:
            value_out[i] = infeasible_value
            policy_out[i] = policy_dtype(no_input)
            return
        in_target = contains(target, x, now)
        g = keep_in_value(keep_in, x, now)
        later = float(t + 1)
        best = float(wp.inf)
        best_input = int(-1)
        for k in range(inputs.shape[0]):
            u = inputs[k]
            y = wrap(grid, dynamics(x, u, t, dynamics_params))
            if contains(obstacles, y, later) != 0:
                continue
            z = interpolate(value_next, 0, grid, y)
            if wp.isinf(z):
                continue
            c = stage(x, u, t, z, in_target, g, objective_params)
            if c < best:
                best = c
                best_input = k
        if best_input < 0:
            value_out[i] = empty(x, t, in_target, g, objective_params)
            policy_out[i] = policy_dtype(no_input)
        else:
            value_out[i] = best
            policy_out[i] = policy_dtype(best_input)

    return gbe_step


@functools.cache
def build_terminal_kernel(n: int, terminal):
    """Kernel `gbe_terminal`: V(x, T) = φ_T(x), infeasible inside obstacles at T."""
    Grid = grid_struct(n)
    node_state = node_state_func(n)
    contains, keep_in_value = region_funcs(n)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def gbe_terminal(
        value_out: wp.array(dtype=wp.float32),
        horizon: int,
        grid: Grid,
        obstacles: Regions,
        target: Regions,
        keep_in: Regions,
        objective_params: wp.array(dtype=wp.float32),
        infeasible_value: float,
    ):
        i = wp.tid()
        x = node_state(grid, i)
        now = float(horizon)
        if contains(obstacles, x, now) != 0:
            value_out[i] = infeasible_value
            return
        value_out[i] = terminal(
            x, horizon, contains(target, x, now), keep_in_value(keep_in, x, now), objective_params
        )

    return gbe_terminal


@functools.cache
def build_node_mask_kernel(n: int):
    """Kernel `region_mask`: 1 on grid nodes inside a region at time t (for masks and viewers)."""
    Grid = grid_struct(n)
    node_state = node_state_func(n)
    contains, _ = region_funcs(n)

    @wp.kernel(module_options=_module_options(n), **_OPTIONS)
    def region_mask(mask_out: wp.array(dtype=wp.uint8), t: int, grid: Grid, region: Regions):
        i = wp.tid()
        mask_out[i] = wp.uint8(contains(region, node_state(grid, i), float(t)))

    return region_mask
