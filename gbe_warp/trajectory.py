"""`Trajectory`: one closed-loop rollout, as plain NumPy data."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .kernels.status import REACHED_TARGET, STATUS_NAMES


@dataclass(frozen=True)
class Trajectory:
    """A closed-loop rollout: `states` (L+1, n), `inputs` (L, m), their indices into U, why it
    stopped (`status`: kernels/status.py) and, in a game, the disturbances (L, q) it met with
    their indices into D (empty without one)."""

    states: np.ndarray
    inputs: np.ndarray
    input_indices: np.ndarray
    status: int
    disturbances: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    disturbance_indices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def steps(self) -> int:
        return int(self.inputs.shape[0])

    @property
    def reached_target(self) -> bool:
        return self.status == REACHED_TARGET

    @property
    def status_text(self) -> str:
        return STATUS_NAMES.get(self.status, f"status {self.status}")
