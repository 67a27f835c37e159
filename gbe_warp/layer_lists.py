"""Per-step lists of the obstacle rows that can matter in each axis-0 layer of the grid, for a
cull of spheres on the CPU (kernels/obstacle_tests.py's `prepare`, kernels/step.py's `blocked`).

A node of a moving-sphere scene tests every sphere twice a step — is the node inside one at t,
which ones meet the box of its next states at t + 1 — though a sphere far from the node's layer
along axis 0 can do neither. Before each step the host lists, per layer j, the spheres whose
axis-0 share alone stays below the radius there (in float64, with a margin far above float32's
rounding), in row order; the kernels then scan only those rows. A row left out would fail the
kernel's own test at its first axis (a sphere's test stops at the first share that reaches the
bound), so the answers — the node's test and the candidate list, order and overflow included —
are those of the full scan bit for bit (tests/test_layer_lists.py). On the CPU backend the
device array is host memory: the lists are written in place, no copy."""

from __future__ import annotations

import numpy as np
import warp as wp

from .kernels.plan import ObstacleTest, StepPlan
from .problem import Problem

#: The margin of a kept sphere: relative to its radius, and to the coordinates' magnitude (float32
#: rounds c + t·v and the box's ends to about 1e-7 of it).
RELATIVE_MARGIN = 1e-3
ABSOLUTE_MARGIN = 1e-5


def layer_lists_apply(problem: Problem, plan: StepPlan, device: str, window) -> bool:
    """Where the lists pay and are exact as built here: a CPU cull of two or more obstacles, all
    spheres, with axis 0 tabulated (its next states' range per layer is read off the axis
    tables) and f time-invariant; not a slab's window."""
    obstacles = problem.obstacles
    return (not wp.get_device(device).is_cuda and plan.obstacles is ObstacleTest.CULL and window is None
            and 0 in plan.table_axes and problem.dynamics.time_invariant and not plan.split
            and len(obstacles.spheres) >= 2 and len(obstacles.spheres) == len(obstacles.shapes))


class LayerLists:
    """The `listed` array of the step's AxisTables and how to fill it for a step."""

    def __init__(self, problem: Problem, tables, device: str):
        spheres = problem.obstacles.spheres
        self.layers = problem.grid.points[0]
        # Row order of the packed region table: the spheres in the problem's order (the only kind here).
        self.center = np.array([s.center[0] for s in spheres], dtype=np.float64)
        self.velocity = np.array([s.velocity[0] for s in spheres], dtype=np.float64)
        self.radius = np.array([s.radius for s in spheres], dtype=np.float64)
        self.nodes = problem.grid.axis(0)
        self.tables = tables
        self.count = problem.input_count
        self.array = wp.zeros((2 * self.layers, 1 + len(spheres)), dtype=wp.int32, device=device)
        self.next_low = self.next_high = None
        self.moving = bool(np.any(self.velocity))
        self.filled = False  # static spheres: the lists of one step serve every step

    def read_next_states(self) -> None:
        """The range of axis 0's next coordinate per layer, over every input (the axis table)."""
        points = self.tables.points
        states = self.tables.states.numpy()[: self.count * points].reshape(self.count, points)[:, : self.layers]
        self.next_low = states.min(axis=0).astype(np.float64)
        self.next_high = states.max(axis=0).astype(np.float64)

    def fill(self, t: int) -> None:
        """Rows for step t: layer j's spheres at t (its nodes' test), then at t + 1 (its next states)."""
        if self.filled and not self.moving:
            return
        self.filled = True
        out = self.array.numpy()
        for half, (time, low, high) in enumerate(((t, self.nodes, self.nodes),
                                                   (t + 1, self.next_low, self.next_high))):
            c = self.center + time * self.velocity
            nearest = np.clip(c[None, :], low[:, None], high[:, None])
            scale = 1.0 + np.abs(c)[None, :] + np.abs(low)[:, None] + np.abs(high)[:, None]
            keep = np.abs(nearest - c[None, :]) <= self.radius[None, :] * (1 + RELATIVE_MARGIN) + ABSOLUTE_MARGIN * scale
            block = out[half * self.layers:(half + 1) * self.layers]
            block[:, 0] = keep.sum(axis=1)
            block[:, 1:] = np.argsort(~keep, axis=1, kind="stable")  # the kept rows first, ascending
