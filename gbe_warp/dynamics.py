"""Dynamics x(t+1) = f(x, u, t): built-in models and user `@wp.func`s.

A user function has the signature
`f(x: wp.vec(n), u: wp.vec(m), t: int, params: wp.array(dtype=float)) -> wp.vec(n)`;
numbers live in `params`, so changing them never recompiles a kernel."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .errors import ProblemError

MODELS = ("integrator", "dubins", "switched", "linear")


@dataclass(frozen=True)
class Dynamics:
    """A model: its `wp.func`, its dimensions and the numbers it reads from `params`."""

    name: str
    state_dim: int
    input_dim: int
    func: Any
    params: tuple[float, ...] = ()
    #: Axes of f(x, u, t) that do not depend on u: the kernel computes them once per node.
    input_free_axes: tuple[int, ...] = ()
    #: Separable axes: y_a depends on x_a, u and t only (not on the other coordinates), so the
    #: solver may tabulate it per (node index on axis a, input) once per step.
    separable_axes: tuple[int, ...] = ()
    #: f does not read t: with static obstacles, which inputs are admissible at a node is the
    #: same every step, so the solver tests the obstacles once per solve instead of once per step.
    time_invariant: bool = False
    #: For each state axis, the one input component its next coordinate reads (-1: none, or
    #: several). With every axis separable and driven by its own component (the integrator),
    #: the solver interpolates V one axis at a time (kernels/passes.py).
    axis_inputs: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", tuple(float(p) for p in self.params))
        axes = tuple(sorted({int(a) for a in self.input_free_axes}))
        if any(not 0 <= a < self.state_dim for a in axes):
            raise ProblemError("dynamics", f"input_free_axes {axes} must be axes 0..{self.state_dim - 1}")
        object.__setattr__(self, "input_free_axes", axes)
        separable = tuple(sorted({int(a) for a in self.separable_axes}))
        if any(not 0 <= a < self.state_dim for a in separable):
            raise ProblemError("dynamics", f"separable_axes {separable} must be axes 0..{self.state_dim - 1}")
        object.__setattr__(self, "separable_axes", separable)
        if not 1 <= self.state_dim <= 6:
            raise ProblemError("dynamics", f"state dimension must be 1 to 6, got {self.state_dim}")
        if not 1 <= self.input_dim <= 3:
            raise ProblemError("dynamics", f"input dimension must be 1 to 3, got {self.input_dim}")
        drive = tuple(int(c) for c in self.axis_inputs)
        if drive and (len(drive) != self.state_dim or any(not -1 <= c < self.input_dim for c in drive)):
            raise ProblemError("dynamics", f"axis_inputs {drive} needs one entry per state axis, each -1 or an input "
                                           f"component 0..{self.input_dim - 1}")
        object.__setattr__(self, "axis_inputs", drive)


def integrator(n: int) -> Dynamics:
    """x + u in n dimensions (the paper's 3-D point mass when n = 3)."""
    from .kernels.dynamics import integrator_func

    if not 1 <= n <= 3:
        raise ProblemError("dynamics.model", f"integrator needs 1 to 3 state axes (inputs are 1-3-D), got {n}")
    return Dynamics("integrator", n, n, integrator_func(n), separable_axes=tuple(range(n)),
                    time_invariant=True, axis_inputs=tuple(range(n)))


def dubins(speed: float = 0.1, wheelbase: float = 1.0 / 6.0) -> Dynamics:
    """The paper's Dubins car: x3' = x3 + speed / wheelbase · tan(u)."""
    from .kernels.dynamics import dubins as func

    if not np.isfinite(speed):
        raise ProblemError("dynamics.speed", "must be a finite number")
    if not (np.isfinite(wheelbase) and wheelbase > 0):
        raise ProblemError("dynamics.wheelbase", f"must be a positive number, got {wheelbase}")
    return Dynamics("dubins", 3, 1, func, (speed, wheelbase), input_free_axes=(0, 1), separable_axes=(2,),
                    time_invariant=True)


def switched() -> Dynamics:
    """The paper's switched 2-D system of §7.1 (no parameters)."""
    from .kernels.dynamics import switched as func

    return Dynamics("switched", 2, 1, func, input_free_axes=(0,), time_invariant=True)


def linear(A: Sequence[Sequence[float]], B: Sequence[Sequence[float]]) -> Dynamics:
    """x(t+1) = A x + B u."""
    from .kernels.dynamics import linear_func

    A = np.asarray(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    if B.ndim == 1:
        B = B[:, None]
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ProblemError("dynamics.A", f"must be a square matrix, got shape {A.shape}")
    if B.ndim != 2 or B.shape[0] != A.shape[0]:
        raise ProblemError("dynamics.B", f"must have {A.shape[0]} rows (one per state), got shape {B.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ProblemError("dynamics.A", "A and B must be finite")
    n, m = B.shape
    if not 1 <= m <= 3:
        raise ProblemError("dynamics.B", f"input dimension must be 1 to 3, got {m}")
    free = tuple(i for i in range(n) if not np.any(B[i]))
    separable = tuple(i for i in range(n) if not np.any(np.delete(A[i], i)))
    drive = tuple(int(np.flatnonzero(B[i])[0]) if np.count_nonzero(B[i]) == 1 else -1 for i in range(n))
    return Dynamics("linear", n, m, linear_func(n, m), tuple(A.ravel()) + tuple(B.ravel()), input_free_axes=free,
                    separable_axes=separable, time_invariant=True, axis_inputs=drive)


def custom(
    func: Any,
    state_dim: int,
    input_dim: int,
    params: Sequence[float] = (),
    name: str = "custom",
    input_free_axes: Sequence[int] = (),
    separable_axes: Sequence[int] = (),
    time_invariant: bool = False,
    axis_inputs: Sequence[int] = (),
) -> Dynamics:
    """Wrap a user `@wp.func` f(x, u, t, params) -> x'. Declare `input_free_axes` (axes of the
    next state that do not depend on u), `separable_axes` (axes whose next coordinate depends
    only on that coordinate, u and t) and `time_invariant` (f ignores t) to let the kernel move
    work out of the input loop; `axis_inputs` (per state axis, the one input component it reads,
    or -1) with every axis separable lets it interpolate one axis at a time."""
    return Dynamics(name, int(state_dim), int(input_dim), func, tuple(params), tuple(input_free_axes),
                    tuple(separable_axes), bool(time_invariant), tuple(axis_inputs))
