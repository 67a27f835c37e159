"""Continuous-time models ẋ = F(x, u, d, t, params) made discrete: x(t+1) = x(t) integrated over dt
by a fixed-step method, with the common dynamics signature f(x, u, t, params) -> vec_n.

dt is read from the parameter array (after the model's own numbers, so F sees its params from
index 0): a new dt reuses the compiled kernel. t is the step index; F gets the time t·dt + s·h
of each stage. A model with a disturbance of q coordinates becomes f(x, u, d, t, params), d held
constant over the step (games.py passes each d of the set); without one F gets a zero vector of
length 1."""

import functools

import warp as wp

from .types import disturbance_type, input_type, state_type

METHODS = ("euler", "midpoint", "rk4")


@functools.cache
def _integrate_func(F, n: int, m: int, q: int, method: str, substeps: int, own_params: int):
    """integrate(x, u, d, t, params): `substeps` steps of `method`, h = dt / substeps, dt = params[own_params]."""
    vec = state_type(n)
    uvec = input_type(m)
    dvec = disturbance_type(q)
    STEPS = int(substeps)
    DT = int(own_params)
    EULER, MIDPOINT = method == "euler", method == "midpoint"

    @wp.func
    def integrate(x: vec, u: uvec, d: dvec, t: int, params: wp.array(dtype=wp.float32)) -> vec:
        dt = params[DT]
        h = dt / float(STEPS)
        y = x
        for s in range(STEPS):
            time = float(t) * dt + float(s) * h
            if wp.static(EULER):
                y = y + h * F(y, u, d, time, params)
            elif wp.static(MIDPOINT):
                k1 = F(y, u, d, time, params)
                y = y + h * F(y + (0.5 * h) * k1, u, d, time + 0.5 * h, params)
            else:
                k1 = F(y, u, d, time, params)
                k2 = F(y + (0.5 * h) * k1, u, d, time + 0.5 * h, params)
                k3 = F(y + (0.5 * h) * k2, u, d, time + 0.5 * h, params)
                k4 = F(y + h * k3, u, d, time + h, params)
                y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return y

    return integrate


@functools.cache
def integrated_func(F, n: int, m: int, method: str, substeps: int, own_params: int, q: int = 0):
    """The discrete map of F: f(x, u, t, params), or f(x, u, d, t, params) when q > 0."""
    vec = state_type(n)
    uvec = input_type(m)
    dvec = disturbance_type(q)
    integrate = _integrate_func(F, n, m, q, method, substeps, own_params)
    if q > 0:
        return integrate

    @wp.func
    def integrated(x: vec, u: uvec, t: int, params: wp.array(dtype=wp.float32)) -> vec:
        return integrate(x, u, dvec(), t, params)

    return integrated


@wp.func
def unicycle(x: wp.vec3, u: wp.vec2, d: wp.types.vector(length=1, dtype=wp.float32), t: float,
             params: wp.array(dtype=wp.float32)) -> wp.vec3:
    """The unicycle / Dubins car: ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω, u = (v, ω)."""
    return wp.vec3(u[0] * wp.cos(x[2]), u[0] * wp.sin(x[2]), u[1])


@functools.cache
def double_integrator_field(axes: int):
    """(p, v) with p, v in R^axes: ṗ = v, v̇ = u."""
    vec = state_type(2 * axes)
    uvec = input_type(axes)
    A = int(axes)

    @wp.func
    def double_integrator(x: vec, u: uvec, d: wp.types.vector(length=1, dtype=wp.float32), t: float,
                          params: wp.array(dtype=wp.float32)) -> vec:
        dx = vec()
        for i in range(A):
            dx[i] = x[A + i]
            dx[A + i] = u[i]
        return dx

    return double_integrator


@wp.func
def pendulum(x: wp.vec2, u: wp.types.vector(length=1, dtype=wp.float32), d: wp.types.vector(length=1, dtype=wp.float32),
             t: float, params: wp.array(dtype=wp.float32)) -> wp.vec2:
    """The inverted pendulum, θ = 0 upright: θ̇ = ω, ω̇ = (g/l) sin θ − b ω + u / (m l²);
    params = [g/l, b, 1/(m l²)]."""
    return wp.vec2(x[1], params[0] * wp.sin(x[0]) - params[1] * x[1] + params[2] * u[0])


@wp.func
def air3d(x: wp.vec3, u: wp.types.vector(length=1, dtype=wp.float32), d: wp.types.vector(length=1, dtype=wp.float32),
          t: float, params: wp.array(dtype=wp.float32)) -> wp.vec3:
    """Air3D (Mitchell, Bayen & Tomlin 2005) in the evader's frame: the pursuer at (x, y) with
    relative heading ψ; u the evader's turn rate, d the pursuer's; params = [v_evader, v_pursuer,
    ω_evader max, ω_pursuer max], u and d in [-1, 1] scaled by their maxima."""
    a = params[2] * u[0]
    b = params[3] * d[0]
    return wp.vec3(-params[0] + params[1] * wp.cos(x[2]) + a * x[1], params[1] * wp.sin(x[2]) - a * x[0], b - a)
