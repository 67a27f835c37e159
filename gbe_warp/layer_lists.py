"""Lists of the obstacle rows that can matter in each axis-0 layer of the grid at each step, for a
cull of spheres (kernels/obstacle_tests.py's `prepare`, kernels/step.py's `blocked`).

A node of a moving-sphere scene tests every sphere twice a step — is the node inside one at t,
which ones meet the box of its next states at t + 1 — though a sphere far from the node's layer
along axis 0 can do neither. The host lists, per step t and layer j, the spheres whose axis-0
share alone stays below the radius there (in float64, with a margin far above float32's
rounding), in row order; the kernels then scan only those rows. A row left out would fail the
kernel's own test at its first axis (a sphere's test stops at the first share that reaches the
bound), so the answers — the node's test and the candidate list, order and overflow included —
are those of the full scan bit for bit (tests/test_layer_lists.py).

Where the stencil's cull holds per-axis ranges of the next states (3 or more axes), a step also
narrows each layer's list to each (axis-0, axis-1) row of the layer on the device
(kernels/tables.py's `gbe_row_lists`): the moving point mass lists about 8 spheres a layer and 1.6
a row, and the kernels scan the row's.

Every step's lists are built once, before the sweep, and copied to the device with it (so they
serve a GPU's captured graphs too), where they fit `WHOLE_SWEEP_BYTES`; static spheres need one
block for every step; otherwise, on the CPU only, one block is refilled before each step (the
device array is host memory there: written in place, no copy)."""

from __future__ import annotations

import numpy as np
import warp as wp

from .kernels.plan import ObstacleTest, StepPlan
from .problem import Problem

#: The margin of a kept sphere: relative to its radius, and to the coordinates' magnitude (float32
#: rounds c + t·v and the box's ends to about 1e-7 of it).
RELATIVE_MARGIN = 1e-3
ABSOLUTE_MARGIN = 1e-5


#: The most bytes every step's lists may take together; beyond, the CPU refills one block a step
#: and a GPU scans every sphere.
WHOLE_SWEEP_BYTES = 64 << 20


def layer_lists_apply(problem: Problem, plan: StepPlan, device: str, window) -> bool:
    """Where the lists pay and are exact as built here: a cull of two or more obstacles, all
    spheres, with axis 0 tabulated (its next states' range per layer is read off the axis
    tables) and f time-invariant; not a slab's window; on a GPU, only where every step's lists
    fit `WHOLE_SWEEP_BYTES` (or one block serves every step)."""
    return lists_fit(problem, plan, wp.get_device(device).is_cuda, window)


def lists_fit(problem: Problem, plan: StepPlan, cuda: bool, window) -> bool:
    """`layer_lists_apply` for a device that is (`cuda`) or is not a GPU."""
    obstacles = problem.obstacles
    if not (plan.obstacles is ObstacleTest.CULL and window is None and 0 in plan.table_axes
            and problem.dynamics.time_invariant and len(obstacles.spheres) >= 2
            and len(obstacles.spheres) == len(obstacles.shapes)):
        return False
    return not cuda or _steps_held(problem) > 0


def row_lists_apply(problem: Problem, plan: StepPlan) -> bool:
    """Where the layer lists apply, whether they are narrowed to rows: the stencil's cull (its
    per-axis ranges of the next states give a row's box) on 3 or more axes."""
    return bool(plan.input_points) and problem.state_dim >= 3 and 1 in plan.table_axes


def _row_bytes(problem: Problem) -> int:
    """The row lists' one block: 2 P0 P1 rows of (count, rows...) int32."""
    return 2 * problem.grid.points[0] * problem.grid.points[1] * (1 + len(problem.obstacles.spheres)) * 4


def _moving(problem: Problem) -> bool:
    """Whether a sphere moves along axis 0 (the only axis the lists look at)."""
    return any(s.velocity[0] != 0 for s in problem.obstacles.spheres)


def _block_bytes(problem: Problem) -> int:
    """One step's lists: 2L rows of (count, rows...) int32."""
    return 2 * problem.grid.points[0] * (1 + len(problem.obstacles.spheres)) * 4


def _steps_held(problem: Problem) -> int:
    """Steps whose lists the array holds: every step's (T) where they fit, one block for static
    spheres (1), else 0 (one block, refilled each step)."""
    if not _moving(problem):
        return 1
    return problem.horizon if max(problem.horizon, 1) * _block_bytes(problem) <= WHOLE_SWEEP_BYTES else 0


def lists_bytes(problem: Problem, plan: StepPlan) -> int:
    """The device bytes of the lists where they may apply (for the solve's memory plan)."""
    if not lists_fit(problem, plan, False, None):
        return 0
    rows = _row_bytes(problem) if row_lists_apply(problem, plan) else 0
    return max(_steps_held(problem), 1) * _block_bytes(problem) + rows


class LayerLists:
    """The `listed` array of the step's AxisTables (`stride` rows a step) and how to fill it; with
    `rows`, room for the row lists (`row_listed`, filled by the sweep's `gbe_row_lists`)."""

    def __init__(self, problem: Problem, tables, device: str, rows: bool = False):
        spheres = problem.obstacles.spheres
        self.layers = problem.grid.points[0]
        # Row order of the packed region table: the spheres in the problem's order (the only kind here).
        self.center = np.array([s.center[0] for s in spheres], dtype=np.float64)
        self.velocity = np.array([s.velocity[0] for s in spheres], dtype=np.float64)
        self.radius = np.array([s.radius for s in spheres], dtype=np.float64)
        self.nodes = problem.grid.axis(0)
        self.tables = tables
        self.count = problem.input_count
        held = _steps_held(problem)
        self.per_step = held == 0  # one block, refilled before each step (CPU only)
        self.steps = max(held, 1)
        self.stride = 2 * self.layers if held > 1 else 0
        self.array = wp.zeros((2 * self.layers * self.steps, 1 + len(spheres)), dtype=wp.int32, device=device)
        # The row lists (`rows`): one block, refilled on the device before each step.
        self.rows = problem.grid.points[0] * problem.grid.points[1] if rows else 0
        self.row_array = wp.zeros((max(1, 2 * self.rows), 1 + len(spheres)), dtype=wp.int32, device=device)
        self.next_low = self.next_high = None

    def read_next_states(self) -> None:
        """The range of axis 0's next coordinate per layer, over every input (the axis table)."""
        points = self.tables.points
        states = self.tables.states.numpy()[: self.count * points].reshape(self.count, points)[:, : self.layers]
        self.next_low = states.min(axis=0).astype(np.float64)
        self.next_high = states.max(axis=0).astype(np.float64)

    def fill_held(self) -> None:
        """Before the sweep: every step's block (or the one block of static spheres), copied to the
        device in one go. Nothing to do when the block is refilled each step."""
        if self.per_step:
            return
        host = np.zeros(self.array.shape, dtype=np.int32)
        for t in range(self.steps):
            self._fill_block(host[2 * self.layers * t:2 * self.layers * (t + 1)], t)
        self.array.assign(host)

    def fill(self, t: int) -> None:
        """Before step t, where one block is refilled each step (on the CPU: in place)."""
        if self.per_step:
            self._fill_block(self.array.numpy(), t)

    def _fill_block(self, block: np.ndarray, t: int) -> None:
        """Step t's rows: layer j's spheres at t (its nodes' test), then at t + 1 (its next states)."""
        for half, (time, low, high) in enumerate(((t, self.nodes, self.nodes),
                                                   (t + 1, self.next_low, self.next_high))):
            c = self.center + time * self.velocity
            nearest = np.clip(c[None, :], low[:, None], high[:, None])
            scale = 1.0 + np.abs(c)[None, :] + np.abs(low)[:, None] + np.abs(high)[:, None]
            keep = np.abs(nearest - c[None, :]) <= self.radius[None, :] * (1 + RELATIVE_MARGIN) + ABSOLUTE_MARGIN * scale
            rows = block[half * self.layers:(half + 1) * self.layers]
            rows[:, 0] = keep.sum(axis=1)
            rows[:, 1:] = np.argsort(~keep, axis=1, kind="stable")  # the kept rows first, ascending
