"""The user `@wp.func`s of the paper's examples (Warp compiles functions from files, so they
live here and not in strings). No `from __future__ import annotations` in this module: Warp
reads the annotations as types."""

import warp as wp

vec1 = wp.types.vector(length=1, dtype=wp.float32)


@wp.func
def sqrt_dynamics(x: vec1, u: vec1, t: int, params: wp.array(dtype=wp.float32)) -> vec1:
    """Paper §5 (MSOP sqrt): x(t+1) = 2 if u = 0.5, 1 if u = 1 (the midpoint 0.75 separates them)."""
    if u[0] < 0.75:
        return vec1(2.0)
    return vec1(1.0)


@wp.func
def lemma_forced_stage(
    x: vec1, u: vec1, t: int, z: float, in_target: int, keep_in: float, params: wp.array(dtype=wp.float32)
) -> float:
    """A *forced* backward decomposition of the Lemma's cost (paper §4):
    φ_t(x, u, z) = c_t(u) + max(d(x), z) with c_t(u) = params[t] · u and d(x) = x.
    It is monotone in z, but composing it does not give J = Σ c_s(u_s) + max_s d(x_s)."""
    return params[t] * u[0] + wp.max(x[0], z)


@wp.func
def lemma_forced_terminal(
    x: vec1, t: int, in_target: int, keep_in: float, params: wp.array(dtype=wp.float32)
) -> float:
    """φ_T(x) = d(x) = x."""
    return x[0]


@wp.func
def lemma_augmented_dynamics(x: wp.vec2, u: vec1, t: int, params: wp.array(dtype=wp.float32)) -> wp.vec2:
    """The Lemma's system with its running maximum as a second state: (x, m) -> (x + u, max(m, x + u))."""
    y = x[0] + u[0]
    return wp.vec2(y, wp.max(x[1], y))


@wp.func
def lemma_augmented_stage(
    x: wp.vec2, u: vec1, t: int, z: float, in_target: int, keep_in: float, params: wp.array(dtype=wp.float32)
) -> float:
    """Additive cost on the augmented state: φ_t = c_t(u) + z, c_t(u) = params[t] · u."""
    return params[t] * u[0] + z


@wp.func
def lemma_augmented_terminal(
    x: wp.vec2, t: int, in_target: int, keep_in: float, params: wp.array(dtype=wp.float32)
) -> float:
    """φ_T(x, m) = m = max_s d(x(s))."""
    return x[1]
