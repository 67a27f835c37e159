"""The regular state grid on which V lives (GUIDE §1: non-periodic axes include both ends,
periodic axes exclude `upper`, whose value is `lower` again).

A next state outside [lower, upper] on a non-periodic axis is infeasible, unless the axis is
`clamped`: then it is projected back onto the boundary (a wall the state slides along)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ProblemError

#: Coordinates beyond this are refused: the kernels square differences in float32 (max ≈ 3.4e38).
MAX_COORDINATE = 1.0e18
MAX_STATE_DIM = 8


def _tuple(values, kind, key: str) -> tuple:
    try:
        return tuple(kind(v) for v in np.atleast_1d(np.asarray(values)).tolist())
    except (TypeError, ValueError) as exc:
        raise ProblemError(key, f"expected a list of numbers ({exc})") from None


def _entries(k: int) -> str:
    return f"{k} entry" if k == 1 else f"{k} entries"


@dataclass(frozen=True)
class Grid:
    """Per axis: `lower`, `upper`, number of `points`, and whether the axis is `periodic`."""

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    points: tuple[int, ...]
    periodic: tuple[bool, ...] = ()
    clamped: tuple[bool, ...] = ()

    def __post_init__(self) -> None:
        lower = _tuple(self.lower, float, "states.lower")
        upper = _tuple(self.upper, float, "states.upper")
        raw_points = _tuple(self.points, float, "states.points")
        periodic = _flags(self.periodic if len(self.periodic) else (False,) * len(lower), "states.periodic")
        clamped = _flags(self.clamped if len(self.clamped) else (False,) * len(lower), "states.clamp")
        n = len(lower)
        if n == 0:
            raise ProblemError("states.lower", f"must not be empty (1 to {MAX_STATE_DIM} axes)")
        if n > MAX_STATE_DIM:
            raise ProblemError("states.lower", f"has {n} axes; at most {MAX_STATE_DIM} are supported")
        for key, values in (("states.upper", upper), ("states.points", raw_points), ("states.periodic", periodic),
                            ("states.clamp", clamped)):
            if len(values) != n:
                raise ProblemError(key, f"has {_entries(len(values))} but states.lower has {n} (one per axis)")
        for k in range(n):
            for key, value in (("states.lower", lower[k]), ("states.upper", upper[k])):
                if not np.isfinite(value):
                    raise ProblemError(f"{key}[{k}]", f"must be a finite number, got {value}")
            if abs(value := lower[k]) > MAX_COORDINATE or abs(value := upper[k]) > MAX_COORDINATE:
                raise ProblemError("states.lower" if abs(lower[k]) > MAX_COORDINATE else "states.upper",
                                   f"axis {k}: {value:g} is beyond ±{MAX_COORDINATE:g}; the kernels compute in float32")
            if lower[k] >= upper[k]:
                raise ProblemError("states.upper", f"axis {k}: lower {lower[k]:g} must be below upper {upper[k]:g}")
            if not raw_points[k].is_integer():
                raise ProblemError(f"states.points[{k}]", f"must be a whole number, got {raw_points[k]:g}")
            if raw_points[k] < 2:
                raise ProblemError(f"states.points[{k}]", f"must be at least 2, got {raw_points[k]:g}")
            if periodic[k] and clamped[k]:
                raise ProblemError("states.clamp", f"axis {k} is periodic; a periodic axis cannot also be clamped")
        for k in range(n):
            spacing = (upper[k] - lower[k]) / (raw_points[k] if periodic[k] else raw_points[k] - 1)
            if not np.float32(spacing) > 0 or not np.isfinite(np.float32(1.0) / np.float32(spacing)) \
                    or np.float32(lower[k]) + np.float32(spacing) == np.float32(lower[k]):
                raise ProblemError("states.points", f"axis {k}: a spacing of {spacing:g} between nodes is not "
                                                    f"resolvable in float32 at {lower[k]:g}")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "points", tuple(int(p) for p in raw_points))
        object.__setattr__(self, "periodic", periodic)
        object.__setattr__(self, "clamped", clamped)

    @property
    def ndim(self) -> int:
        return len(self.points)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.points

    @property
    def size(self) -> int:
        """Number of grid nodes (Python int: may exceed 2**31)."""
        out = 1
        for p in self.points:
            out *= int(p)
        return out

    @property
    def spacing(self) -> tuple[float, ...]:
        return tuple(
            (u - l) / (p if per else p - 1)
            for l, u, p, per in zip(self.lower, self.upper, self.points, self.periodic)
        )

    @property
    def strides(self) -> tuple[int, ...]:
        """Row-major strides of the flattened grid (last axis fastest)."""
        out = [1] * self.ndim
        for k in range(self.ndim - 2, -1, -1):
            out[k] = out[k + 1] * self.points[k + 1]
        return tuple(out)

    def axis(self, k: int) -> np.ndarray:
        """Node coordinates along axis k (float64)."""
        return self.lower[k] + self.spacing[k] * np.arange(self.points[k], dtype=np.float64)

    def nodes(self) -> np.ndarray:
        """All node coordinates, shape (size, ndim), row-major order; for small grids only."""
        mesh = np.meshgrid(*[self.axis(k) for k in range(self.ndim)], indexing="ij")
        return np.stack([m.reshape(-1) for m in mesh], axis=1)

    def wrap(self, states: np.ndarray) -> np.ndarray:
        """Periodic coordinates mapped into [lower, upper), clamped axes into [lower, upper]."""
        states = np.array(states, dtype=np.float64, copy=True)
        for k in range(self.ndim):
            if self.periodic[k]:
                period = self.upper[k] - self.lower[k]
                states[..., k] = self.lower[k] + np.mod(states[..., k] - self.lower[k], period)
            elif self.clamped[k]:
                states[..., k] = np.clip(states[..., k], self.lower[k], self.upper[k])
        return states


def _flags(values, key: str) -> tuple[bool, ...]:
    """Per-axis True/False (NumPy booleans and 0/1 too); 'yes', 2 or None are refused, not read
    as True by their truth value."""
    flags = np.atleast_1d(np.asarray(values, dtype=object)).tolist()
    for k, flag in enumerate(flags):
        if not (isinstance(flag, (bool, np.bool_)) or (isinstance(flag, (int, np.integer)) and flag in (0, 1))):
            raise ProblemError(f"{key}[{k}]", f"must be true or false, got {flag!r}")
    return tuple(bool(flag) for flag in flags)
