"""Dynamics x(t+1) = f(x, u, t): built-in models and user `@wp.func`s, discrete or continuous.

A user function has the signature
`f(x: wp.vec(n), u: wp.vec(m), t: int, params: wp.array(dtype=float)) -> wp.vec(n)`, or with a
disturbance of q coordinates `f(x, u, d: wp.vec(q), t, params)` (`disturbance_dim` = q; the
problem then takes a disturbance set, disturbance.py); numbers live in `params`, so changing
them never recompiles a kernel. A continuous-time model
ẋ = F(x, u, d, t, params) becomes such an f by integrating F over dt (`continuous`; the
unicycle, double integrator and pendulum are built in); the kernels never know the difference.

`MODELS` lists the built-in models a scene file can name, with the parameters each takes;
`builtin(name, state_dim, **params)` builds one for a grid of `state_dim` axes."""

from __future__ import annotations

import difflib
import numbers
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
    #: The coordinates of the disturbance f reads (0: f(x, u, t, params) reads none).
    disturbance_dim: int = 0
    #: Blocks of state axes (a partition of them) whose next coordinates read only the block's own
    #: coordinates, t and one input component, `block_inputs[b]` (-1: none); () when f has no
    #: such structure. With two blocks or more the solver interpolates V one block at a time
    #: (the block passes, kernels/passes.py: the 6-D double integrator's (p_i, v_i) pairs).
    blocks: tuple[tuple[int, ...], ...] = ()
    block_inputs: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", tuple(float(p) for p in self.params))
        object.__setattr__(self, "disturbance_dim", _disturbance_dim(self.disturbance_dim))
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
        blocks, inputs = _whole_numbers(self.blocks, "dynamics.blocks", 2), _whole_numbers(self.block_inputs,
                                                                                          "dynamics.block_inputs", 1)
        blocks = tuple(tuple(sorted(block)) for block in blocks)
        if blocks:
            axes = sorted(a for block in blocks for a in block)
            if axes != list(range(self.state_dim)) or any(not block for block in blocks):
                raise ProblemError("dynamics.blocks", f"{blocks} must hold every state axis 0..{self.state_dim - 1} "
                                                      "once, in non-empty blocks")
            driven = [c for c in inputs if c >= 0]
            if len(inputs) != len(blocks) or any(not -1 <= c < self.input_dim for c in inputs) \
                    or len(driven) != len(set(driven)):
                raise ProblemError("dynamics.block_inputs", f"{inputs} needs one entry per block, each -1 or an input "
                                                            f"component 0..{self.input_dim - 1} driving one block only")
        elif inputs:
            raise ProblemError("dynamics.block_inputs", "goes with blocks")
        object.__setattr__(self, "blocks", blocks)
        object.__setattr__(self, "block_inputs", inputs)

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
                    time_invariant=True, axis_inputs=tuple(range(n)), blocks=tuple((a,) for a in range(n)),
                    block_inputs=tuple(range(n)))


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


def linear(A: Sequence[Sequence[float]], B: Sequence[Sequence[float]], E: Sequence[Sequence[float]] | None = None
           ) -> Dynamics:
    """x(t+1) = A x + B u, or A x + B u + E d with a disturbance matrix E (n × q)."""
    from .kernels.dynamics import linear_disturbed_func, linear_func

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
    if E is None:
        blocks, block_inputs = linear_blocks(A, B)
        return Dynamics("linear", n, m, linear_func(n, m), tuple(A.ravel()) + tuple(B.ravel()), input_free_axes=free,
                        separable_axes=separable, time_invariant=True, axis_inputs=drive, blocks=blocks,
                        block_inputs=block_inputs)
    E = _matrix(E, "dynamics.E", column_ok=True)
    if E.shape[0] != n:
        raise ProblemError("dynamics.E", f"has {_many(E.shape[0], 'row')}; expected {n} (one per state axis)")
    from .disturbance import MAX_DISTURBANCE_DIM

    if not 1 <= E.shape[1] <= MAX_DISTURBANCE_DIM:
        raise ProblemError("dynamics.E", f"has {_many(E.shape[1], 'column')}; disturbances have 1 to "
                                         f"{MAX_DISTURBANCE_DIM} coordinates")
    q = E.shape[1]
    return Dynamics("linear", n, m, linear_disturbed_func(n, m, q), tuple(A.ravel()) + tuple(B.ravel()) + tuple(E.ravel()),
                    input_free_axes=free, separable_axes=separable, time_invariant=True, axis_inputs=drive,
                    disturbance_dim=q)


def linear_blocks(A: np.ndarray, B: np.ndarray) -> tuple[tuple[tuple[int, ...], ...], tuple[int, ...]]:
    """The blocks of x' = A x + B u: the connected groups of axes that A couples, each with the one
    input column its rows of B read (-1: none); ((), ()) when a group reads two columns or two
    groups read the same one (then f has no block structure the passes can use)."""
    n = A.shape[0]
    group = list(range(n))

    def root(a: int) -> int:
        while group[a] != a:
            a = group[a]
        return a

    for i, j in zip(*np.nonzero(A)):
        group[root(int(i))] = root(int(j))
    members: dict[int, list[int]] = {}
    for a in range(n):
        members.setdefault(root(a), []).append(a)
    blocks = tuple(sorted(tuple(axes) for axes in members.values()))
    inputs = []
    for axes in blocks:
        columns = sorted({int(c) for c in np.flatnonzero(np.any(B[list(axes)] != 0, axis=0))})
        if len(columns) > 1:
            return (), ()
        inputs.append(columns[0] if columns else -1)
    driven = [c for c in inputs if c >= 0]
    if len(driven) != len(set(driven)):
        return (), ()
    return blocks, tuple(inputs)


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
    disturbance_dim: int = 0,
    blocks: Sequence[Sequence[int]] = (),
    block_inputs: Sequence[int] = (),
) -> Dynamics:
    """Wrap a user `@wp.func` f(x, u, t, params) -> x' (f(x, u, d, t, params) with a disturbance
    of `disturbance_dim` coordinates). Declare `input_free_axes` (axes of the
    next state that do not depend on u), `separable_axes` (axes whose next coordinate depends
    only on that coordinate, u and t) and `time_invariant` (f ignores t) to let the kernel move
    work out of the input loop; `axis_inputs` (per state axis, the one input component it reads,
    or -1) with every axis separable lets it interpolate one axis at a time; `blocks` (a partition
    of the state axes whose next coordinates read only their own block, t and the one input
    component `block_inputs[b]`, or -1 for none) lets it interpolate one block at a time."""
    dynamics = Dynamics(name, int(state_dim), int(input_dim), func, tuple(params), tuple(input_free_axes),
                        tuple(separable_axes), bool(time_invariant), tuple(axis_inputs), disturbance_dim,
                        blocks, block_inputs)
    from ._user_funcs import check_wp_func, dynamics_signature

    check_wp_func(func, "dynamics.func", *dynamics_signature(dynamics.state_dim, dynamics.input_dim,
                                                             dynamics.disturbance_dim))
    return dynamics


# ---- continuous time: ẋ = F(x, u, d, t, params) integrated over dt (kernels/continuous.py) -----

#: The most substeps per time step (a larger number means the model wants a smaller dt).
MAX_SUBSTEPS = 1000


def continuous(F: Any, state_dim: int, input_dim: int, dt: float, method: str = "rk4", substeps: int = 1,
               disturbance_dim: int = 0, params: Sequence[float] = (), name: str = "continuous",
               input_free_axes: Sequence[int] = (), separable_axes: Sequence[int] = (),
               time_invariant: bool = False, axis_inputs: Sequence[int] = (), check: bool = True,
               blocks: Sequence[Sequence[int]] = (), block_inputs: Sequence[int] = ()) -> Dynamics:
    """x(t+1) = x(t) + ∫ F dt: `substeps` steps of `method` ('rk4', 'midpoint', 'euler') of length
    dt / substeps. F is a `@wp.func` F(x: vec_n, u: vec_m, d: vec_q, t: float, params) -> vec_n (t
    in model time; `params` are F's own numbers, from index 0; q = `disturbance_dim`, or a zero
    vector of length 1 without a disturbance). Declared hints are checked by sampling unless
    `check=False`."""
    from .kernels.continuous import METHODS, integrated_func

    dt = _positive_number(dt, "dynamics.dt")
    if isinstance(substeps, float) and substeps.is_integer():  # a scene file's number
        substeps = int(substeps)
    if method not in METHODS:
        raise ProblemError("dynamics.method", f"expected one of {', '.join(METHODS)}, got {method!r}")
    if isinstance(substeps, bool) or not isinstance(substeps, numbers.Integral) or not 1 <= substeps <= MAX_SUBSTEPS:
        raise ProblemError("dynamics.substeps", f"must be a whole number in 1..{MAX_SUBSTEPS}, got {substeps!r}")
    q = _disturbance_dim(disturbance_dim)
    _check_field(F, int(state_dim), int(input_dim), int(q))
    own = tuple(float(p) for p in params)
    func = integrated_func(F, int(state_dim), int(input_dim), method, int(substeps), len(own), int(q))
    dynamics = Dynamics(name, int(state_dim), int(input_dim), func, own + (dt,), tuple(input_free_axes),
                        tuple(separable_axes), bool(time_invariant), tuple(axis_inputs), int(q),
                        blocks, block_inputs)
    if check and (dynamics.input_free_axes or dynamics.separable_axes or dynamics.time_invariant or dynamics.blocks):
        check_hints(dynamics)
    return dynamics


def check_hints(dynamics: Dynamics, samples: int = 256, seed: int = 0) -> None:
    """Sample the map on the CPU: every declared input-free axis must not move with u, every
    separable axis must not move with the other coordinates, a time-invariant map with t."""
    n, m = dynamics.state_dim, dynamics.input_dim
    rng = np.random.default_rng(seed)
    x = rng.normal(0.0, 1.5, (samples, n))
    u = rng.normal(0.0, 1.5, (samples, m))
    u2 = rng.normal(0.0, 1.5, (samples, m))
    d = rng.normal(0.0, 1.5, (samples, dynamics.disturbance_dim)) if dynamics.disturbance_dim else None
    base = evaluate(dynamics, x, u, d=d)
    other_input = evaluate(dynamics, x, u2, d=d)
    for a in dynamics.input_free_axes:
        if not np.array_equal(base[:, a], other_input[:, a]):
            raise ProblemError("dynamics.input_free_axes", f"axis {a} of {dynamics.name!r} moves with the input "
                                                           "after integration; remove it from the hint")
    for a in dynamics.separable_axes:
        moved = x + rng.normal(0.0, 1.0, x.shape) * (np.arange(n) != a)
        if not np.allclose(evaluate(dynamics, moved, u, d=d)[:, a], base[:, a], rtol=1e-5, atol=1e-6):
            raise ProblemError("dynamics.separable_axes", f"axis {a} of {dynamics.name!r} reads other coordinates "
                                                          "after integration; remove it from the hint")
    for block, c in zip(dynamics.blocks, dynamics.block_inputs):
        others = np.ones(n, dtype=bool)
        others[list(block)] = False
        moved = x + rng.normal(0.0, 1.0, x.shape) * others
        pushed = u2.copy()
        if c >= 0:
            pushed[:, c] = u[:, c]
        if not np.allclose(evaluate(dynamics, moved, pushed, d=d)[:, list(block)], base[:, list(block)], rtol=1e-5,
                           atol=1e-6):
            raise ProblemError("dynamics.blocks", f"block {block} of {dynamics.name!r} reads other coordinates or "
                                                  "input components after integration; remove it from the hint")
    if dynamics.time_invariant and not np.array_equal(evaluate(dynamics, x, u, t=7, d=d), base):
        raise ProblemError("dynamics.time_invariant", f"{dynamics.name!r} depends on t")


def unicycle(dt: float = 0.1, method: str = "rk4", substeps: int = 1) -> Dynamics:
    """The unicycle / Dubins car ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω with inputs u = (v, ω): the
    heading integrates exactly and alone (separable); nothing is input-free (the path bends
    during the step)."""
    from .kernels.continuous import unicycle as field

    return continuous(field, 3, 2, dt, method, substeps, name="unicycle", separable_axes=(2,), time_invariant=True)


def double_integrator(axes: int = 1, dt: float = 0.1, method: str = "rk4", substeps: int = 1) -> Dynamics:
    """ṗ = v, v̇ = u in `axes` dimensions (state (p, v), 2·axes axes): the velocities are separable
    and each driven by its own input. rk4 and midpoint are exact for it."""
    from .kernels.continuous import double_integrator_field

    if isinstance(axes, bool) or not isinstance(axes, numbers.Integral) or not 1 <= axes <= 3:
        raise ProblemError("states.lower", f"model 'double_integrator' has 2, 4 or 6 state axes (p, v); got {axes!r}")
    axes = int(axes)
    return continuous(double_integrator_field(axes), 2 * axes, axes, dt, method, substeps,
                      name="double_integrator", separable_axes=tuple(range(axes, 2 * axes)), time_invariant=True,
                      axis_inputs=tuple([-1] * axes + list(range(axes))),
                      blocks=tuple((i, axes + i) for i in range(axes)), block_inputs=tuple(range(axes)))


def pendulum(dt: float = 0.05, method: str = "rk4", substeps: int = 1, gravity_over_length: float = 9.81,
             damping: float = 0.0, gain: float = 1.0) -> Dynamics:
    """The inverted pendulum (θ = 0 upright, θ periodic): θ̇ = ω, ω̇ = (g/l) sin θ − b ω + gain · u."""
    from .kernels.continuous import pendulum as field

    numbers_ = [_number(gravity_over_length, "dynamics.gravity_over_length"), _number(damping, "dynamics.damping"),
                _number(gain, "dynamics.gain")]
    return continuous(field, 2, 1, dt, method, substeps, params=numbers_, name="pendulum", time_invariant=True)


def air3d(evader_speed: float = 5.0, pursuer_speed: float = 5.0, evader_turn: float = 1.0,
          pursuer_turn: float = 1.0, dt: float = 0.05, method: str = "rk4", substeps: int = 1) -> Dynamics:
    """The Air3D pursuit-evasion game (Mitchell, Bayen & Tomlin 2005): the pursuer's position
    (x, y) and relative heading ψ in the evader's frame, ẋ = −v_e + v_p cos ψ + ω_e y,
    ẏ = v_p sin ψ − ω_e x, ψ̇ = ω_p − ω_e; the input u ∈ [-1, 1] turns the evader (ω_e =
    evader_turn · u), the disturbance d ∈ [-1, 1] the pursuer (ω_p = pursuer_turn · d)."""
    from .kernels.continuous import air3d as field

    numbers_ = [_number(v, f"dynamics.{key}") for key, v in (("evader_speed", evader_speed),
                                                             ("pursuer_speed", pursuer_speed),
                                                             ("evader_turn", evader_turn),
                                                             ("pursuer_turn", pursuer_turn))]
    return continuous(field, 3, 1, dt, method, substeps, disturbance_dim=1, params=numbers_, name="air3d",
                      time_invariant=True)


def _whole_numbers(value: Any, key: str, depth: int) -> tuple:
    """`value` as a tuple of whole numbers (depth 1) or of tuples of them (depth 2), else a ProblemError."""
    what = "a list of whole numbers" if depth == 1 else "a list of lists of axis numbers"
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise ProblemError(key, f"expected {what}, got {value!r}")
    out = []
    for item in value:
        if depth == 2:
            out.append(_whole_numbers(item, key, 1))
        elif isinstance(item, bool) or not isinstance(item, numbers.Integral):
            raise ProblemError(key, f"expected {what}, got {value!r}")
        else:
            out.append(int(item))
    return tuple(out)


def _disturbance_dim(q: Any) -> int:
    from .disturbance import MAX_DISTURBANCE_DIM

    if isinstance(q, bool) or not isinstance(q, numbers.Integral) or not 0 <= q <= MAX_DISTURBANCE_DIM:
        raise ProblemError("dynamics.disturbance_dim", f"must be a whole number in 0..{MAX_DISTURBANCE_DIM}, got {q!r}")
    return int(q)


def _check_field(F: Any, n: int, m: int, q: int = 0) -> None:
    import warp as wp

    from ._user_funcs import check_wp_func
    from .kernels.types import disturbance_type, input_type, state_type

    check_wp_func(F, "dynamics.field", [("x", state_type(n)), ("u", input_type(m)), ("d", disturbance_type(q)),
                                        ("t", float), ("params", wp.array(dtype=wp.float32))], state_type(n))


def _axes_of(state_dim: int) -> int:
    if state_dim not in (2, 4, 6):
        raise ProblemError("states.lower", f"model 'double_integrator' has 2, 4 or 6 state axes (p, v); the grid "
                                           f"has {state_dim}")
    return state_dim // 2


def _positive_number(value: Any, key: str) -> float:
    x = _number(value, key)
    if x <= 0:
        raise ProblemError(key, f"must be positive, got {x:g}")
    return x


@dataclass(frozen=True)
class BuiltinModel:
    """A model a scene file names: `build(state_dim, **params)` makes its `Dynamics` for a grid
    of `state_dim` axes from the named `params` (the keys beside `model` in `[dynamics]`);
    `state_dim` is its fixed state dimension (None: whatever `build` accepts)."""

    build: Callable[..., Dynamics]
    params: tuple[str, ...] = ()
    state_dim: int | None = None


def _linear_model(state_dim: int, A: Any = None, B: Any = None, E: Any = None) -> Dynamics:
    for key, value in (("A", A), ("B", B)):
        if value is None:
            raise ProblemError(f"dynamics.{key}", "missing; model 'linear' needs A (n×n) and B (n×m): x' = A x + B u")
    rows = _matrix(A, "dynamics.A").shape[0]
    if rows != state_dim:
        raise ProblemError("dynamics.A", f"has {_many(rows, 'row')}; expected {state_dim} (one per state axis)")
    return linear(A, B, E)


MODELS: dict[str, BuiltinModel] = {
    "integrator": BuiltinModel(integrator),
    "dubins": BuiltinModel(lambda n, **params: dubins(**params), ("speed", "wheelbase"), state_dim=3),
    "switched": BuiltinModel(lambda n: switched(), state_dim=2),
    "linear": BuiltinModel(_linear_model, ("A", "B", "E")),
    "unicycle": BuiltinModel(lambda n, **p: unicycle(**p), ("dt", "method", "substeps"), state_dim=3),
    "double_integrator": BuiltinModel(lambda n, **p: double_integrator(_axes_of(n), **p), ("dt", "method", "substeps")),
    "pendulum": BuiltinModel(lambda n, **p: pendulum(**p),
                             ("dt", "method", "substeps", "gravity_over_length", "damping", "gain"), state_dim=2),
    "air3d": BuiltinModel(lambda n, **p: air3d(**p), ("evader_speed", "pursuer_speed", "evader_turn", "pursuer_turn",
                                                      "dt", "method", "substeps"), state_dim=3),
}


def evaluate(dynamics: Dynamics, states, inputs, t: int = 0, d=None) -> np.ndarray:
    """f(x, u, [d,] t) for rows of `states` and `inputs` (and of disturbances `d` for a model
    that takes one; broadcast), in float32 on the CPU: what the kernels compute, e.g. to check a
    model or its structure hints."""
    import warp as wp

    from . import _warp
    from .kernels.dynamics import evaluate_kernel
    from .kernels.types import disturbance_type, input_type, state_type

    n, m, q = dynamics.state_dim, dynamics.input_dim, dynamics.disturbance_dim
    x = np.atleast_2d(np.asarray(states, dtype=np.float32))
    u = np.atleast_2d(np.asarray(inputs, dtype=np.float32))
    if q and d is None:
        raise ProblemError("d", f"model {dynamics.name!r} takes a disturbance of {q} coordinate(s)")
    dd = np.zeros((1, max(q, 1)), np.float32) if not q else np.atleast_2d(np.asarray(d, dtype=np.float32))
    if dd.shape[1] != max(q, 1):
        raise ProblemError("d", f"expected rows of {q} disturbance coordinates, got {dd.shape[1]}")
    if x.shape[1] != n or u.shape[1] != m:
        raise ProblemError("states", f"expected rows of {n} state and {m} input coordinates, got {x.shape[1]} and "
                                     f"{u.shape[1]}")
    if x.shape[0] == 1 and u.shape[0] > 1:
        x = np.repeat(x, u.shape[0], 0)
    if u.shape[0] == 1 and x.shape[0] > 1:
        u = np.repeat(u, x.shape[0], 0)
    if x.shape[0] != u.shape[0]:
        raise ProblemError("inputs", f"{u.shape[0]} inputs for {x.shape[0]} states")
    if dd.shape[0] == 1 and x.shape[0] > 1:
        dd = np.repeat(dd, x.shape[0], 0)
    if dd.shape[0] != x.shape[0]:
        raise ProblemError("d", f"{dd.shape[0]} disturbances for {x.shape[0]} states")
    _warp.init()
    count = x.shape[0]
    y = wp.empty(count, dtype=state_type(n), device="cpu")
    wp.launch(evaluate_kernel(n, m, dynamics.func, q), dim=count,
              inputs=[wp.array(x, dtype=state_type(n), device="cpu"), wp.array(u, dtype=input_type(m), device="cpu"),
                      wp.array(dd, dtype=disturbance_type(q), device="cpu"),
                      wp.full(count, int(t), dtype=wp.int32, device="cpu"), _warp.float_array(dynamics.params, "cpu"),
                      y], device="cpu")
    return y.numpy().astype(np.float64)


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
