"""The `Shape` protocol: what a region shape (sphere, box, mesh…) provides to every layer.

A shape over the first `ndim` state axes, possibly moving at `velocity` per step, gives
- NumPy membership (`contains`) and signed distance, for masks, references and reports;
- one row of floats (`pack`, `from_row`): its kernel data, also stored in result files;
- `wp.func`s (`kernel_funcs(n)`): inside, level, signed distance and the cull's box test, and
  where the test is separable over the axes its per-axis shares (for the stencil's cull);
- its bounding box at t, for the cull;
- its meshcat geometry (`view_geometry`), for the viewer.

Inside means strictly inside. A shape with k < n coordinates tests the first k axes only."""

from __future__ import annotations

import abc

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..errors import ProblemError

#: The largest coordinate, radius or velocity of a shape: squared in float32 (max ≈ 3.4e38).
MAX_COORDINATE = 1.0e18


def floats(values, key: str) -> tuple[float, ...]:
    """A non-empty tuple of finite floats, or a ProblemError naming `key`."""
    try:
        arr = np.atleast_1d(np.asarray(values, dtype=np.float64))
    except (TypeError, ValueError):
        raise ProblemError(key, "expected a non-empty list of numbers") from None
    if arr.ndim != 1 or arr.size == 0:
        raise ProblemError(key, "expected a non-empty list of numbers")
    if not np.all(np.isfinite(arr)):
        raise ProblemError(key, "must be finite numbers")
    if np.any(np.abs(arr) > MAX_COORDINATE):
        raise ProblemError(key, f"must lie within ±{MAX_COORDINATE:g} (the kernels compute in float32)")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class KernelFuncs:
    """A shape kind's `wp.func`s over rows of its packed table, for states with n coordinates:

    inside(rows, r, y, t) -> int            1 when y is strictly inside row r at time t
    level(rows, r, y, t) -> float           negative inside, >= 0 outside (keep-in g_t)
    signed_distance(rows, r, y, t) -> float Euclidean, negative inside
    meets(rows, r, lo, hi, t) -> int        0 only if no point of the box [lo, hi] is inside

    and, for a kind whose test is separable over the axes (sphere, box; None otherwise):

    axis_term(rows, r, a, ya, t) -> float   axis a's share of the test at coordinate ya
    term_bound(rows, r, t) -> float         inside exactly when the shares summed in axis order,
                                            ((s_0 + s_1) + s_2) …, are below it

    With them the stencil's cull tests a node's V^n next states from n · V shares a shape
    (kernels/obstacle_tests.py); `inside` must compute the same sum, so that both agree bit for bit.
    """

    inside: Any
    level: Any
    signed_distance: Any
    meets: Any
    axis_term: Any = None
    term_bound: Any = None


class Shape(abc.ABC):
    """Base of the shape kinds; subclasses are frozen dataclasses registered in shapes/__init__."""

    #: Registry name (result-file keys use `plural`: `obstacle_spheres`).
    kind: ClassVar[str] = ""
    plural: ClassVar[str] = ""
    #: The field that fixes the shape's dimension (error keys: `obstacles.spheres[2].center`).
    position_key: ClassVar[str] = ""
    #: Rows of this kind differ in width (`row_width` is then the least; a polygon's vertices).
    variable_width: ClassVar[bool] = False
    #: The kind's kernel funcs also take the region's per-row `wp.Mesh` ids (rows, meshes, r, ...).
    reads_meshes: ClassVar[bool] = False

    @property
    @abc.abstractmethod
    def ndim(self) -> int:
        """How many leading state axes the shape tests."""

    @property
    def tested_axes(self) -> set[int]:
        """The state axes the shape tests."""
        return set(range(self.ndim))

    def state_velocity(self, n: int) -> np.ndarray:
        """The shape's velocity as a state vector of n coordinates (0 on the axes it does not test)."""
        v = np.zeros(n)
        axes = getattr(self, "axes", range(self.ndim))
        v[list(axes)] = np.asarray(self.velocity, dtype=np.float64)  # type: ignore[attr-defined]
        return v

    @property
    def moving(self) -> bool:
        return bool(np.any(np.asarray(self.velocity, dtype=np.float64) != 0.0))  # type: ignore[attr-defined]

    # NumPy side ------------------------------------------------------------------------------
    @abc.abstractmethod
    def contains(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        """True where states (..., n) are strictly inside at time t."""

    @abc.abstractmethod
    def signed_distance(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        """Euclidean distance to the surface, negative inside."""

    def level(self, states: np.ndarray, t: float = 0) -> np.ndarray:
        """The keep-in function of this shape: negative inside (the kernel's `level`)."""
        return self.signed_distance(states, t)

    @abc.abstractmethod
    def bounds(self, t: float = 0) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corners of a box holding the shape at t (its ndim axes)."""

    # Kernel data -------------------------------------------------------------------------------
    @staticmethod
    @abc.abstractmethod
    def row_width(n: int) -> int:
        """Floats in one packed row for states with n coordinates."""

    @abc.abstractmethod
    def pack(self, n: int) -> np.ndarray:
        """The shape as one float32 row (the kernels' data, and the result file's)."""

    @classmethod
    @abc.abstractmethod
    def from_row(cls, row: np.ndarray, n: int, side: dict | None = None) -> "Shape":
        """The shape a packed row holds (with its `side_arrays`, for kinds that have them);
        ProblemError unless the row is exactly a `pack`."""

    def side_arrays(self) -> dict[str, np.ndarray]:
        """Arrays a result file keeps beside the row (a mesh's vertices and faces; none by default)."""
        return {}

    @classmethod
    def check_row(cls, row: np.ndarray, n: int) -> str | None:
        """Why a stored row is not a valid shape of this kind (None when it is)."""
        try:
            cls.from_row(row, n)
        except ProblemError as exc:
            return exc.reason
        return None

    @staticmethod
    @abc.abstractmethod
    def kernel_funcs(n: int) -> KernelFuncs:
        """The kind's `wp.func`s for states with n coordinates."""

    # Viewer ------------------------------------------------------------------------------------
    @abc.abstractmethod
    def view_geometry(self, frame) -> tuple[Any, np.ndarray]:
        """meshcat geometry at t = 0 and its transform, in the viewer's `frame`
        (gbe_warp/viewer/scene_objects.py: to_view, bounds, thickness, mode, shown)."""
