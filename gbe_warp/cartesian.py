"""Cartesian grids of values over a box: the input set U and the disturbance set D of a grid."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from .errors import ProblemError


def cartesian(lower: Sequence[float], upper: Sequence[float], points: Sequence[int], key: str = "inputs",
              limit: int = 65535, noun: str = "input") -> np.ndarray:
    """All values of a Cartesian grid over a box, shape (count, m), last axis fastest; an axis with
    one point takes the middle of its interval. Errors name `key` (`inputs.points[1]`), and a grid
    of more than `limit` values is refused."""
    try:
        lower, upper, points = (np.atleast_1d(np.asarray(v, dtype=np.float64)) for v in (lower, upper, points))
    except (TypeError, ValueError):
        raise ProblemError(key, "lower, upper and points must be lists of numbers") from None
    if not (lower.shape == upper.shape == points.shape) or lower.ndim != 1:
        raise ProblemError(key, f"lower, upper and points need one entry per {noun} axis")
    for k in range(lower.size):
        for name, value in ((f"{key}.lower", lower[k]), (f"{key}.upper", upper[k])):
            if not np.isfinite(value):
                raise ProblemError(f"{name}[{k}]", f"must be a finite number, got {value}")
        if not points[k].is_integer():
            raise ProblemError(f"{key}.points[{k}]", f"must be a whole number, got {points[k]:g}")
        if points[k] < 1:
            raise ProblemError(f"{key}.points[{k}]", f"must be at least 1, got {points[k]:g}")
        if points[k] > 1 and lower[k] >= upper[k]:
            raise ProblemError(f"{key}.upper", f"axis {k}: lower {lower[k]:g} must be below upper {upper[k]:g}")
        if lower[k] > upper[k]:
            raise ProblemError(f"{key}.upper", f"axis {k}: lower {lower[k]:g} is above upper {upper[k]:g}")
    count = 1
    for p in points:
        count *= int(p)
    if count > limit:
        raise ProblemError(f"{key}.points", f"makes {count} {noun}s; at most {limit} are supported")
    axes = []
    for k in range(lower.size):
        if int(points[k]) == 1:
            axes.append(np.array([(lower[k] + upper[k]) / 2]))
        else:
            axes.append(np.linspace(lower[k], upper[k], int(points[k])))
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([a.reshape(-1) for a in mesh], axis=1)
