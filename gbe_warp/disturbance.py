"""`Disturbance`: a finite disturbance set D and how the GBE takes it (docs/semantics.md "Games").

    worst:    V(x, t) = min over u of max over d in D of φ_t(x, u, d, V(f(x, u, d, t), t + 1))
    expected: V(x, t) = min over u of Σ_j p_j φ_t(x, u, d_j, V(f(x, u, d_j, t), t + 1))

An input is admissible only if its next state is feasible for every d (of positive probability).
The disturbance enters f (a model with `disturbance_dim` = q), the cost (the `expectation`
objective reads d[0]), or both."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .cartesian import cartesian
from .errors import ProblemError

MODES = ("worst", "expected")
#: The most disturbance values (each is evaluated for every input at every node).
MAX_DISTURBANCES = 4096
#: The most coordinates of a disturbance.
MAX_DISTURBANCE_DIM = 4


@dataclass(frozen=True, eq=False)
class Disturbance:
    """`values`: J rows of q numbers (a flat list: J values of one number); `mode` 'worst' or
    'expected'; `probabilities` (expected only; uniform by default)."""

    values: Any
    mode: str = "worst"
    probabilities: Any = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ProblemError("disturbance.mode", f"expected one of {', '.join(MODES)}, got {self.mode!r}")
        try:
            values = np.array(self.values, dtype=np.float64)
        except (TypeError, ValueError):
            raise ProblemError("disturbance.values", "expected a list of numbers or of equally long lists of "
                                                     "numbers") from None
        if values.ndim == 1:
            values = values[:, None]
        if values.ndim != 2 or values.shape[0] == 0 or values.shape[1] == 0:
            raise ProblemError("disturbance.values", "expected a non-empty list of disturbances")
        if values.shape[0] > MAX_DISTURBANCES:
            raise ProblemError("disturbance.values", f"has {values.shape[0]} disturbances; at most "
                                                     f"{MAX_DISTURBANCES} are supported")
        if values.shape[1] > MAX_DISTURBANCE_DIM:
            raise ProblemError("disturbance.values", f"each disturbance has {values.shape[1]} coordinates; at most "
                                                     f"{MAX_DISTURBANCE_DIM} are supported")
        bad = np.argwhere(~np.isfinite(values))
        if bad.size:
            raise ProblemError(f"disturbance.values[{bad[0][0]}]", "must be finite numbers")
        if self.probabilities is None:
            p = np.full(values.shape[0], 1.0 / values.shape[0])
        else:
            if self.mode == "worst":
                raise ProblemError("disturbance.probabilities", "only with mode = 'expected' (a worst case has none)")
            try:
                p = np.atleast_1d(np.asarray(self.probabilities, dtype=np.float64))
            except (TypeError, ValueError):
                raise ProblemError("disturbance.probabilities", "expected a list of numbers") from None
            if p.ndim != 1 or p.size != values.shape[0]:
                raise ProblemError("disturbance.probabilities", f"has {p.size} entries but there are "
                                                                f"{values.shape[0]} disturbances")
            if not np.all(np.isfinite(p)) or np.any(p < 0) or abs(p.sum() - 1.0) > 1e-6:
                raise ProblemError("disturbance.probabilities", f"must be finite, non-negative and sum to 1, got "
                                                                f"{p.tolist() if p.size <= 8 else f'sum {p.sum():g}'}")
        values.setflags(write=False)
        p.setflags(write=False)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "probabilities", p)

    def __eq__(self, other) -> bool:
        return (isinstance(other, Disturbance) and self.mode == other.mode
                and np.array_equal(self.values, other.values) and np.array_equal(self.probabilities, other.probabilities))

    def __hash__(self) -> int:
        return hash((self.mode, self.values.tobytes(), self.probabilities.tobytes()))

    def __repr__(self) -> str:
        return f"Disturbance({self.count} × {self.dim}, mode={self.mode!r})"

    @property
    def count(self) -> int:
        return int(self.values.shape[0])

    @property
    def dim(self) -> int:
        return int(self.values.shape[1])

    @property
    def weights(self) -> np.ndarray:
        """What the kernels weigh each outcome by: the probabilities, or 1 in a worst case (where a
        weight of 0 would mean 'ignored')."""
        return self.probabilities if self.mode == "expected" else np.ones(self.count)


def disturbance_grid(lower: Sequence[float], upper: Sequence[float], points: Sequence[int]) -> np.ndarray:
    """Every disturbance of a Cartesian grid over a box, shape (count, q), last axis fastest."""
    return cartesian(lower, upper, points, "disturbance", MAX_DISTURBANCES, "disturbance")
