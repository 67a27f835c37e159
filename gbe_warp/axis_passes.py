"""Host side of the one-axis-at-a-time step (kernels/passes.py): which problems it serves, the
moves of each axis, the scratch it needs and the launches of one step."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import warp as wp

from .problem import Problem


@dataclass(frozen=True)
class AxisMoves:
    """The inputs as a product of per-axis moves: input `input_of[ravel(s_0, …, s_{n-1})]` moves
    axis a by its move s_a; `moves[a][s]` is one input with that move (the axis tables hold the
    same entry for all of them)."""

    sizes: tuple[int, ...]
    moves: tuple[np.ndarray, ...]
    input_of: np.ndarray

    @property
    def groups(self) -> int:
        """Move combinations of axes 1..n-1: the last level holds one grid of values for each."""
        return math.prod(self.sizes[1:])

    def level_sizes(self, nodes: int) -> list[int]:
        """Entries of the levels after the passes over axes n-1, n-2, …, 1."""
        n = len(self.sizes)
        return [math.prod(self.sizes[a:]) * nodes for a in range(n - 1, 0, -1)]

    def scratch_bytes(self, nodes: int, blocks: int) -> int:
        return 4 * sum(self.level_sizes(nodes)) + 8 * nodes * blocks


def axis_moves(problem: Problem) -> AxisMoves | None:
    """The product structure, when every axis is separable, moves with the input and reads one
    input component of its own, f ignores t, and the inputs are exactly the product of the
    components' values (in any order); None otherwise."""
    dynamics, n = problem.dynamics, problem.state_dim
    drive = dynamics.axis_inputs
    if (n < 2 or len(drive) != n or min(drive) < 0 or len(set(drive)) != n or dynamics.input_free_axes
            or set(dynamics.separable_axes) != set(range(n)) or not dynamics.time_invariant):
        return None
    inputs = problem.inputs
    columns = [np.unique(inputs[:, c], return_inverse=True) for c in drive]
    sizes = tuple(len(values) for values, _ in columns)
    if math.prod(sizes) != problem.input_count:
        return None
    flat = np.ravel_multi_index([np.asarray(index).ravel() for _, index in columns], sizes)
    if len(np.unique(flat)) != problem.input_count:
        return None
    input_of = np.empty(problem.input_count, dtype=np.int32)
    input_of[flat] = np.arange(problem.input_count, dtype=np.int32)
    moves = tuple(np.array([np.argmax(np.asarray(index).ravel() == s) for s in range(size)], dtype=np.int32)
                  for (_, index), size in zip(columns, sizes))
    return AxisMoves(sizes, moves, input_of)


class AxisPassStep:
    """The kernels, scratch and launches of one step: passes over axes n-1 … 1, the minimum
    over (group block, node), the combine."""

    def __init__(self, problem: Problem, moves: AxisMoves, device, flags: dict, stage, empty, policy_dtype,
                 blocks: int, block: int):
        from .kernels.passes import build_axis_pass_kernel, build_pass_step_kernel
        from .kernels.sweep import build_combine_kernel

        n, m = problem.state_dim, problem.input_dim
        self.problem, self.moves, self.device, self.blocks, self.block = problem, moves, device, blocks, block
        self.pass_kernel = build_axis_pass_kernel(n)
        self.step_kernel = build_pass_step_kernel(n, m, stage, flags["cull_obstacles"], flags["feasible_mask"])
        self.combine_kernel = build_combine_kernel(n, empty, policy_dtype, flags["feasible_mask"])
        nodes = problem.grid.size
        self.levels = [wp.empty(size, dtype=wp.float32, device=device) for size in moves.level_sizes(nodes)]
        self.move_arrays = [wp.array(a, dtype=wp.int32, device=device) for a in moves.moves]
        self.input_of = wp.array(moves.input_of, dtype=wp.int32, device=device)
        self.partial = wp.empty(nodes * blocks, dtype=wp.vec2, device=device)

    @property
    def kernels(self) -> tuple:
        return self.pass_kernel, self.step_kernel, self.combine_kernel

    def launch(self, value_next, value_out, policy_out, t: int, inputs, scene, tables) -> None:
        n, nodes, count = self.problem.state_dim, self.problem.grid.size, self.problem.input_count
        src, groups = value_next, 1
        for level, axis in zip(self.levels, range(n - 1, 0, -1)):
            wp.launch(self.pass_kernel, dim=level.shape[0],
                      inputs=[axis, groups, self.move_arrays[axis], count, src, level, scene.grid, tables],
                      device=self.device)
            src, groups = level, groups * self.moves.sizes[axis]
        wp.launch(self.step_kernel, dim=nodes * self.blocks,
                  inputs=[src, self.partial, inputs, self.input_of, self.moves.sizes[0], groups, self.block, t,
                          scene, tables], device=self.device)
        wp.launch(self.combine_kernel, dim=nodes,
                  inputs=[self.partial, value_out, policy_out, self.blocks, t, scene, tables], device=self.device)
