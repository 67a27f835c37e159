"""A result file read back as what the viewer draws: grid, V(·,0), shapes, rollouts, and how
state axes map onto the three axes of the view.

Reads the `.npz` with NumPy only (via `gbe_warp.results`); never touches the solver or kernels."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ProblemError, ResultError
from ..memory import host_available_bytes
from ..results import REGION_KEYS, read_result
from ..shapes import SHAPES, Shape

#: The largest grid the viewer draws (level sets are marched on the host, in float64), and the
#: most bytes of arrays it reads from a result file.
MAX_VIEW_NODES = 1 << 26
VIEW_BUDGET_BYTES = 1 << 30


@dataclass(frozen=True)
class Rollout:
    states: np.ndarray  # (L+1, n)
    inputs: np.ndarray  # (L, m)
    status: int


@dataclass(frozen=True)
class ViewData:
    """Everything drawn, in state coordinates. `mode` is "plane" (2-D view in the (x1, x2)
    plane: 1-D and 2-D grids, and Dubins, whose third axis is the heading) or "space" (3-D
    view of the first three axes). `display_axes` are the state axes shown; `slice_axes` are
    the axes that level sets are cut through (the Dubins heading, or axes 4..n)."""

    path: str
    value: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    points: np.ndarray
    periodic: np.ndarray
    horizon: int
    objective: str
    model: str
    name: str
    obstacles: tuple[Shape, ...]
    target: tuple[Shape, ...]
    keep_in: tuple[Shape, ...]
    rollouts: tuple[Rollout, ...]
    mode: str
    display_axes: tuple[int, ...]
    slice_axes: tuple[int, ...]
    heading_axis: int | None

    @property
    def ndim(self) -> int:
        return int(self.points.size)

    def axis_nodes(self, k: int) -> np.ndarray:
        """Coordinates of the grid nodes along state axis k (periodic: upper excluded)."""
        n = int(self.points[k])
        if self.periodic[k]:
            return self.lower[k] + (self.upper[k] - self.lower[k]) * np.arange(n) / n
        return np.linspace(self.lower[k], self.upper[k], n)


def _shape_rows(kind: type[Shape], table: np.ndarray, n: int, key: str, path: str,
                arrays: dict | None = None) -> tuple[Shape, ...]:
    """The shapes of one kind from its result-file table (rows: the kind's `pack`), with the
    arrays a row keeps beside it (`<key>_<i>_<name>`: a mesh's vertices and faces)."""
    width = kind.row_width(n)
    table = np.asarray(table, dtype=np.float64)
    if table.size == 0:
        table = np.zeros((0, width))
    if table.ndim != 2:
        raise ResultError(f"{path}: {key} has shape {table.shape}, expected (shapes, {width})")
    if table.shape[1] != width and not (kind.variable_width and table.shape[1] >= width):
        raise ResultError(f"{path}: {key} has {table.shape[1]} columns, expected {width}")
    shapes = []
    for i, row in enumerate(table):
        side = {k[len(f"{key}_{i}_"):]: v for k, v in (arrays or {}).items() if k.startswith(f"{key}_{i}_")}
        try:
            shapes.append(kind.from_row(row, n, side or None))
        except ProblemError as exc:
            raise ResultError(f"{path}: {key} row {i}: {exc.key} {exc.reason}") from None
    return tuple(shapes)


def load(path) -> ViewData:
    """Read and check a result file; one clear `ResultError` line for anything wrong with it."""
    path = str(path)
    if not Path(path).is_file():
        what = "is not a file (a folder, a device or a pipe)" if Path(path).exists() else "no such result file"
        raise ResultError(f"{path}: {what}; expected a result .npz written by `gbe-warp solve`")
    # Keys, dtypes and shapes are checked before anything is allocated, within the viewer's budget.
    arrays = read_result(path, budget_bytes=min(host_available_bytes() // 2, VIEW_BUDGET_BYTES))
    points = np.asarray(arrays["points"], dtype=np.int64).reshape(-1)
    n = int(points.size)
    lower = np.asarray(arrays["lower"], dtype=np.float64)
    upper = np.asarray(arrays["upper"], dtype=np.float64)
    periodic = np.asarray(arrays["periodic"], dtype=bool)
    if int(np.prod(points)) > MAX_VIEW_NODES:
        raise ResultError(f"{path}: a grid of {int(np.prod(points)):,} nodes is more than the viewer draws "
                          f"({MAX_VIEW_NODES:,}); view a coarser solve")
    value = np.asarray(arrays["value"], dtype=np.float64)
    meta = arrays["meta"] if isinstance(arrays["meta"], dict) else {}
    horizon = int(arrays["horizon"]) if "horizon" in arrays else int(meta.get("horizon", 0) or 0)
    objective = str(meta.get("objective", ""))
    model = str(meta.get("model", ""))
    rollouts = [Rollout(np.asarray(r["states"], dtype=np.float64), np.asarray(r["inputs"], dtype=np.float64),
                        int(r["status"])) for r in arrays["rollouts"]]

    def region(prefix: str) -> tuple[Shape, ...]:
        return tuple(shape for kind in SHAPES if f"{prefix}_{kind.plural}" in arrays
                     for shape in _shape_rows(kind, arrays[f"{prefix}_{kind.plural}"], n, f"{prefix}_{kind.plural}", path,
                                              arrays))

    heading_axis = 2 if (model == "dubins" and n == 3) else None
    if n <= 2 or heading_axis is not None:
        mode, display, slices = "plane", tuple(range(min(n, 2))), tuple(range(2, n))
    else:
        mode, display, slices = "space", (0, 1, 2), tuple(range(3, n))
    return ViewData(
        path=path, value=value, lower=lower, upper=upper, points=points, periodic=periodic, horizon=horizon,
        objective=objective, model=model, name=str(meta.get("name", "") or Path(path).stem),
        obstacles=region(REGION_KEYS["obstacles"]), target=region(REGION_KEYS["target"]),
        keep_in=region(REGION_KEYS["keep_in"]),
        rollouts=tuple(rollouts), mode=mode, display_axes=display, slice_axes=slices, heading_axis=heading_axis,
    )
