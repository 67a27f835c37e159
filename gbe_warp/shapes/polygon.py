"""Planar polygons with holes over two state axes (a floor plan): inside by the even-odd rule over
every ring — so a hole is outside — and strictly inside: a point on an edge (its cross product
with the edge exactly 0, within the edge's box) is outside; the exact Euclidean signed distance
to the edges. The rings move with `velocity` per step.

The row packs the rings' vertices themselves, so a polygon needs no data beside its row (its
width varies with its vertices; the kernels' table pads every row to the widest)."""


import functools
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..errors import ProblemError
from .base import KernelFuncs, Shape, floats

#: The most vertices of one polygon, its rings together (each vertex costs every test an edge).
MAX_POLYGON_POINTS = 4096
#: The row's header: axes(2) | velocity(2) | bounding box lo(2), hi(2) | entries; then the rings,
#: each closed (its first vertex again at its end), separated by a (nan, nan) entry.
HEADER = 9


def _ring(points, key: str) -> tuple[tuple[float, float], ...]:
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise ProblemError(key, "expected a list of [x, y] points") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ProblemError(key, f"expected a list of [x, y] points, got shape {arr.shape}")
    flat = floats(arr.ravel(), key)
    arr = np.asarray(flat).reshape(-1, 2)
    if np.array_equal(arr[0], arr[-1]) and len(arr) > 1:
        arr = arr[:-1]  # a ring written closed
    if len(arr) < 3:
        raise ProblemError(key, f"a ring needs at least 3 points, got {len(arr)}")
    x, y = arr[:, 0], arr[:, 1]
    area = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    if not abs(area) > 0.0:
        raise ProblemError(key, "the ring encloses no area (its points are on one line, or its parts cancel where it crosses itself)")
    return tuple((float(a), float(b)) for a, b in arr)


@dataclass(frozen=True)
class Polygon(Shape):
    """A polygon over the state axes `axes` (two of them, default the first two): the outer ring
    `points` and any `holes`, moving at `velocity` per step."""

    points: tuple[tuple[float, float], ...]
    holes: tuple[tuple[tuple[float, float], ...], ...] = ()
    axes: tuple[int, int] = (0, 1)
    velocity: tuple[float, float] | None = None

    kind = "polygon"
    plural = "polygons"
    position_key = "points"
    variable_width: ClassVar[bool] = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", _ring(self.points, "points"))
        holes = tuple(_ring(h, f"holes[{i}]") for i, h in enumerate(self.holes))
        object.__setattr__(self, "holes", holes)
        try:
            axes = tuple(int(a) for a in self.axes)
        except (TypeError, ValueError):
            raise ProblemError("axes", f"expected two state axes, got {self.axes!r}") from None
        if len(axes) != 2 or axes[0] == axes[1] or min(axes) < 0 or any(a != b for a, b in zip(axes, self.axes)):
            raise ProblemError("axes", f"expected two different state axes (whole numbers >= 0), got {self.axes!r}")
        object.__setattr__(self, "axes", axes)
        velocity = (0.0, 0.0) if self.velocity is None else floats(self.velocity, "velocity")
        if len(velocity) != 2:
            raise ProblemError("velocity", f"has {len(velocity)} entries; a polygon moves in its plane (2)")
        object.__setattr__(self, "velocity", velocity)
        count = len(self.points) + sum(len(h) for h in holes)
        if count > MAX_POLYGON_POINTS:
            raise ProblemError("points", f"the polygon has {count} vertices; at most {MAX_POLYGON_POINTS} are "
                                         "supported (simplify it)")

    @property
    def ndim(self) -> int:
        return max(self.axes) + 1

    @property
    def tested_axes(self) -> set[int]:
        return set(self.axes)

    @property
    def rings(self) -> tuple[np.ndarray, ...]:
        return tuple(np.asarray(r, dtype=np.float64) for r in (self.points, *self.holes))

    def _edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Every edge's two ends, (E, 2) each, rings together."""
        starts = np.concatenate(self.rings)
        ends = np.concatenate([np.roll(r, -1, axis=0) for r in self.rings])
        return starts, ends

    def _plane(self, states: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        states = np.asarray(states, dtype=np.float64)
        v = np.asarray(self.velocity)
        return states[..., self.axes[0]] - t * v[0], states[..., self.axes[1]] - t * v[1]

    def _odd_and_distance(self, states, t):
        px, py = self._plane(states, t)
        a, b = self._edges()
        px, py = px[..., None], py[..., None]
        x0, y0, x1, y1 = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
        crosses = (y0 > py) != (y1 > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
        odd = (np.sum(crosses & (px < xc), axis=-1) % 2) == 1
        ex, ey = x1 - x0, y1 - y0
        on = ((ex * (py - y0) - ey * (px - x0)) == 0) & (np.minimum(x0, x1) <= px) & (px <= np.maximum(x0, x1)) \
            & (np.minimum(y0, y1) <= py) & (py <= np.maximum(y0, y1))
        s = np.clip(((px - x0) * ex + (py - y0) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        d = np.sqrt(np.min((px - x0 - s * ex) ** 2 + (py - y0 - s * ey) ** 2, axis=-1))
        return odd & ~on.any(axis=-1), d

    def contains(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        """Strictly inside (in float32 on the kernels' side: compare with float32 coordinates)."""
        return self._odd_and_distance(states, t)[0]

    def signed_distance(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        odd, d = self._odd_and_distance(states, t)
        return np.where(odd, -d, d)

    def bounds(self, t: float = 0) -> tuple[np.ndarray, np.ndarray]:
        """The box of the outer ring at t on the polygon's axes, unbounded on the others."""
        lo = np.full(self.ndim, -np.inf)
        hi = np.full(self.ndim, np.inf)
        outer = np.asarray(self.points) + t * np.asarray(self.velocity)
        for j, a in enumerate(self.axes):
            lo[a], hi[a] = outer[:, j].min(), outer[:, j].max()
        return lo, hi

    @staticmethod
    def row_width(n: int) -> int:
        """The header; the rings follow (`pack` has the polygon's own width)."""
        return HEADER

    def pack(self, n: int) -> np.ndarray:
        if self.ndim > n:
            raise ProblemError("axes", f"names axis {max(self.axes)} but the state has {n}")
        entries = []
        for i, ring in enumerate(self.rings):
            if i:
                entries.append([np.nan, np.nan])
            entries.extend(ring.tolist())
            entries.append(ring[0].tolist())
        outer = np.asarray(self.points)
        head = [*self.axes, *self.velocity, *outer.min(axis=0), *outer.max(axis=0), len(entries)]
        return np.concatenate([np.asarray(head, np.float64), np.asarray(entries).ravel()]).astype(np.float32)

    @classmethod
    def from_row(cls, row: np.ndarray, n: int, side: dict | None = None) -> "Polygon":
        row = np.asarray(row, dtype=np.float64)
        if row.size < HEADER or not np.all(np.isfinite(row[:HEADER])):
            raise ProblemError("points", "the row's header is cut short or not finite")
        count = row[HEADER - 1]
        if not count.is_integer() or not 4 <= count <= (row.size - HEADER) // 2:
            raise ProblemError("points", f"the row holds {(row.size - HEADER) // 2} entries, not {count:g}")
        count = int(count)
        body = row[HEADER : HEADER + 2 * count].reshape(count, 2)
        if np.any(row[HEADER + 2 * count :] != 0.0):
            raise ProblemError("points", "the row continues past its entries")
        breaks = np.flatnonzero(np.isnan(body).any(axis=1))
        rings = np.split(body, breaks)
        rings = [r[1:] if i else r for i, r in enumerate(rings)]  # drop the separators
        for r in rings:
            if len(r) < 4 or not np.array_equal(r[0], r[-1]) or not np.all(np.isfinite(r)):
                raise ProblemError("points", "a ring of the row is not closed")
        if not (row[0].is_integer() and row[1].is_integer()):
            raise ProblemError("axes", f"must be whole numbers, got {row[:2].tolist()}")
        polygon = cls(tuple(map(tuple, rings[0][:-1])), tuple(tuple(map(tuple, r[:-1])) for r in rings[1:]),
                      (int(row[0]), int(row[1])), tuple(row[2:4]))
        if polygon.ndim > n:
            raise ProblemError("axes", f"names axis {max(polygon.axes)} but the state has {n}")
        return polygon

    @staticmethod
    def kernel_funcs(n: int) -> KernelFuncs:
        return _polygon_funcs(n)

    def view_geometry(self, frame):
        """Walls along every edge, as tall as the view's plane is thick (or the view's depth)."""
        g = frame.g
        height = frame.thickness if frame.mode == "plane" else float(frame.upper[2] - frame.lower[2])
        base = 0.0 if frame.mode == "plane" else float(frame.lower[2])
        vertices, faces = [], []
        for ring in self.rings:
            for p, q in zip(ring, np.roll(ring, -1, axis=0)):
                pts = []
                for xy in (p, q):
                    state = np.zeros(frame.ndim)
                    state[self.axes[0]], state[self.axes[1]] = xy
                    pts.append(frame.to_view(state)[:2])
                k = len(vertices)
                vertices += [[*pts[0], base], [*pts[1], base], [*pts[1], base + height], [*pts[0], base + height]]
                faces += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
        return g.TriangularMeshGeometry(np.asarray(vertices, np.float32), np.asarray(faces, np.uint32)), np.eye(4)


@functools.cache
def _polygon_funcs(n: int) -> KernelFuncs:
    import warp as wp

    from ..kernels.floats import not_a_number
    from ..kernels.types import state_type

    vec = state_type(n)
    H = HEADER

    @wp.func
    def odd_and_distance(rows: wp.array2d(dtype=wp.float32), r: int, y: vec, t: float) -> wp.vec2:
        """(1 if y is inside by the even-odd rule over every ring and on no edge, else 0; the
        distance to the edges)."""
        px = y[int(rows[r, 0])] - t * rows[r, 2]
        py = y[int(rows[r, 1])] - t * rows[r, 3]
        count = int(rows[r, H - 1])
        odd = int(0)
        on = int(0)
        best = float(wp.inf)
        for e in range(count - 1):
            x0 = rows[r, H + 2 * e]
            y0 = rows[r, H + 2 * e + 1]
            x1 = rows[r, H + 2 * e + 2]
            y1 = rows[r, H + 2 * e + 3]
            if not_a_number(x0) or not_a_number(x1):  # a NaN pair ends a ring
                continue
            if (y0 > py) != (y1 > py):
                if px < x0 + (py - y0) * (x1 - x0) / (y1 - y0):
                    odd = 1 - odd
            ex = x1 - x0
            ey = y1 - y0
            if ex * (py - y0) - ey * (px - x0) == 0.0:
                if wp.min(x0, x1) <= px and px <= wp.max(x0, x1) and wp.min(y0, y1) <= py and py <= wp.max(y0, y1):
                    on = 1
            s = wp.clamp(((px - x0) * ex + (py - y0) * ey) / (ex * ex + ey * ey), 0.0, 1.0)
            dx = px - x0 - s * ex
            dy = py - y0 - s * ey
            best = wp.min(best, dx * dx + dy * dy)
        return wp.vec2(float(odd * (1 - on)), wp.sqrt(best))

    @wp.func
    def inside(rows: wp.array2d(dtype=wp.float32), r: int, y: vec, t: float) -> int:
        if odd_and_distance(rows, r, y, t)[0] > 0.5:
            return 1
        return 0

    @wp.func
    def signed_distance(rows: wp.array2d(dtype=wp.float32), r: int, y: vec, t: float) -> float:
        q = odd_and_distance(rows, r, y, t)
        if q[0] > 0.5:
            return -q[1]
        return q[1]

    @wp.func
    def meets(rows: wp.array2d(dtype=wp.float32), r: int, lo: vec, hi: vec, t: float) -> int:
        """The box of the outer ring against the box's sides on the polygon's two axes."""
        for j in range(2):
            a = int(rows[r, j])
            shift = t * rows[r, 2 + j]
            if hi[a] < rows[r, 4 + j] + shift or lo[a] > rows[r, 6 + j] + shift:
                return 0
        return 1

    return KernelFuncs(inside, signed_distance, signed_distance, meets)
