"""User vector fields for tests/test_continuous.py (Warp compiles @wp.func from files)."""

import warp as wp

D = wp.types.vector(length=1, dtype=wp.float32)


@wp.func
def drift_in_time(x: wp.vec2, u: wp.types.vector(length=1, dtype=wp.float32), d: D, t: float,
                  params: wp.array(dtype=wp.float32)) -> wp.vec2:
    """ẋ0 = t (a field that reads the time), ẋ1 = u."""
    return wp.vec2(t, u[0])


@wp.func
def planar_velocity(x: wp.vec2, u: wp.vec2, d: D, t: float, params: wp.array(dtype=wp.float32)) -> wp.vec2:
    """ẋ = u: the planar single integrator, steered by its velocity."""
    return u
