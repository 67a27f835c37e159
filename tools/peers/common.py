"""What every peer shares: a benchmark workload as plain float32 numpy data, and memory planning.

`PeerProblem.from_problem` reads a `gbe_warp.Problem` (duck-typed: only its public fields) and
rounds every number to float32 exactly as the engine's kernel arguments are rounded
(gbe_warp/_warp.py), so a peer that follows docs/semantics.md in float32 reproduces the
engine's V up to the rounding of individual operations."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

#: Fractional grid coordinates within this many cells of a node count as on the node (kernels/types.py).
SNAP = 1.0e-4

#: What a min_time dead end (no admissible input, off the target) holds: it never arrives, later
#: than any horizon (kernels/objectives.py; exact in float32).
DEAD_END_STEPS = float(2**30)

DYNAMICS = ("dubins", "integrator", "linear")

f32 = np.float32


@dataclass(frozen=True)
class PeerRegion:
    """A union of spheres and boxes over leading state axes, static or moving (float32)."""

    sphere_axes: tuple[int, ...]      # K per sphere: how many leading axes it tests
    sphere_radius2: tuple[float, ...]  # r·r in float32 (exact float32 values as Python floats)
    sphere_center: np.ndarray         # (S, n) float32, zeros past K
    sphere_velocity: np.ndarray       # (S, n) float32 per step
    box_axes: tuple[int, ...]
    box_lower: np.ndarray             # (B, n) float32
    box_upper: np.ndarray
    box_velocity: np.ndarray

    @classmethod
    def from_region(cls, region, n: int) -> PeerRegion:
        spheres = region.sphere_table(n)  # center(n) | velocity(n) | mask(n) | radius
        boxes = region.box_table(n)       # lower(n) | upper(n) | velocity(n)
        axes = tuple(round(float(row[2 * n : 3 * n].sum())) for row in spheres)
        for row, k in zip(spheres, axes):
            if not np.all(row[2 * n : 2 * n + k] == 1.0):
                raise NotImplementedError("sphere axis masks must cover leading axes")
        radius = spheres[:, 3 * n].astype(f32)
        box_axes = []
        for row in boxes:
            k = 0
            while k < n and np.isfinite(row[k]):
                k += 1
            box_axes.append(k)
        return cls(
            sphere_axes=axes,
            sphere_radius2=tuple(float(f32(r) * f32(r)) for r in radius),
            sphere_center=np.ascontiguousarray(spheres[:, :n], dtype=f32).reshape(-1, n),
            sphere_velocity=np.ascontiguousarray(spheres[:, n : 2 * n], dtype=f32).reshape(-1, n),
            box_axes=tuple(box_axes),
            box_lower=np.ascontiguousarray(boxes[:, :n], dtype=f32).reshape(-1, n),
            box_upper=np.ascontiguousarray(boxes[:, n : 2 * n], dtype=f32).reshape(-1, n),
            box_velocity=np.ascontiguousarray(boxes[:, 2 * n : 3 * n], dtype=f32).reshape(-1, n),
        )

    @property
    def empty(self) -> bool:
        return not self.sphere_axes and not self.box_axes

    @property
    def moving(self) -> bool:
        return bool(np.any(self.sphere_velocity != 0) or np.any(self.box_velocity != 0))

    def centers_at(self, t: int) -> np.ndarray:
        """Sphere centres c + t·v at step t, rounded as the kernel rounds them."""
        return (self.sphere_center + f32(t) * self.sphere_velocity).astype(f32)

    def boxes_at(self, t: int) -> np.ndarray:
        """(B, 2, n): lower + t·v and upper + t·v at step t."""
        shift = f32(t) * self.box_velocity
        return np.stack([self.box_lower + shift, self.box_upper + shift], axis=1).astype(f32)

    def centers_all(self, horizon: int) -> np.ndarray:
        return np.stack([self.centers_at(t) for t in range(horizon + 1)]).reshape(horizon + 1, -1, self.sphere_center.shape[1])

    def boxes_all(self, horizon: int) -> np.ndarray:
        n = self.box_lower.shape[1]
        return np.stack([self.boxes_at(t) for t in range(horizon + 1)]).reshape(horizon + 1, -1, 2, n)


@dataclass(frozen=True)
class PeerProblem:
    """A min_time GBE problem in float32: grid, inputs, dynamics, obstacles, target, horizon."""

    shape: tuple[int, ...]
    lower: np.ndarray          # (n,) float32
    upper: np.ndarray
    spacing: np.ndarray
    inv_spacing: np.ndarray    # float32(1 / spacing) with the division done in float64, as the engine
    period: np.ndarray         # float32(upper) - float32(lower), in float32
    periodic: tuple[bool, ...]
    clamped: tuple[bool, ...]
    inputs: np.ndarray         # (M, m) float32
    dynamics: str
    dynamics_params: np.ndarray  # float32, the engine's layout
    obstacles: PeerRegion
    target: PeerRegion
    horizon: int
    name: str = ""

    @classmethod
    def from_problem(cls, problem) -> PeerProblem:
        kind = problem.objective.kind
        if kind != "min_time":
            raise NotImplementedError(f"peers implement the min_time objective only, not {kind!r}")
        name = problem.dynamics.name
        if name not in DYNAMICS:
            raise NotImplementedError(f"peers implement the {', '.join(DYNAMICS)} models, not {name!r}")
        grid = problem.grid
        n = grid.ndim
        lower = np.asarray(grid.lower, dtype=f32)
        upper = np.asarray(grid.upper, dtype=f32)
        return cls(
            shape=tuple(int(p) for p in grid.points),
            lower=lower,
            upper=upper,
            spacing=np.asarray(grid.spacing, dtype=f32),
            inv_spacing=np.asarray([1.0 / s for s in grid.spacing], dtype=f32),
            period=(upper - lower).astype(f32),
            periodic=tuple(bool(p) for p in grid.periodic),
            clamped=tuple(bool(c) for c in (grid.clamped or (False,) * n)),
            inputs=np.ascontiguousarray(problem.inputs, dtype=f32),
            dynamics=name,
            dynamics_params=np.asarray(problem.dynamics.params, dtype=f32),
            obstacles=PeerRegion.from_region(problem.obstacles, n),
            target=PeerRegion.from_region(problem.target, n),
            horizon=int(problem.horizon),
            name=getattr(problem, "name", "") or "",
        )

    # --- sizes -------------------------------------------------------------------------------
    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def input_dim(self) -> int:
        return int(self.inputs.shape[1])

    @property
    def input_count(self) -> int:
        return int(self.inputs.shape[0])

    @property
    def nodes(self) -> int:
        return math.prod(self.shape)

    @property
    def corners(self) -> int:
        return 2**self.ndim

    @property
    def strides(self) -> tuple[int, ...]:
        out = [1] * self.ndim
        for k in range(self.ndim - 2, -1, -1):
            out[k] = out[k + 1] * self.shape[k + 1]
        return tuple(out)

    @property
    def infeasible_value(self) -> float:
        """The cap T: what V reports past the horizon. Inside a sweep obstacle nodes hold +inf and
        dead ends `dead_end_value` (docs/semantics.md); the peers cap only the V(·, 0) they
        return, at min(V, T)."""
        return float(self.horizon)

    @property
    def dead_end_value(self) -> float:
        """What a node with no admissible input holds off the target: 2^30 steps."""
        return DEAD_END_STEPS

    # --- float32 constants of the interpolation, as the kernel evaluates them -------------------
    @property
    def snap(self) -> float:
        return float(f32(SNAP))

    @property
    def minus_snap(self) -> float:
        return float(-f32(SNAP))

    @property
    def one_minus_snap(self) -> float:
        return float(f32(1.0) - f32(SNAP))

    def upper_index_bound(self, k: int) -> float:
        """float(points − 1) + SNAP in float32: s above it is out of bounds."""
        return float(f32(self.shape[k] - 1) + f32(SNAP))

    def axis(self, k: int) -> np.ndarray:
        """Node coordinates lower + j·h along axis k, in float32 as the kernel computes them."""
        j = np.arange(self.shape[k], dtype=f32)
        return (self.lower[k] + j * self.spacing[k]).astype(f32)

    # --- dynamics, as float32 numbers -------------------------------------------------------------
    def dubins_constants(self) -> tuple[float, float]:
        """(v, v/L) in float32, as the kernel's `params[0]` and `params[0] / params[1]`."""
        v, wheelbase = self.dynamics_params[:2]
        return float(v), float(f32(v) / f32(wheelbase))

    def linear_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        n, m = self.ndim, self.input_dim
        p = self.dynamics_params
        return p[: n * n].reshape(n, n), p[n * n : n * n + n * m].reshape(n, m)

    def input_chunks(self, chunk: int) -> np.ndarray:
        """Inputs in equal blocks (C, chunk, m); the last block is padded with copies of the last
        input, which cannot change a minimum (equal shapes: one compiled graph)."""
        chunk = max(1, min(int(chunk), self.input_count))
        count = -(-self.input_count // chunk)
        pad = count * chunk - self.input_count
        inputs = self.inputs
        if pad:
            inputs = np.concatenate([inputs, np.repeat(inputs[-1:], pad, axis=0)])
        return np.ascontiguousarray(inputs.reshape(count, chunk, self.input_dim))


# --- memory -------------------------------------------------------------------------------------
GiB = float(1 << 30)


def gib(nbytes: float) -> str:
    return f"{nbytes / GiB:.1f} GiB"


def host_available_bytes() -> int:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))


def choose_chunk(problem: PeerProblem, resident: float, per_pair: float, free: float, fraction: float = 0.6) -> int:
    """The most inputs per block such that resident + per_pair · nodes · block fits in
    `fraction` of the free memory; 0 when even one input does not fit."""
    budget = fraction * free - resident
    per_input = per_pair * problem.nodes
    if budget < per_input:
        return 0
    return int(min(problem.input_count, budget // per_input))


def needs_message(need: float, free: float, fraction: float | None = None) -> str:
    """Why a peer is not run: its estimated peak against the free device memory."""
    if fraction is None:
        return f"needs ≈{gib(need)} (estimate), {gib(free)} free"
    return f"needs ≈{gib(need)} (estimate, one input at a time) > {fraction:.0%} of {gib(free)} free"
