"""`StepPlan`: the strategies of one solve's step kernel — plain data, the kernel factories' key.

Chosen once per solve from the Problem and the device (gbe_warp/plan.py), frozen, stored on
the Solution; the rollout's plan is derived from it (`for_rollout`). What each strategy does
and why each is exact: docs/kernels.md."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import Enum


class ObstacleTest(Enum):
    """How Γ(x, t)'s obstacle test at the next states y = f(x, u, t) is made."""

    NONE = "none"    # no obstacles
    HOIST = "hoist"  # every obstacle tests input-free axes only: one test per node
    MASK = "mask"    # static obstacles, time-invariant f: one bit per (node, input), once per solve
    CULL = "cull"    # per node, the few shapes near the box of all next states; test only those
    EACH = "each"    # every shape at every next state


class Interpolation(Enum):
    """How V(y, t + 1) is read for the node's inputs."""

    BLEND = "blend"    # the 2^n-corner multilinear blend per input
    LAYERS = "layers"  # blend the other axes once per layer of the last moving axis, keep two layers
    RUNS = "runs"      # one moving axis: two evaluations per run of inputs sharing its cell
    STENCIL = "stencil"  # every axis driven by its own input axis: one pass per axis over the node's window
    PASSES = "passes"  # block-separable f: V interpolated one block of axes at a time, over the whole grid


class Game(Enum):
    """How the disturbance set D enters the minimand (kernels/games.py)."""

    NONE = "none"          # no disturbance
    WORST = "worst"        # min over u of max over d: a game against an adversary
    EXPECTED = "expected"  # min over u of the mean over d, weighted by its probabilities


class PolicyType(Enum):
    """Compact input indices; the type's maximum means 'no admissible input'."""

    UINT8 = "uint8"
    UINT16 = "uint16"

    @property
    def no_input(self) -> int:
        return 255 if self is PolicyType.UINT8 else 65535

    @staticmethod
    def for_inputs(count: int) -> "PolicyType":
        return PolicyType.UINT8 if count < 255 else PolicyType.UINT16


@dataclass(frozen=True)
class StepPlan:
    """One solve's step: obstacle test, interpolation, the input-free axes located once per node,
    the separable axes read from per-step tables, the input blocks, the policy type, graphs."""

    obstacles: ObstacleTest
    interpolation: Interpolation
    free_axes: tuple[int, ...] = ()
    table_axes: tuple[int, ...] = ()
    #: Inputs split into `input_blocks` blocks of `block_size`, one thread per (block, node); the
    #: block passes by levels split their minimising pass's combinations of the earlier blocks' values.
    input_blocks: int = 1
    block_size: int = 0
    policy: PolicyType = PolicyType.UINT8
    #: Capture the T launches in CUDA graphs (CUDA devices only; no effect on the kernels).
    graph: bool = True
    #: The disturbance game, the width q of D, and whether f reads d (else d enters φ only).
    game: Game = Game.NONE
    disturbance_dim: int = 0
    disturbed_dynamics: bool = False
    #: The objective reads the signed distances to the target and the avoid set (level sets).
    distances: bool = False
    #: Some region holds a mesh: the region tests link the mesh queries.
    meshes: bool = False
    #: The stencil's values per input axis (kernels/stencil.py: its loops unroll on them); () otherwise.
    input_points: tuple[int, ...] = ()
    #: The step runs on one slab of the grid (a distributed solve, gbe_warp/distributed.py): V is
    #: read through the slab's window of axis-0 layers. Never split, never in CUDA graphs.
    slab: bool = False
    #: The block passes' blocks of state axes in the order they are applied (the last one in the
    #: minimising pass) and the input axis driving each (-1: none); () otherwise (kernels/passes.py).
    pass_blocks: tuple[tuple[int, ...], ...] = ()
    pass_inputs: tuple[int, ...] = ()
    #: The block passes run a level in one launch over every combination of the values so far
    #: (pass arrays of Π values × nodes), not a tree of launches a value (gbe_warp/block_passes.py;
    #: the same kernels).
    pass_levels: bool = False
    #: The tree's last level before the minimising pass runs in one launch over its values, packed
    #: side by side in each node's entry, and the minimising pass reads them all in one launch
    #: (kernels/passes.py `gbe_block_pack`): a launch a combination of the other levels' values.
    pass_packed: bool = False
    #: The hoisted test's two answers a node — inside an obstacle at t, and its next state (the
    #: input-free axes every input shares) inside one at t + 1 — read from a byte a node built once
    #: per solve (static obstacles, f ignoring t: kernels/tables.py `gbe_node_flags`), not tested
    #: each step.
    node_flags: bool = False

    @property
    def split(self) -> bool:
        return self.input_blocks > 1

    @property
    def kernel_key(self) -> "StepPlan":
        """The plan with its launch-only numbers normalised: what the compiled kernels depend on."""
        return dataclasses.replace(self, input_blocks=2 if self.split else 1, block_size=0, graph=False,
                                   pass_levels=self.split and self.pass_levels)  # a split's passes: by levels

    def for_rollout(self) -> "StepPlan":
        """The rollout re-optimises at off-grid states, one thread per start: no per-node tables,
        mask, runs or stencil (a mask becomes the per-node cull, runs and the stencil the layer
        cache, the block passes the corner blend), one block (a slab's rollout reads V through the
        slab's window, as its step does)."""
        obstacles = ObstacleTest.CULL if self.obstacles is ObstacleTest.MASK else self.obstacles
        interpolation = {Interpolation.RUNS: Interpolation.LAYERS, Interpolation.STENCIL: Interpolation.LAYERS,
                         Interpolation.PASSES: Interpolation.BLEND}.get(self.interpolation, self.interpolation)
        return dataclasses.replace(self, obstacles=obstacles, interpolation=interpolation, table_axes=(),
                                   input_blocks=1, block_size=0, graph=False, input_points=(), pass_blocks=(),
                                   pass_inputs=(), pass_levels=False, pass_packed=False, node_flags=False)

    def for_slab(self) -> "StepPlan":
        """The plan of one rank's slab in a distributed solve: the same pieces, reading V through
        the slab's window, one block, no graphs (halos are exchanged between the steps)."""
        return dataclasses.replace(self, input_blocks=1, block_size=0, graph=False, slab=True, pass_levels=False)

    def describe(self) -> str:
        """What a person reads in a summary: 'obstacles hoisted, axis tables, input runs'."""
        words = {ObstacleTest.NONE: "no obstacles", ObstacleTest.HOIST: "obstacles hoisted",
                 ObstacleTest.MASK: "feasibility mask", ObstacleTest.CULL: "obstacle cull",
                 ObstacleTest.EACH: "obstacles tested at every input"}
        parts = [words[self.obstacles] + (" once per solve" if self.node_flags else "")]
        if self.free_axes:
            parts.append("input-free axes " + ",".join(map(str, self.free_axes)))
        if self.table_axes:
            parts.append("axis tables")
        parts.append({Interpolation.BLEND: "corner blend", Interpolation.LAYERS: "layer cache",
                      Interpolation.RUNS: "input runs", Interpolation.STENCIL: "axis stencil",
                      Interpolation.PASSES: f"block passes over {len(self.pass_blocks)} blocks"
                                            + (", a launch a level" if self.pass_levels else "")
                                            + (", the last level packed" if self.pass_packed else "")}[self.interpolation])
        if self.game is not Game.NONE:
            parts.append(f"{self.game.value}-case game over {self.disturbance_dim}-D disturbances"
                         if self.game is Game.WORST else f"expectation over {self.disturbance_dim}-D disturbances")
        if self.distances:
            parts.append("signed distances")
        if self.meshes:
            parts.append("mesh queries")
        if self.split:
            parts.append(f"{'minimising pass' if self.interpolation is Interpolation.PASSES else 'inputs'} split in "
                         f"{self.input_blocks}")
        if self.slab:
            parts.append("one slab of the grid")
        parts.append(f"{self.policy.value} policy")
        return ", ".join(parts)

    def as_dict(self) -> dict:
        return {"obstacles": self.obstacles.value, "interpolation": self.interpolation.value,
                "free_axes": list(self.free_axes), "table_axes": list(self.table_axes),
                "input_blocks": self.input_blocks, "block_size": self.block_size, "policy": self.policy.value,
                "graph": self.graph, "game": self.game.value, "disturbance_dim": self.disturbance_dim,
                "disturbed_dynamics": self.disturbed_dynamics, "distances": self.distances,
                "meshes": self.meshes, **({"input_points": list(self.input_points)} if self.input_points else {}),
                **({"slab": True} if self.slab else {}), **({"node_flags": True} if self.node_flags else {}),
                **({"pass_blocks": [list(b) for b in self.pass_blocks], "pass_inputs": list(self.pass_inputs),
                    "pass_levels": self.pass_levels, "pass_packed": self.pass_packed} if self.pass_blocks else {})}
