"""Axis-aligned boxes: `lower + t·velocity < y < upper + t·velocity` on the first len(lower) axes."""


import functools
from dataclasses import dataclass

import numpy as np

from ..errors import ProblemError
from .base import KernelFuncs, Shape, floats


@dataclass(frozen=True)
class Box(Shape):
    """An axis-aligned box over the first len(lower) axes, moving at `velocity` per step."""

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    velocity: tuple[float, ...] | None = None

    kind = "box"
    plural = "boxes"
    position_key = "lower"

    def __post_init__(self) -> None:
        lower = floats(self.lower, "lower")
        upper = floats(self.upper, "upper")
        if len(lower) != len(upper):
            raise ProblemError("upper", f"has {len(upper)} entries but lower has {len(lower)}")
        for k, (lo, hi) in enumerate(zip(lower, upper)):
            if lo >= hi:
                raise ProblemError("upper", f"axis {k}: lower {lo} must be below upper {hi}")
        velocity = (0.0,) * len(lower) if self.velocity is None else floats(self.velocity, "velocity")
        if len(velocity) != len(lower):
            raise ProblemError("velocity", f"has {len(velocity)} entries but lower has {len(lower)}")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)
        object.__setattr__(self, "velocity", velocity)

    @property
    def ndim(self) -> int:
        return len(self.lower)

    def corners_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        shift = t * np.asarray(self.velocity)
        return np.asarray(self.lower) + shift, np.asarray(self.upper) + shift

    def contains(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        states = np.asarray(states, dtype=np.float64)[..., : self.ndim]
        lo, hi = self.corners_at(t)
        return np.all((states > lo) & (states < hi), axis=-1)

    def signed_distance(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        states = np.asarray(states, dtype=np.float64)[..., : self.ndim]
        lo, hi = self.corners_at(t)
        q = np.maximum(lo - states, states - hi)
        outside = np.sqrt(np.sum(np.maximum(q, 0.0) ** 2, axis=-1))
        return outside + np.minimum(np.max(q, axis=-1), 0.0)

    def bounds(self, t: float = 0) -> tuple[np.ndarray, np.ndarray]:
        return self.corners_at(t)

    @staticmethod
    def row_width(n: int) -> int:
        return 3 * n

    def pack(self, n: int) -> np.ndarray:
        """lower(n) | upper(n) | velocity(n); untested axes are -inf | +inf | 0."""
        k = self.ndim
        if k > n:
            raise ProblemError("lower", f"has {k} coordinates but the state has {n}")
        row = np.zeros(3 * n, dtype=np.float32)
        row[:n] = -np.inf
        row[n : 2 * n] = np.inf
        row[:k] = self.lower
        row[n : n + k] = self.upper
        row[2 * n : 2 * n + k] = self.velocity
        return row

    @classmethod
    def from_row(cls, row: np.ndarray, n: int, side: dict | None = None) -> "Box":
        row = np.asarray(row, dtype=np.float64)
        tested = np.isfinite(row[:n]) | np.isfinite(row[n : 2 * n])
        k = int(np.sum(tested))
        if not 1 <= k <= n or not tested[:k].all():
            raise ProblemError("lower", "must be finite on the first k axes and ±inf after")
        if not (np.all(row[k:n] == -np.inf) and np.all(row[n + k : 2 * n] == np.inf)
                and np.all(row[2 * n + k :] == 0.0)):
            raise ProblemError("lower", "must be -inf (upper +inf, velocity 0) on the axes the box does not test")
        return cls(tuple(row[:k]), tuple(row[n : n + k]), tuple(row[2 * n : 2 * n + k]))

    @staticmethod
    def kernel_funcs(n: int) -> KernelFuncs:
        return _box_funcs(n)

    def view_geometry(self, frame):
        """The box, its untested (unbounded) sides clipped to the view bounds."""
        n = frame.ndim
        lower = np.full(n, -np.inf)
        upper = np.full(n, np.inf)
        lower[: self.ndim], upper[: self.ndim] = self.lower, self.upper
        blo = np.maximum(np.nan_to_num(frame.to_view(lower), nan=-np.inf), frame.lower)
        bhi = np.minimum(np.nan_to_num(frame.to_view(upper), nan=np.inf), frame.upper)
        if frame.mode == "plane":
            blo[2], bhi[2] = 0.0, frame.thickness
        size = np.maximum(bhi - blo, 1e-9 * frame.extent)
        return frame.g.Box(size.tolist()), frame.translation((blo + bhi) / 2)


@functools.cache
def _box_funcs(n: int) -> KernelFuncs:
    import warp as wp

    from ..kernels.types import state_type

    vec = state_type(n)

    @wp.func
    def inside(rows: wp.array2d(dtype=wp.float32), r: int, y: vec, t: float) -> int:
        for k in range(n):
            shift = t * rows[r, 2 * n + k]
            if not (y[k] > rows[r, k] + shift and y[k] < rows[r, n + k] + shift):
                return 0
        return 1

    @wp.func
    def axis_term(rows: wp.array2d(dtype=wp.float32), r: int, a: int, ya: float, t: float) -> float:
        """0 inside the box's slab of axis a, else 1: inside the box when the sum is below 1/2."""
        shift = t * rows[r, 2 * n + a]
        if ya > rows[r, a] + shift and ya < rows[r, n + a] + shift:
            return 0.0
        return 1.0

    @wp.func
    def term_bound(rows: wp.array2d(dtype=wp.float32), r: int, t: float) -> float:
        return 0.5

    @wp.func
    def signed_distance(rows: wp.array2d(dtype=wp.float32), r: int, y: vec, t: float) -> float:
        outside = float(0.0)
        deepest = float(-wp.inf)
        for k in range(n):
            shift = t * rows[r, 2 * n + k]
            q = wp.max(rows[r, k] + shift - y[k], y[k] - rows[r, n + k] - shift)
            deepest = wp.max(deepest, q)
            if q > 0.0:
                outside += q * q
        return wp.sqrt(outside) + wp.min(deepest, 0.0)

    @wp.func
    def meets(rows: wp.array2d(dtype=wp.float32), r: int, lo: vec, hi: vec, t: float) -> int:
        for k in range(n):
            shift = t * rows[r, 2 * n + k]
            if hi[k] < rows[r, k] + shift or lo[k] > rows[r, n + k] + shift:
                return 0
        return 1

    return KernelFuncs(inside, signed_distance, signed_distance, meets, axis_term, term_bound)
