"""Spheres (balls, discs, intervals): `|y - c(t)|² < r²` over the first len(center) axes,
with c(t) = center + t · velocity."""


import functools
from dataclasses import dataclass

import numpy as np

from ..errors import ProblemError
from .base import MAX_COORDINATE, KernelFuncs, Shape, floats


@dataclass(frozen=True)
class Sphere(Shape):
    """A ball (circle, interval) over the first len(center) axes, moving at `velocity` per step."""

    center: tuple[float, ...]
    radius: float
    velocity: tuple[float, ...] | None = None

    kind = "sphere"
    plural = "spheres"
    position_key = "center"

    def __post_init__(self) -> None:
        center = floats(self.center, "center")
        object.__setattr__(self, "center", center)
        try:
            radius = float(self.radius)
        except (TypeError, ValueError):
            raise ProblemError("radius", f"must be a non-negative number, got {self.radius!r}") from None
        if not np.isfinite(radius) or radius < 0:
            raise ProblemError("radius", f"must be a non-negative number, got {self.radius}")
        if radius > MAX_COORDINATE:
            raise ProblemError("radius", f"must be at most {MAX_COORDINATE:g} (it is squared in float32), got {radius:g}")
        object.__setattr__(self, "radius", radius)
        velocity = (0.0,) * len(center) if self.velocity is None else floats(self.velocity, "velocity")
        if len(velocity) != len(center):
            raise ProblemError("velocity", f"has {len(velocity)} entries but center has {len(center)}")
        object.__setattr__(self, "velocity", velocity)

    @property
    def ndim(self) -> int:
        return len(self.center)

    def center_at(self, t: float) -> np.ndarray:
        return np.asarray(self.center) + t * np.asarray(self.velocity)

    def distance2(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        """|y - c(t)|² over the sphere's axes: the one distance every test below uses."""
        d = np.asarray(states, dtype=np.float64)[..., : self.ndim] - self.center_at(t)
        return np.sum(d * d, axis=-1)

    def contains(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        return self.distance2(states, t) < self.radius**2

    def signed_distance(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        return np.sqrt(self.distance2(states, t)) - self.radius

    def level(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        """|y - c(t)|² - r²: the keep-in function g_t of the invariant-set problem (paper §7)."""
        return self.distance2(states, t) - self.radius**2

    def bounds(self, t: float = 0) -> tuple[np.ndarray, np.ndarray]:
        c = self.center_at(t)
        return c - self.radius, c + self.radius

    @staticmethod
    def row_width(n: int) -> int:
        return 3 * n + 1

    def pack(self, n: int) -> np.ndarray:
        """center(n) | velocity(n) | axis mask(n) | radius; untested axes have mask 0."""
        k = self.ndim
        if k > n:
            raise ProblemError("center", f"has {k} coordinates but the state has {n}")
        row = np.zeros(3 * n + 1, dtype=np.float32)
        row[:k] = self.center
        row[n : n + k] = self.velocity
        row[2 * n : 2 * n + k] = 1.0
        row[3 * n] = self.radius
        return row

    @classmethod
    def from_row(cls, row: np.ndarray, n: int, side: dict | None = None) -> "Sphere":
        row = np.asarray(row, dtype=np.float64)
        mask = row[2 * n : 3 * n]
        k = int(np.sum(mask == 1.0))
        if not 1 <= k <= n or not (np.all(mask[:k] == 1.0) and np.all(mask[k:] == 0.0)):
            raise ProblemError("axis mask", "must be 1 on the first k axes and 0 after")
        if np.any(row[k:n] != 0.0) or np.any(row[n + k : 2 * n] != 0.0):
            raise ProblemError("center", "must be 0 on the axes the sphere does not test")
        return cls(tuple(row[:k]), float(row[3 * n]), tuple(row[n : n + k]))

    @staticmethod
    def kernel_funcs(n: int) -> KernelFuncs:
        return _sphere_funcs(n)

    def view_geometry(self, frame):
        g, lo, hi = frame.g, frame.lower, frame.upper
        tested = min(self.ndim, frame.shown)
        center = frame.to_view(np.pad(np.asarray(self.center), (0, frame.ndim - self.ndim)))
        r = self.radius
        if frame.mode == "plane":
            if frame.shown == 1 or tested == 1:  # an interval of x1: a strip across the plane
                center[1], center[2] = (lo[1] + hi[1]) / 2, frame.thickness / 2
                return g.Box([2 * r, hi[1] - lo[1], frame.thickness]), frame.translation(center)
            center[2] = frame.thickness / 2
            return g.Cylinder(frame.thickness, radius=r), frame.translation(center) @ frame.upright
        if tested >= 3:
            return g.Sphere(r), frame.translation(center)
        if tested == 2:
            center[2] = (lo[2] + hi[2]) / 2
            return g.Cylinder(hi[2] - lo[2], radius=r), frame.translation(center) @ frame.upright
        center[1:] = (lo[1:] + hi[1:]) / 2
        return g.Box([2 * r, hi[1] - lo[1], hi[2] - lo[2]]), frame.translation(center)


@functools.cache
def _sphere_funcs(n: int) -> KernelFuncs:
    import warp as wp

    from ..kernels.types import state_type

    vec = state_type(n)
    RADIUS = 3 * n

    @wp.func
    def axis_term(rows: wp.array2d(dtype=wp.float32), r: int, a: int, ya: float, t: float) -> float:
        """(y_a - c_a(t))² where axis a is tested (mask 1), else 0."""
        d = ya - (rows[r, a] + t * rows[r, n + a])
        return rows[r, 2 * n + a] * d * d

    @wp.func
    def distance2(rows: wp.array2d(dtype=wp.float32), r: int, y: vec, t: float) -> float:
        """|y - c(t)|² over the tested axes: the one sphere distance of the kernels."""
        d2 = float(0.0)
        for k in range(n):
            d2 = d2 + axis_term(rows, r, k, y[k], t)
        return d2

    @wp.func
    def term_bound(rows: wp.array2d(dtype=wp.float32), r: int, t: float) -> float:
        radius = rows[r, RADIUS]
        return radius * radius

    @wp.func
    def below(rows: wp.array2d(dtype=wp.float32), r: int, y: vec, t: float, bound: float) -> int:
        """distance2 < bound, stopping at the first axis whose share alone reaches the bound (the
        sum of non-negative shares, rounded, is at least each share: the same answer)."""
        d2 = float(0.0)
        for k in range(n):
            share = axis_term(rows, r, k, y[k], t)
            if share >= bound:
                return 0
            d2 = d2 + share
        if d2 < bound:
            return 1
        return 0

    @wp.func
    def inside(rows: wp.array2d(dtype=wp.float32), r: int, y: vec, t: float) -> int:
        return below(rows, r, y, t, term_bound(rows, r, t))

    @wp.func
    def level(rows: wp.array2d(dtype=wp.float32), r: int, y: vec, t: float) -> float:
        radius = rows[r, RADIUS]
        return distance2(rows, r, y, t) - radius * radius

    @wp.func
    def signed_distance(rows: wp.array2d(dtype=wp.float32), r: int, y: vec, t: float) -> float:
        return wp.sqrt(distance2(rows, r, y, t)) - rows[r, RADIUS]

    @wp.func
    def meets(rows: wp.array2d(dtype=wp.float32), r: int, lo: vec, hi: vec, t: float) -> int:
        """The box's point nearest the centre, with a relative margin: conservative in float32."""
        p = vec()
        for k in range(n):
            p[k] = wp.clamp(rows[r, k] + t * rows[r, n + k], lo[k], hi[k])
        radius = rows[r, RADIUS]
        return below(rows, r, p, t, radius * radius * 1.0001 + 1.0e-12)

    return KernelFuncs(inside, level, signed_distance, meets, axis_term, term_bound)
