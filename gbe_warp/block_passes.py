"""The block passes of one solve (kernels/passes.py) on its device: each block's corner table, the
pass arrays between blocks, and the launches of one step — what `Sweep` runs for a plan whose
interpolation is `Interpolation.PASSES`.

A step is a tree of launches: for each value of the first block's input a pass over V, for each
value of the second's a pass over that, and so on; the last block's pass minimises over its own
values for each combination of the others' (6-D double integrator, 3 values an input: 3 + 9 + 9
launches a step over the whole grid, against one launch of the corner blend that reads 12× more).
Where its arrays fit (`plan.pass_levels`), each level is one launch over all the combinations so
far instead — a pass array of Π values × nodes a level — and the minimising pass one launch that
reads them all: one launch a level, not one a value (the point mass: 3 launches a step, not 55;
the same kernels, the same sums, bit for bit). A packed level (`plan.pass_packed`, by levels or in
the tree) is the last before the minimising pass run in one launch over its values, a node's pairs
side by side in one entry, which the minimising pass reads whole: the 6-D's tree 3 + 3 + 3
launches a step, not 3 + 9 + 9, each corner's table entry and load shared by 3 inputs (the same
sums bit for bit; BENCHMARKS.md run 15: its step 1.54× faster)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .kernels.fastdiv import divisor, divisor_magic
from .kernels.plan import StepPlan
from .plan import cartesian_points
from .problem import Problem


@dataclass(frozen=True)
class PassBlock:
    """One block as its launches see it: its axes (padded to 3) with their strides and point counts
    in the grid (the kernels index these, not the grid's vectors: kernels/passes.py), their count,
    the values of its input (1 when none drives it) and that input's stride in the flat input index,
    and the nodes of its own axes."""

    axes: tuple[int, int, int]
    strides: tuple[int, int, int]
    points: tuple[int, int, int]
    size: int
    values: int
    input_stride: int
    block_nodes: int

    @property
    def entries(self) -> int:
        """Its table's entries: one a (value, node of its axes), 2^size weights and offsets each."""
        return self.values * self.block_nodes

    @property
    def table_bytes(self) -> int:
        return self.entries * (1 << self.size) * 8


def pass_blocks(problem: Problem, plan: StepPlan) -> list[PassBlock]:
    """The plan's blocks, in pass order."""
    values = cartesian_points(problem.inputs)
    input_strides = [int(np.prod(values[c + 1:], dtype=np.int64)) for c in range(len(values))]
    grid = problem.grid
    blocks = []
    for axes, c in zip(plan.pass_blocks, plan.pass_inputs):
        pad = 3 - len(axes)
        points = [grid.points[a] for a in axes]
        blocks.append(PassBlock(tuple(axes) + (0,) * pad, tuple(grid.strides[a] for a in axes) + (1,) * pad,
                                tuple(points) + (1,) * pad, len(axes), values[c] if c >= 0 else 1,
                                input_strides[c] if c >= 0 else 0, int(np.prod(points))))
    return blocks


def combo_bases(blocks: list[PassBlock]) -> list[int]:
    """The flat input index each combination of the earlier blocks' values starts at, in the order
    the tree's minimising launches run and a level's pass array holds them (the first block slowest)."""
    bases = [0]
    for b in blocks[:-1]:
        bases = [k + r * b.input_stride for k in bases for r in range(b.values)]
    return bases


def slices(blocks: list[PassBlock], plan: StepPlan) -> list[int]:
    """Each pass array's slices of nodes (a packed level's pairs counted as slices): one (the tree;
    a packed level: its values), or the combinations up to its level."""
    if not plan.pass_levels:
        return [1] * (len(blocks) - 2) + [blocks[-2].values if plan.pass_packed else 1]
    return [int(np.prod([b.values for b in blocks[:level + 1]], dtype=np.int64)) for level in range(len(blocks) - 1)]


def passes_bytes(problem: Problem, plan: StepPlan, nodes: int | None = None) -> int:
    """Device bytes of the block passes on `nodes` nodes (default: the grid; a slab's window): a
    (Σ w·v, Σ w) pair a node per slice of each block's pass array (a packed level's side by side),
    the corner tables and the combinations' first inputs."""
    if not plan.pass_blocks:
        return 0
    blocks = pass_blocks(problem, plan)
    nodes = problem.grid.size if nodes is None else int(nodes)
    counts = slices(blocks, plan)
    pairs = 8 * nodes * sum(counts)
    return pairs + sum(b.table_bytes for b in blocks) + 4 * len(combo_bases(blocks))


class BlockPasses:
    """The compiled passes of `plan` for `problem` on `device`, with the objective's `stage` and
    `empty` maps; `kernels` for loading, `fill_tables(t, ...)` before the first step (every step for
    an f that reads t), `step(...)` for one step."""

    def __init__(self, problem: Problem, device: str, plan: StepPlan, stage, empty):
        from .kernels.passes import (build_block_minimise_kernel, build_block_pack_kernel, build_block_pass_kernel,
                                     build_block_table_kernel, corner_types)

        n, m = problem.state_dim, problem.input_dim
        self.problem, self.device, self.levels = problem, device, plan.pass_levels
        self.blocks = pass_blocks(problem, plan)
        last = self.blocks[-1]
        self.table_kernels = [build_block_table_kernel(n, m, problem.dynamics.func, b.size) for b in self.blocks]
        self.corner_types = [corner_types(b.size) for b in self.blocks]
        #: A packed level's values (0: none): the last before the minimising pass.
        self.packed = self.blocks[-2].values if plan.pass_packed else 0
        self.pass_kernels = [build_block_pack_kernel(n, b.size, level == 0, b.values)
                             if self.packed and level == len(self.blocks) - 2 else
                             build_block_pass_kernel(n, b.size, level == 0) for level, b in enumerate(self.blocks[:-1])]
        minimise = build_block_minimise_kernel(n, m, last.size, problem.dynamics.func, stage, empty, plan.kernel_key,
                                               self.packed)
        self.split = (plan.input_blocks, plan.block_size) if plan.split else None
        self.minimise_kernels = minimise if plan.split else (minimise,)
        self.kernels = (*self.pass_kernels, *self.minimise_kernels, *dict.fromkeys(self.table_kernels))
        self.slices = slices(self.blocks, plan)
        #: Each combination of the earlier blocks' values: the tree's minimising launches, one each.
        self.bases = combo_bases(self.blocks)
        #: The kernels' view of each block, its values' divisor, and 1's (a tree's launch: one value).
        self.shapes = [_shape(b) for b in self.blocks]
        self.value_divisors = [divisor(b.values) for b in self.blocks]
        self.one = divisor(1)
        self.node_divisor = None
        self.weights: list = []
        self.offsets: list = []
        self.combo_base = None
        self.passes: list = []
        self.nodes = 0

    def allocate(self, nodes: int) -> None:
        """The corner tables and the pass arrays over the device's `nodes` (a device's refusal
        propagates as RuntimeError)."""
        self.nodes = nodes
        self.node_divisor = divisor(nodes)
        self.weights = [wp.empty(b.entries, dtype=w, device=self.device) for b, (w, _) in zip(self.blocks, self.corner_types)]
        self.offsets = [wp.empty(b.entries, dtype=o, device=self.device) for b, (_, o) in zip(self.blocks, self.corner_types)]
        self.combo_base = wp.array(self.bases, dtype=wp.int32, device=self.device)
        self.passes = [self._pass_array(level, count, nodes) for level, count in enumerate(self.slices)]

    def _pass_array(self, level: int, count: int, nodes: int):
        """Level `level`'s pass array: `count` slices of pairs, a packed level's side by side (an
        entry a node and combination before it) — allocated in its own layout only."""
        if self.packed and level == len(self.slices) - 1:
            from .kernels.passes import packed_type

            return wp.empty(count // self.packed * nodes, dtype=packed_type(self.packed), device=self.device)
        return wp.empty(count * nodes, dtype=wp.vec2, device=self.device)

    def fill_tables(self, t: int, inputs, scene) -> None:
        for level, b in enumerate(self.blocks):
            wp.launch(self.table_kernels[level], dim=b.entries,
                      inputs=[self.shapes[level], b.input_stride, inputs, t, scene, self.weights[level],
                              self.offsets[level]], device=self.device)

    def corners(self, level: int) -> tuple:
        """Block `level`'s corner table as its kernels take it: weights, offsets."""
        return self.weights[level], self.offsets[level]

    def step(self, t: int, value_next, value_out, policy_out, inputs, scene, tables, launch_all, launch_owned,
             partial=None) -> None:
        """V(·, t) and the policy from V(·, t + 1); `launch_all(kernel, arguments, times=1)` runs a
        kernel over every node the device holds (`times` over: a level's combinations),
        `launch_owned` over those whose V it computes (the caller adds the first thread as the last
        argument); `partial`: a split plan's (value, index) pairs, one a (block, node)."""
        common = (inputs, t, scene, tables)
        if self.levels:
            self._by_levels(value_next, value_out, policy_out, common, launch_all, launch_owned, partial)
        else:
            self._by_tree(value_next, value_out, policy_out, common, launch_all, launch_owned)

    def _by_levels(self, value_next, value_out, policy_out, common, launch_all, launch_owned, partial) -> None:
        """A launch a level over every combination so far; the minimising pass in one launch, or
        split over blocks of combinations and combined."""
        inputs, t, scene, tables = common
        source, combos = value_next, 1
        for level, b in enumerate(self.blocks[:-1]):
            if self.packed and level == len(self.blocks) - 2:  # a launch a slice, its values side by side
                launch_all(self.pass_kernels[level], [source, self.passes[level], scene.grid, self.shapes[level],
                                                      *self.corners(level), b.block_nodes, self.node_divisor], combos)
                combos *= b.values
            else:
                combos *= b.values
                launch_all(self.pass_kernels[level], [source, self.passes[level], scene.grid, self.shapes[level],
                                                      *self.corners(level), 0, b.block_nodes,
                                                      self.value_divisors[level], self.node_divisor], combos)
            source = self.passes[level]
        last = self.blocks[-1]
        cells = (self.shapes[-1], *self.corners(-1), 0, last.block_nodes, last.values, last.input_stride,
                 self.combo_base)
        if self.split is None:
            launch_owned(self.minimise_kernels[0], [source, value_out, policy_out, *common, *cells, 0, combos, 0,
                                                    self.nodes, 1, 1])
            return
        blocks, per_block = self.split
        launch_all(self.minimise_kernels[0], [source, partial, *common, *cells, per_block, self.node_divisor], blocks)
        launch_owned(self.minimise_kernels[1], [partial, value_out, policy_out, blocks, *common[1:], self.nodes])

    def _by_tree(self, value_next, value_out, policy_out, common, launch_all, launch_owned) -> None:
        """A launch a value, depth first. On a slab's window (docs/distributed.md) only the pass
        of the block holding axis 0 reads other layers: it runs on the owned nodes, whose corners
        the window holds; every other pass runs on the whole window, so that the layers beyond
        the owned ones have the values that pass reads."""
        scene = common[2]
        opened = [0]
        last = self.blocks[-1]

        def descend(level: int, source) -> None:
            b = self.blocks[level]
            shape = self.shapes[level]
            launch = launch_owned if 0 in b.axes[:b.size] else launch_all
            if self.packed and level == len(self.blocks) - 2:  # its values in one launch, minimised in one
                launch(self.pass_kernels[level], [source, self.passes[level], scene.grid, shape, *self.corners(level),
                                                  b.block_nodes, self.node_divisor])
                k = opened[0]
                opened[0] += 1
                launch_owned(self.minimise_kernels[0], [self.passes[level], value_out, policy_out, *common,
                                                        self.shapes[-1], *self.corners(-1), 0, last.block_nodes,
                                                        last.values, last.input_stride, self.combo_base, k * b.values,
                                                        b.values, 0, self.nodes, int(k == 0),
                                                        int((k + 1) * b.values == len(self.bases))])
                return
            if level == len(self.blocks) - 1:
                k = opened[0]
                opened[0] += 1
                launch_owned(self.minimise_kernels[0], [source, value_out, policy_out, *common, shape, *self.corners(level),
                                                        0, b.block_nodes, b.values, b.input_stride, self.combo_base, k, 1,
                                                        0, self.nodes, int(k == 0),
                                                        int(k == len(self.bases) - 1)])
                return
            for r in range(b.values):
                launch(self.pass_kernels[level], [source, self.passes[level], scene.grid, shape, *self.corners(level),
                                                  r * b.block_nodes, b.block_nodes, self.one, self.node_divisor])
                descend(level + 1, self.passes[level])

        descend(0, value_next)


def _shape(block: PassBlock):
    """A block's axes, strides and point counts as its kernels take them (kernels/passes.py
    `BlockShape`, with fastdiv.py's multipliers and shifts)."""
    from .kernels.passes import BlockShape

    shape = BlockShape()
    shape.axes = wp.vec3i(*block.axes)
    shape.strides = wp.vec3i(*block.strides)
    shape.points = wp.vec3i(*block.points)
    strides = [divisor_magic(d) for d in block.strides]
    points = [divisor_magic(d) for d in block.points]
    shape.stride_magic = wp.vec3ui(*[m for m, _ in strides])
    shape.stride_shift = wp.vec3i(*[k for _, k in strides])
    shape.point_magic = wp.vec3ui(*[m for m, _ in points])
    shape.point_shift = wp.vec3i(*[k for _, k in points])
    return shape
