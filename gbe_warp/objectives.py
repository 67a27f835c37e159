"""Objectives: which representation maps φ_t the GBE composes (paper §3.3, GUIDE §1).

| kind             | φ_t(x,u,z)              | φ_T(x)        |
| additive         | ℓ(x,u) + γ z            | ℓ_T(x)        |
| max              | max(g_t(x), z)          | g_T(x)        |
| min_time         | t if x ∈ S else z       | T             |
| stopped_additive | ℓ(x,u) + (1 − p(x)) z   | ℓ_T(x) p_T    |
| expectation      | Σ_w p(w) e^{ℓ(1+w)} z   | Σ_w p(w) e^{ℓ_T(1+w)} |
| sqrt             | sqrt(Σx + Σu + z)       | sqrt(Σx)      |
| reach            | min(l(x), z)            | l(x)          |
| avoid            | max(g(x), z)            | g(x)          |
| reach_avoid      | max(g(x), min(l(x), z)) | max(l, g)     |

ℓ(x,u) = step + Σ q_i (x_i − r_i)² + Σ ρ_j u_j²;  ℓ_T(x) = Σ qf_i (x_i − r_i)²; γ the additive
cost's `discount` (1 by default; below 1 for a cost that converges, convergence.py). The
expectation's w is the problem's expected disturbance (its `disturbances` and `probabilities`
options become one, disturbance.py). l is the signed distance to the target, g = −(signed
distance to the obstacles): {V ≤ 0} is the reach, avoid or reach-avoid set (docs/semantics.md).

`OPTIONS` lists the built-in kinds and the options each takes (the keys beside `kind` in a
scene's `[objective]`)."""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from .errors import ProblemError

_QUADRATIC = ("step_cost", "state_weight", "input_weight", "terminal_weight", "reference")
_STOPPING = ("stop_in_target", "stop_elsewhere", "terminal_probability")
OPTIONS: dict[str, tuple[str, ...]] = {
    "additive": _QUADRATIC + ("discount",),
    "max": (),
    "min_time": (),
    "stopped_additive": _QUADRATIC + _STOPPING,
    "expectation": _QUADRATIC + ("disturbances", "probabilities"),
    "sqrt": (),
    "reach": (),
    "avoid": (),
    "reach_avoid": (),
}
LEVEL_SETS = ("reach", "avoid", "reach_avoid")
KINDS = tuple(OPTIONS)


def kind_options(kind: str) -> tuple[str, ...]:
    """The options the built-in objective `kind` takes."""
    if kind not in OPTIONS:
        close = difflib.get_close_matches(kind, list(OPTIONS), n=1, cutoff=0.6)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise ProblemError("objective.kind", f"unknown objective {kind!r}; {hint}expected one of {', '.join(KINDS)}")
    return OPTIONS[kind]


@dataclass(frozen=True)
class Objective:
    """A built-in `kind` with its numbers, or `kind="custom"` with user `wp.func`s.

    Custom signatures: `stage(x, u, t, z, in_target, keep_in, params) -> float` (in a problem with
    a disturbance set it may take the disturbance too: `stage(x, u, d, t, z, in_target, keep_in,
    params)`), `terminal(x, t, in_target, keep_in, params) -> float` and optionally `empty(x, t,
    in_target, keep_in, params) -> float` (the value where no input is admissible; +inf by default)."""

    kind: str
    options: dict = field(default_factory=dict)
    stage: Any = None
    terminal: Any = None
    empty: Any = None
    params: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.kind == "custom":
            if self.stage is None or self.terminal is None:
                raise ProblemError("objective", "a custom objective needs both stage and terminal wp.funcs")
        else:
            takes = kind_options(self.kind)
            for key in self.options:
                if key not in takes:
                    raise ProblemError(f"objective.{key}", f"not an option of objective {self.kind!r} "
                                                           f"(its options: {', '.join(takes) or 'none'})")
        object.__setattr__(self, "params", tuple(float(p) for p in self.params))

    @property
    def needs_target(self) -> bool:
        return self.kind in ("min_time", "reach", "reach_avoid")

    @property
    def needs_keep_in(self) -> bool:
        return self.kind == "max"

    @property
    def needs_obstacles(self) -> bool:
        return self.kind == "avoid"

    @property
    def obstacles_are_levels(self) -> bool:
        """The level-set objectives read the obstacles as their avoid set, through g(x)."""
        return self.kind in LEVEL_SETS

    @property
    def terminal_reads_disturbance(self) -> bool:
        """φ_T reads d (the expectation's): V(·, T) is then folded over D as the stage is."""
        return self.kind == "expectation"

    @property
    def reads_disturbance(self) -> bool:
        """φ reads d (the expectation's w, or a custom stage that takes d)."""
        return self.kind == "expectation" or (self.kind == "custom" and stage_takes_disturbance(self.stage))

    @property
    def stops_at_target(self) -> bool:
        """Rollouts end on entering the target (once there, V no longer depends on the path)."""
        return self.kind in ("min_time", "reach", "reach_avoid")

    @property
    def ignores_input(self) -> bool:
        """Whether φ_t(x, u, z) does not depend on u (the kernel's input runs need it): max and
        min_time always, additive and stopped_additive without an input weight."""
        if self.kind in ("max", "min_time") + LEVEL_SETS:
            return True
        if self.kind in ("additive", "stopped_additive"):
            return not np.any(np.asarray(self.options.get("input_weight", 0.0), dtype=np.float64) != 0.0)
        return False

    def infeasible_value(self, horizon: int) -> float:
        """What nodes *report* inside an obstacle or where no input is admissible: the cap T for
        min_time, +inf otherwise. The kernels hold +inf at obstacle nodes (and, but for min_time,
        at dead ends), which the interpolation leaves out (docs/semantics.md)."""
        return float(horizon) if self.kind == "min_time" else float("inf")

    def reported(self, values: np.ndarray, horizon: int) -> np.ndarray:
        """V as a user sees it: for min_time, every arrival time past the horizon (obstacle nodes,
        dead ends, moves read partly from one) is the cap T."""
        if self.kind != "min_time":
            return values
        return np.minimum(values, np.float32(horizon)).astype(values.dtype, copy=False)

    def funcs(self, n: int, m: int, q: int = 0):
        """(stage, terminal, empty) `wp.func`s for state dim n, input dim m and disturbances of q
        coordinates, in the kernels' common signatures (kernels/objectives.py)."""
        from .kernels.objectives import custom_funcs, objective_funcs

        if self.kind == "custom":
            return custom_funcs(self.stage, self.terminal, self.empty, n, m, max(q, 1),
                                stage_takes_disturbance(self.stage))
        return objective_funcs(self.kind, n, m, q)

    def kernel_params(self, n: int, m: int, horizon: int) -> np.ndarray:
        """The float32 parameter array the φ funcs read (layout in kernels/objectives.py)."""
        o = self.options
        if self.kind == "custom":
            return np.asarray(self.params, dtype=np.float32)
        if self.kind in ("min_time", "max", "sqrt") + LEVEL_SETS:
            return np.zeros(1, dtype=np.float32)
        quad = _quadratic_params(o, n, m)
        if self.kind == "additive":
            gamma = _number(o.get("discount", 1.0), "discount")
            if not 0.0 < gamma <= 1.0:
                raise ProblemError("objective.discount", f"must be in (0, 1], got {gamma:g}")
            return np.concatenate([quad, np.asarray([gamma], np.float32)])
        if self.kind == "stopped_additive":
            extra = [_number(o.get(key, default), key) for key, default in zip(_STOPPING, (1.0, 0.0, 1.0))]
            for key, p in zip(_STOPPING, extra):
                if not 0.0 <= p <= 1.0:
                    raise ProblemError(f"objective.{key}", f"must be a probability in [0, 1], got {p:g}")
            return np.concatenate([quad, np.asarray(extra, dtype=np.float32)])
        if self.kind == "expectation":  # w and its probabilities are the problem's disturbance set
            return quad
        raise ProblemError("objective.kind", f"unknown objective {self.kind!r}")


def stage_takes_disturbance(stage) -> bool:
    """Whether a custom stage map has the game signature (x, u, d, t, z, in_target, keep_in, params)."""
    return len(getattr(stage, "input_types", {})) == 8


def _entries(k: int) -> str:
    return f"{k} entry" if k == 1 else f"{k} entries"


def _number(value, key: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ProblemError(f"objective.{key}", f"expected a number, got {value!r}") from None
    if not np.isfinite(x):
        raise ProblemError(f"objective.{key}", f"must be a finite number, got {x}")
    return x


def _numbers(value, key: str) -> np.ndarray:
    """A non-empty 1-D array of finite numbers (one number is a list of one)."""
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=np.float64))
    except (TypeError, ValueError):
        raise ProblemError(f"objective.{key}", "expected a number or a list of numbers") from None
    if arr.ndim != 1 or arr.size == 0:
        raise ProblemError(f"objective.{key}", "expected a number or a non-empty list of numbers")
    if not np.all(np.isfinite(arr)):
        raise ProblemError(f"objective.{key}", f"must be finite numbers, got {arr.tolist()}")
    return arr


def _vector(value, size: int, key: str) -> np.ndarray:
    """One number for every axis, or `size` of them."""
    arr = _numbers(value, key)
    if arr.size == 1:
        arr = np.full(size, float(arr[0]))
    if arr.shape != (size,):
        raise ProblemError(f"objective.{key}",
                           f"has {_entries(arr.size)}; expected one number or {size} (one per axis)")
    return arr


def _quadratic_params(o: dict, n: int, m: int) -> np.ndarray:
    step = _number(o.get("step_cost", 1.0), "step_cost")
    q = _vector(o.get("state_weight", 0.0), n, "state_weight")
    rho = _vector(o.get("input_weight", 0.0), m, "input_weight")
    qf = _vector(o.get("terminal_weight", 0.0), n, "terminal_weight")
    ref = _vector(o.get("reference", 0.0), n, "reference")
    return np.concatenate([[step], q, rho, qf, ref]).astype(np.float32)


def additive(step_cost=1.0, state_weight=0.0, input_weight=0.0, terminal_weight=0.0, reference=0.0,
             discount=1.0) -> Objective:
    """Σ γ^t ℓ(x,u) + γ^T ℓ_T(x): classic Bellman, discounted by γ = `discount` in (0, 1]."""
    return Objective("additive", dict(step_cost=step_cost, state_weight=state_weight, input_weight=input_weight,
                                      terminal_weight=terminal_weight, reference=reference, discount=discount))


def max_invariant() -> Objective:
    """max_t g_t(x(t)) with g_t from the keep-in spheres: V(x,0) < 0 is the FTHMIS (paper §7)."""
    return Objective("max")


def min_time() -> Objective:
    """First time to enter the target, capped at the horizon (paper Example min time)."""
    return Objective("min_time")


def stopped_additive(stop_in_target=1.0, stop_elsewhere=0.0, terminal_probability=1.0, **quadratic) -> Objective:
    return Objective("stopped_additive", dict(stop_in_target=stop_in_target, stop_elsewhere=stop_elsewhere,
                                              terminal_probability=terminal_probability, **quadratic))


def expectation(disturbances: Sequence[float], probabilities: Sequence[float] | None = None, **quadratic) -> Objective:
    opts = dict(disturbances=list(disturbances), **quadratic)
    if probabilities is not None:
        opts["probabilities"] = list(probabilities)
    return Objective("expectation", opts)


def sqrt() -> Objective:
    return Objective("sqrt")


def reach() -> Objective:
    """V = min over the path of l(x(t)), l the signed distance to the target: V(x, 0) <= 0 where
    the target can be reached by T (against every disturbance in a worst-case game)."""
    return Objective("reach")


def avoid() -> Objective:
    """V = max over the path of g(x(t)) = −(signed distance to the obstacles): V(x, 0) <= 0 where
    every obstacle can be avoided until T. The obstacles are this level, not constraints."""
    return Objective("avoid")


def reach_avoid() -> Objective:
    """V(x, t) = max(g(x), min(l(x), V(f(x, u), t + 1))): V(x, 0) <= 0 where the target can be
    reached by T without touching an obstacle before (Fisac et al. 2015, in discrete time)."""
    return Objective("reach_avoid")


def custom(stage, terminal, empty=None, params: Sequence[float] = ()) -> Objective:
    return Objective("custom", stage=stage, terminal=terminal, empty=empty, params=tuple(params))
