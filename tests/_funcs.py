"""User-style `@wp.func`s for the tests (Warp needs them in a file)."""

import warp as wp

vec1 = wp.types.vector(length=1, dtype=wp.float32)


@wp.func
def sqrt_example_dynamics(x: vec1, u: vec1, t: int, params: wp.array(dtype=wp.float32)) -> vec1:
    """The paper's §5 system: x(t+1) = 2 if u = 0.5 else 1."""
    if u[0] < 0.75:
        return vec1(2.0)
    return vec1(1.0)


@wp.func
def abs_cost_stage(
    x: wp.vec2, u: vec1, t: int, z: float, in_target: int, keep_in: float, params: wp.array(dtype=wp.float32)
) -> float:
    """A user objective: φ_t = |x1| + params[0] |u| + z."""
    return wp.abs(x[0]) + params[0] * wp.abs(u[0]) + z


@wp.func
def abs_cost_terminal(x: wp.vec2, t: int, in_target: int, keep_in: float, params: wp.array(dtype=wp.float32)) -> float:
    return wp.abs(x[0]) + wp.abs(x[1])


@wp.func
def damped_pendulum(x: wp.vec2, u: vec1, t: int, params: wp.array(dtype=wp.float32)) -> wp.vec2:
    """User dynamics: a pendulum step with dt = params[0] (angle periodic)."""
    dt = params[0]
    return wp.vec2(x[0] + dt * x[1], x[1] + dt * (-wp.sin(x[0]) - 0.1 * x[1] + u[0]))


@wp.func
def drifting_integrator(x: vec1, u: vec1, t: int, params: wp.array(dtype=wp.float32)) -> vec1:
    """User dynamics that read t: x + u · (1 + params[0] · t) (separable, not time-invariant)."""
    return vec1(x[0] + u[0] * (1.0 + params[0] * float(t)))
