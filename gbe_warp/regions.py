"""Spheres and boxes, static or moving: obstacles, targets and keep-in constraints.

A shape with k coordinates tests only the first k state axes (a circle for a Dubins state).
Inside means strictly inside: `|y - c(t)|² < r²` for spheres, `lower < y < upper` for boxes,
with `c(t) = center + t · velocity` (and likewise for box corners)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import ProblemError


def _floats(values, key: str) -> tuple[float, ...]:
    arr = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if arr.ndim != 1 or arr.size == 0:
        raise ProblemError(key, "expected a non-empty list of numbers")
    if not np.all(np.isfinite(arr)):
        raise ProblemError(key, "must be finite numbers")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class Sphere:
    """A ball (circle, interval) over the first len(center) axes, moving at `velocity` per step."""

    center: tuple[float, ...]
    radius: float
    velocity: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        center = _floats(self.center, "center")
        object.__setattr__(self, "center", center)
        radius = float(self.radius)
        if not np.isfinite(radius) or radius < 0:
            raise ProblemError("radius", f"must be a non-negative number, got {self.radius}")
        object.__setattr__(self, "radius", radius)
        velocity = (0.0,) * len(center) if self.velocity is None else _floats(self.velocity, "velocity")
        if len(velocity) != len(center):
            raise ProblemError("velocity", f"has {len(velocity)} entries but center has {len(center)}")
        object.__setattr__(self, "velocity", velocity)

    @property
    def ndim(self) -> int:
        return len(self.center)

    @property
    def moving(self) -> bool:
        return any(v != 0.0 for v in self.velocity)

    def center_at(self, t: float) -> np.ndarray:
        return np.asarray(self.center) + t * np.asarray(self.velocity)

    def contains(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        states = np.asarray(states, dtype=np.float64)
        d = states[..., : self.ndim] - self.center_at(t)
        return np.sum(d * d, axis=-1) < self.radius**2


@dataclass(frozen=True)
class Box:
    """An axis-aligned box over the first len(lower) axes, moving at `velocity` per step."""

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        lower = _floats(self.lower, "lower")
        upper = _floats(self.upper, "upper")
        if len(lower) != len(upper):
            raise ProblemError("upper", f"has {len(upper)} entries but lower has {len(lower)}")
        for k, (lo, hi) in enumerate(zip(lower, upper)):
            if lo >= hi:
                raise ProblemError("upper", f"axis {k}: lower {lo} must be below upper {hi}")
        velocity = (0.0,) * len(lower) if self.velocity is None else _floats(self.velocity, "velocity")
        if len(velocity) != len(lower):
            raise ProblemError("velocity", f"has {len(velocity)} entries but lower has {len(lower)}")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "velocity", velocity)

    @property
    def ndim(self) -> int:
        return len(self.lower)

    @property
    def moving(self) -> bool:
        return any(v != 0.0 for v in self.velocity)

    def contains(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        states = np.asarray(states, dtype=np.float64)[..., : self.ndim]
        shift = t * np.asarray(self.velocity)
        lo = np.asarray(self.lower) + shift
        hi = np.asarray(self.upper) + shift
        return np.all((states > lo) & (states < hi), axis=-1)


@dataclass(frozen=True)
class Region:
    """A union of spheres and boxes (empty by default: contains nothing)."""

    spheres: tuple[Sphere, ...] = field(default_factory=tuple)
    boxes: tuple[Box, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        object.__setattr__(self, "spheres", tuple(self.spheres))
        object.__setattr__(self, "boxes", tuple(self.boxes))

    def __bool__(self) -> bool:
        return bool(self.spheres or self.boxes)

    @property
    def moving(self) -> bool:
        return any(s.moving for s in self.spheres) or any(b.moving for b in self.boxes)

    def contains(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        states = np.asarray(states, dtype=np.float64)
        inside = np.zeros(states.shape[:-1], dtype=bool)
        for shape in (*self.spheres, *self.boxes):
            inside |= shape.contains(states, t)
        return inside

    def keep_in_value(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        """g_t(x) = max over spheres of |x − c(t)|² − r²: negative inside every keep-in sphere."""
        states = np.asarray(states, dtype=np.float64)
        g = np.full(states.shape[:-1], -np.inf)
        for s in self.spheres:
            d = states[..., : s.ndim] - s.center_at(t)
            g = np.maximum(g, np.sum(d * d, axis=-1) - s.radius**2)
        return g

    def check_dim(self, n: int, key: str) -> None:
        for i, s in enumerate(self.spheres):
            if s.ndim > n:
                raise ProblemError(f"{key}.spheres[{i}].center", f"has {s.ndim} coordinates but the state has {n}")
        for i, b in enumerate(self.boxes):
            if b.ndim > n:
                raise ProblemError(f"{key}.boxes[{i}].lower", f"has {b.ndim} coordinates but the state has {n}")

    def sphere_table(self, n: int) -> np.ndarray:
        """Kernel layout, one row per sphere: center(n) | velocity(n) | axis mask(n) | radius."""
        table = np.zeros((len(self.spheres), 3 * n + 1), dtype=np.float32)
        for i, s in enumerate(self.spheres):
            k = s.ndim
            table[i, :k] = s.center
            table[i, n : n + k] = s.velocity
            table[i, 2 * n : 2 * n + k] = 1.0
            table[i, 3 * n] = s.radius
        return table

    def box_table(self, n: int) -> np.ndarray:
        """Kernel layout, one row per box: lower(n) | upper(n) | velocity(n); untested axes ±inf."""
        table = np.zeros((len(self.boxes), 3 * n), dtype=np.float32)
        for i, b in enumerate(self.boxes):
            k = b.ndim
            table[i, :n] = -np.inf
            table[i, n : 2 * n] = np.inf
            table[i, :k] = b.lower
            table[i, n : n + k] = b.upper
            table[i, 2 * n : 2 * n + k] = b.velocity
        return table
