"""Checks of a user's `@wp.func` against the signature the kernels call it with, so that a wrong
function is one ProblemError naming the key — not a failure deep inside Warp's code generator."""

from __future__ import annotations

import inspect
from typing import Any

from .errors import ProblemError


def check_wp_func(func: Any, key: str, params: list[tuple[str, Any]], returns: Any) -> None:
    """`func` must be a `@wp.func` taking `params` ((what, type) in order) and returning `returns`."""
    import warp as wp

    if not isinstance(func, wp.Function):
        raise ProblemError(key, f"expected a @wp.func, got {type(func).__name__} {getattr(func, '__name__', '')}".rstrip())
    given = list(func.input_types.items())
    want = ", ".join(f"{what}: {_name(kind)}" for what, kind in params)
    if len(given) != len(params):
        raise ProblemError(key, f"{func.key} takes {len(given)} arguments; the kernels call it with ({want})")
    for (arg, kind), (what, expected) in zip(given, params):
        if not _same(kind, expected):
            raise ProblemError(key, f"{func.key}: argument {arg!r} is {_name(kind)} where {what}: {_name(expected)} "
                                    f"is passed; the kernels call it with ({want})")
    try:
        annotation = inspect.signature(func.func).return_annotation
    except (TypeError, ValueError):
        annotation = inspect.Signature.empty
    if annotation is not inspect.Signature.empty and not _same(annotation, returns):
        raise ProblemError(key, f"{func.key} returns {_name(annotation)}; the kernels expect {_name(returns)}")


def _same(a, b) -> bool:
    import warp as wp

    if isinstance(a, wp.array) or isinstance(b, wp.array):
        return (isinstance(a, wp.array) and isinstance(b, wp.array) and a.ndim == b.ndim
                and _same(a.dtype, b.dtype))
    if a is b:
        return True
    if a in (float, wp.float32) and b in (float, wp.float32):
        return True
    if a in (int, wp.int32) and b in (int, wp.int32):
        return True
    try:
        return bool(wp.types.types_equal(a, b))
    except (TypeError, AttributeError):
        return False


def _name(kind) -> str:
    length = getattr(kind, "_length_", None)
    if length is not None and getattr(kind, "_wp_scalar_type_", None) is not None:
        return f"vector({length}, {getattr(kind._wp_scalar_type_, '__name__', kind._wp_scalar_type_)})"
    if hasattr(kind, "ndim") and hasattr(kind, "dtype") and not isinstance(kind, type):
        return f"array({getattr(kind.dtype, '__name__', kind.dtype)})"
    return getattr(kind, "__name__", str(kind))


def dynamics_signature(n: int, m: int, q: int = 0):
    import warp as wp

    from .kernels.types import disturbance_type, input_type, state_type

    d = [("d", disturbance_type(q))] if q else []
    return [("x", state_type(n)), ("u", input_type(m)), *d, ("t", int), ("params", wp.array(dtype=wp.float32))], \
        state_type(n)


def objective_signatures(n: int, m: int):
    """(stage, terminal/empty) argument lists and return type of the objective maps."""
    import warp as wp

    from .kernels.types import input_type, state_type

    P = ("params", wp.array(dtype=wp.float32))
    stage = [("x", state_type(n)), ("u", input_type(m)), ("t", int), ("z", float), ("in_target", int),
             ("keep_in", float), P]
    terminal = [("x", state_type(n)), ("t", int), ("in_target", int), ("keep_in", float), P]
    return stage, terminal, float
