"""Dynamics x(t+1) = f(x, u, t): built-in models and user `@wp.func`s.

A user function has the signature
`f(x: wp.vec(n), u: wp.vec(m), t: int, params: wp.array(dtype=float)) -> wp.vec(n)`;
numbers live in `params`, so changing them never recompiles a kernel.

`MODELS` lists the built-in models a scene file can name, with the parameters each takes;
`builtin(name, state_dim, **params)` builds one for a grid of `state_dim` axes."""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from .errors import ProblemError
from .grid import MAX_STATE_DIM

#: The most input axes a model may take.
MAX_INPUT_DIM = 4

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
        if not 1 <= self.state_dim <= MAX_STATE_DIM:
            raise ProblemError("dynamics", f"state dimension must be 1 to {MAX_STATE_DIM}, got {self.state_dim}")
        if not 1 <= self.input_dim <= MAX_INPUT_DIM:
            raise ProblemError("dynamics", f"input dimension must be 1 to {MAX_INPUT_DIM}, got {self.input_dim}")
        drive = tuple(int(c) for c in self.axis_inputs)
        if drive and (len(drive) != self.state_dim or any(not -1 <= c < self.input_dim for c in drive)):
            raise ProblemError("dynamics", f"axis_inputs {drive} needs one entry per state axis, each -1 or an input "
                                           f"component 0..{self.input_dim - 1}")
        object.__setattr__(self, "axis_inputs", drive)

    def check_input_dim(self, k: int, key: str) -> None:
        """A ProblemError at `key` (an input, or a per-axis list of an input grid) unless its `k`
        entries are one per input axis of this model."""
        if k != self.input_dim:
            raise ProblemError(key, f"has {_many(k, 'entry', 'entries')} but model {self.name!r} takes "
                                    f"{_many(self.input_dim, 'input axis', 'input axes')}")


def integrator(n: int) -> Dynamics:
    """x + u in n dimensions (the paper's 3-D point mass when n = 3)."""
    from .kernels.dynamics import integrator_func

    if not 1 <= n <= MAX_INPUT_DIM:
        raise ProblemError("states.lower", f"model 'integrator' takes one input per state axis and inputs have 1 to "
                                           f"{MAX_INPUT_DIM} axes; the state has {n}"
                           + (" (use model 'linear')" if n > MAX_INPUT_DIM else ""))
    return Dynamics("integrator", n, n, integrator_func(n), separable_axes=tuple(range(n)),
                    time_invariant=True, axis_inputs=tuple(range(n)))


def dubins(speed: float = 0.1, wheelbase: float = 1.0 / 6.0) -> Dynamics:
    """The paper's Dubins car: x3' = x3 + speed / wheelbase · tan(u)."""
    from .kernels.dynamics import dubins as func

    speed = _number(speed, "dynamics.speed")
    wheelbase = _number(wheelbase, "dynamics.wheelbase")
    if not wheelbase > 0:
        raise ProblemError("dynamics.wheelbase", f"must be a positive number, got {wheelbase:g}")
    return Dynamics("dubins", 3, 1, func, (speed, wheelbase), input_free_axes=(0, 1), separable_axes=(2,),
                    time_invariant=True)


def switched() -> Dynamics:
    """The paper's switched 2-D system of §7.1 (no parameters)."""
    from .kernels.dynamics import switched as func

    return Dynamics("switched", 2, 1, func, input_free_axes=(0,), time_invariant=True)


def linear(A: Sequence[Sequence[float]], B: Sequence[Sequence[float]]) -> Dynamics:
    """x(t+1) = A x + B u."""
    from .kernels.dynamics import linear_func

    A = _matrix(A, "dynamics.A")
    B = _matrix(B, "dynamics.B", column_ok=True)
    if A.shape[0] != A.shape[1]:
        raise ProblemError("dynamics.A", f"has {_many(A.shape[0], 'row')} of {_many(A.shape[1], 'entry', 'entries')}; "
                                         "expected a square matrix")
    if B.shape[0] != A.shape[0]:
        raise ProblemError("dynamics.B", f"has {_many(B.shape[0], 'row')}; expected {A.shape[0]} (one per state axis)")
    n, m = B.shape
    if not 1 <= m <= MAX_INPUT_DIM:
        raise ProblemError("dynamics.B", f"has {_many(m, 'column')}; inputs have 1 to {MAX_INPUT_DIM} axes")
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
    dynamics = Dynamics(name, int(state_dim), int(input_dim), func, tuple(params), tuple(input_free_axes),
                        tuple(separable_axes), bool(time_invariant), tuple(axis_inputs))
    from ._user_funcs import check_wp_func, dynamics_signature

    check_wp_func(func, "dynamics.func", *dynamics_signature(dynamics.state_dim, dynamics.input_dim))
    return dynamics


@dataclass(frozen=True)
class BuiltinModel:
    """A model a scene file names: `build(state_dim, **params)` makes its `Dynamics` for a grid
    of `state_dim` axes from the named `params` (the keys beside `model` in `[dynamics]`);
    `state_dim` is its fixed state dimension (None: whatever `build` accepts)."""

    build: Callable[..., Dynamics]
    params: tuple[str, ...] = ()
    state_dim: int | None = None


def _linear_model(state_dim: int, A: Any = None, B: Any = None) -> Dynamics:
    for key, value in (("A", A), ("B", B)):
        if value is None:
            raise ProblemError(f"dynamics.{key}", "missing; model 'linear' needs A (n×n) and B (n×m): x' = A x + B u")
    rows = _matrix(A, "dynamics.A").shape[0]
    if rows != state_dim:
        raise ProblemError("dynamics.A", f"has {_many(rows, 'row')}; expected {state_dim} (one per state axis)")
    return linear(A, B)


MODELS: dict[str, BuiltinModel] = {
    "integrator": BuiltinModel(integrator),
    "dubins": BuiltinModel(lambda n, **params: dubins(**params), ("speed", "wheelbase"), state_dim=3),
    "switched": BuiltinModel(lambda n: switched(), state_dim=2),
    "linear": BuiltinModel(_linear_model, ("A", "B")),
}


def builtin_model(name: str) -> BuiltinModel:
    """The registry entry of the built-in model `name`."""
    if name not in MODELS:
        close = difflib.get_close_matches(name, list(MODELS), n=1, cutoff=0.6)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise ProblemError("dynamics.model", f"unknown model {name!r}; {hint}expected one of {', '.join(MODELS)}")
    return MODELS[name]


def builtin(name: str, state_dim: int, **params) -> Dynamics:
    """The built-in model `name` for a grid of `state_dim` axes, e.g. `builtin("dubins", 3, speed=0.2)`."""
    model = builtin_model(name)
    for key in params:
        if key not in model.params:
            takes = ", ".join(model.params) or "none"
            raise ProblemError(f"dynamics.{key}", f"not a parameter of model {name!r} (its parameters: {takes})")
    if model.state_dim is not None and state_dim != model.state_dim:
        raise ProblemError("states.lower", f"has {_many(state_dim, 'axis', 'axes')} but model {name!r} has "
                                           f"{model.state_dim} state axes")
    return model.build(state_dim, **params)


def _number(value: Any, key: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ProblemError(key, f"expected a number, got {value!r}") from None
    if not np.isfinite(x):
        raise ProblemError(key, f"must be a finite number, got {x}")
    return x


_MATRIX = "expected a matrix as a list of rows of numbers, e.g. [[1, 0], [0, 1]]"


def _matrix(value: Any, key: str, column_ok: bool = False) -> np.ndarray:
    """A finite 2-D float64 array (a flat list is one column when `column_ok`)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        rows = value if isinstance(value, (list, tuple)) else []
        widths = [len(row) if isinstance(row, (list, tuple)) else 1 for row in rows]
        bad = next((i for i, w in enumerate(widths) if w != widths[0]), None)
        if bad is None:
            raise ProblemError(key, _MATRIX) from None
        raise ProblemError(f"{key}[{bad}]", f"has {_many(widths[bad], 'entry', 'entries')} but the first row "
                                            f"has {widths[0]}") from None
    if arr.ndim == 1 and column_ok:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.size == 0:
        raise ProblemError(key, _MATRIX)
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        i, j = bad[0]
        raise ProblemError(f"{key}[{i}][{j}]", f"must be a finite number, got {arr[i, j]}")
    return arr


def _many(k: int, one: str, many: str | None = None) -> str:
    return f"{k} {one if k == 1 else many or one + 's'}"
