"""Built-in dynamics x(t+1) = f(x, u, t) as `wp.func`s with the common signature
`f(x: vec_n, u: vec_m, t: int, params: wp.array(dtype=float)) -> vec_n`, and for a model with a
disturbance of q coordinates `f(x, u, d: vec_q, t, params)` (kernels/games.py calls those)."""


import functools

import warp as wp

from .types import disturbance_type, input_type, state_type


@functools.cache
def integrator_func(n: int):
    """x + u (the paper's 3-D point mass, eqn. dyn: king dynamics, in any dimension)."""
    vec = state_type(n)
    uvec = input_type(n)

    @wp.func
    def integrator(x: vec, u: uvec, t: int, params: wp.array(dtype=wp.float32)) -> vec:
        return x + u

    return integrator


@wp.func
def dubins(
    x: wp.vec3, u: wp.types.vector(length=1, dtype=wp.float32), t: int, params: wp.array(dtype=wp.float32)
) -> wp.vec3:
    """The paper's Dubins car (eqn. dyn: dubin): params = [speed v, wheelbase L]."""
    v = params[0]
    return wp.vec3(x[0] + v * wp.cos(x[2]), x[1] + v * wp.sin(x[2]), x[2] + v / params[1] * wp.tan(u[0]))


@wp.func
def switched(
    x: wp.vec2, u: wp.types.vector(length=1, dtype=wp.float32), t: int, params: wp.array(dtype=wp.float32)
) -> wp.vec2:
    """The paper's switched 2-D system (eqn. nex: inv 1)."""
    if 1.0 - (x[0] - 1.0) * (x[0] - 1.0) - x[1] * x[1] <= 0.0:
        return wp.vec2(x[0], (0.5 + u[0]) * x[0] - 0.1 * x[1])
    return wp.vec2(x[1], 0.2 * x[0] - (0.1 + u[0]) * x[1] + x[1] * x[1])


@functools.cache
def linear_func(n: int, m: int):
    """A x + B u with params = A (n×n, row-major) then B (n×m, row-major)."""
    vec = state_type(n)
    uvec = input_type(m)

    @wp.func
    def linear(x: vec, u: uvec, t: int, params: wp.array(dtype=wp.float32)) -> vec:
        y = vec()
        for i in range(n):
            acc = float(0.0)
            for j in range(n):
                acc += params[i * n + j] * x[j]
            for j in range(m):
                acc += params[n * n + i * m + j] * u[j]
            y[i] = acc
        return y

    return linear


@functools.cache
def linear_disturbed_func(n: int, m: int, q: int):
    """A x + B u + E d with params = A (n×n), B (n×m), then E (n×q), each row-major."""
    vec = state_type(n)
    uvec = input_type(m)
    dvec = disturbance_type(q)
    linear = linear_func(n, m)

    @wp.func
    def linear_disturbed(x: vec, u: uvec, d: dvec, t: int, params: wp.array(dtype=wp.float32)) -> vec:
        y = linear(x, u, t, params)
        for i in range(n):
            for j in range(q):
                y[i] = y[i] + params[n * n + n * m + i * q + j] * d[j]
        return y

    return linear_disturbed


@functools.cache
def evaluate_kernel(n: int, m: int, func, q: int = 0):
    """Kernel `gbe_evaluate`: next states f(x_i, u_i, [d_i,] t_i) of a batch (gbe_warp.dynamics.evaluate)."""
    vec = state_type(n)
    uvec = input_type(m)
    dvec = disturbance_type(q)
    DISTURBED = q > 0

    @wp.kernel(enable_backward=False, module="unique")
    def gbe_evaluate(x: wp.array(dtype=vec), u: wp.array(dtype=uvec), d: wp.array(dtype=dvec),
                     t: wp.array(dtype=wp.int32), params: wp.array(dtype=wp.float32), y_out: wp.array(dtype=vec)):
        i = wp.tid()
        if wp.static(DISTURBED):
            y_out[i] = func(x[i], u[i], d[i], t[i], params)
        else:
            y_out[i] = func(x[i], u[i], t[i], params)

    return gbe_evaluate
