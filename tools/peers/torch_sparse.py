"""PyTorch sparse peer, the MDP way: the interpolation matrix W once, then W·V and a min per step.

W has one row per (input, state) pair and one column per grid node; row (k, x) holds the
nonzero multilinear weights of y = f(x, u_k) on its 2^n surrounding nodes, in the kernel's
corner order (zero weights dropped, as the engine skips them). It is built on the device, block
of inputs by block of inputs, as a CSR tensor (int32 indices when they fit); the build time is
reported separately (set-up) from the sweep. Pairs that leave the grid are empty rows, flagged
inadmissible; with static obstacles the obstacle test at y is folded into the same flags once,
with moving obstacles it is redone at every step on the stored next states. Obstacle nodes hold
no value (+inf) and are left out of the blend (docs/semantics.md), so a step is one SpMM of W
with three columns: V with its +inf entries zeroed, the mask of the nodes that hold a value, and
its complement:

    (Σ w·V, Σ w, Σ w left out) = W @ [V', held, ~held](·, t+1);
    z = Σ w·V where no corner was left out, else Σ w·V / Σ w (+inf where Σ w = 0);
    V(·, t) = min over k of z (inadmissible rows = +inf), min_time rules.

Dead ends (no admissible input, off the target) hold 2^30 steps; the returned V(·, 0) is
capped at T, as the engine reports it."""

from __future__ import annotations

import time
import warnings

from .common import PeerProblem, host_available_bytes, needs_message
from .torch_eager import PAIR_BYTES, TorchMinTime, TorchPeer, free_bytes, resident_bytes
from .torch_eager import unavailable as _torch_unavailable

NAME = "torch_sparse"


def unavailable() -> str | None:
    return _torch_unavailable()


def _index_bytes(problem: PeerProblem) -> int:
    rows = problem.nodes * problem.input_count
    return 4 if rows * problem.corners < 2**31 else 8


#: Columns of the per-step product W @ [V', held, ~held].
COLUMNS = 3


def matrix_bytes(problem: PeerProblem) -> int:
    """W at most (every corner weight nonzero), its row flags and the per-step W·V (COLUMNS
    columns, and z)."""
    rows = problem.nodes * problem.input_count
    nnz = rows * problem.corners
    ib = _index_bytes(problem)
    return nnz * (4 + ib) + rows * (ib + 1 + 4 * (COLUMNS + 1))


def memory_need(problem: PeerProblem) -> int:
    """Peak while building: the blocks' pieces and their concatenation (twice W), plus one block's
    dense corner tables."""
    return 2 * matrix_bytes(problem) + resident_bytes(problem)


def memory_check(problem: PeerProblem, device: str) -> str | None:
    free = free_bytes(device)
    need = memory_need(problem)
    if need > 0.9 * free:
        return needs_message(need, free)
    return None


class SparseMinTime:
    def __init__(self, problem: PeerProblem, device: str, block: int | None = None):
        import torch

        self.torch = torch
        self.problem = p = problem
        free = free_bytes(device) if torch.device(device).type == "cuda" else host_available_bytes()
        # Build block: the dense (pairs × 2^n) index/weight tables of one block stay under ~1/8 of free.
        per_input = p.nodes * p.corners * (8 + 4 + 1) + p.nodes * PAIR_BYTES
        if block is None:
            block = max(1, min(p.input_count, int(free // 8 // per_input)))
        self.geometry = g = TorchMinTime(problem, device, chunk=block)
        self.device = g.device
        ib = torch.int32 if _index_bytes(p) == 4 else torch.int64
        crows, cols, vals, flags, self.next_states = [], [], [], [], []
        offset = 0
        static = g.static_obstacles
        for blk in g.input_blocks:
            full = g.full_shape(blk)
            y = g.next_state(blk)
            corners, out = g.corners(y)
            bad = out
            if static:
                blocked = g.inside(p.obstacles, y, g.obstacle_centers[0], g.obstacle_boxes[0])
                if blocked is not None:
                    bad = blocked if bad is None else bad | blocked
            else:
                self.next_states.append(y)
            ok = torch.ones(full, dtype=torch.bool, device=self.device) if bad is None else ~bad.expand(full)
            ok = ok.reshape(-1)
            idx_list, w_list = [], []
            for idx, w in corners:
                idx_list.append(idx.expand(full).reshape(-1).to(ib))
                w_list.append(w.expand(full).reshape(-1))
            index = torch.stack(idx_list, dim=1)
            weight = torch.stack(w_list, dim=1)
            del idx_list, w_list
            keep = (weight > 0) & ok[:, None]
            counts = keep.sum(dim=1)
            crows.append(torch.cumsum(counts, 0).to(ib) + offset)
            offset += int(counts.sum())
            cols.append(index[keep])
            vals.append(weight[keep])
            flags.append(ok)
            del index, weight, keep, counts
        crow = torch.cat([torch.zeros(1, dtype=ib, device=self.device)] + crows)
        col = torch.cat(cols)
        val = torch.cat(vals)
        del crows, cols, vals
        self.rows = int(crow.numel() - 1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.W = torch.sparse_csr_tensor(crow, col, val, size=(self.rows, p.nodes), check_invariants=False)
        self.admissible = torch.cat(flags)
        self.nnz = int(val.numel())
        self.block_shape = (len(g.input_blocks), *g.full_shape(g.input_blocks[0]))

    def step(self, value_next, t: int, node_obstacle, node_target):
        torch, g, p = self.torch, self.geometry, self.problem
        blend = self.W @ g.value_table(value_next)
        z = g.renormalised(blend).view(self.block_shape)
        ok = self.admissible.view(self.block_shape)
        if not g.static_obstacles:
            blocked = [g.inside(p.obstacles, y, g.obstacle_centers[t + 1], g.obstacle_boxes[t + 1])
                       for y in self.next_states]
            if blocked[0] is not None:
                ok = ok & ~torch.stack([b.expand(self.block_shape[1:]) for b in blocked])
        z = torch.where(ok, z, float("inf"))
        best = z.amin(dim=-1).amin(dim=0)
        value = torch.where(torch.isinf(best), g.dead_end, best)
        value = torch.where(node_target, g.times[t], value)
        return torch.where(node_obstacle, float("inf"), value)

    def sweep(self):
        """V(·, 0), as reported (capped at T)."""
        g, p = self.geometry, self.problem
        value = g.terminal()
        for t in range(p.horizon - 1, -1, -1):
            node_obstacle = g.node_obstacle if g.static_obstacles else \
                g.node_mask(p.obstacles, g.obstacle_centers[t], g.obstacle_boxes[t])
            node_target = g.node_target if g.static_target else \
                g.node_mask(p.target, g.target_centers[t], g.target_boxes[t])
            value = self.step(value, t, node_obstacle, node_target)
        return g.reported(value)


class Peer(TorchPeer):
    def __init__(self, problem: PeerProblem, device: str, chunk: int | None = None):
        super().__init__(device)
        message = memory_check(problem, device)
        if message:
            raise MemoryError(f"out of memory: {message}")
        started = time.perf_counter()
        with self.torch.no_grad():
            self.solver = SparseMinTime(problem, device, block=chunk)
        self.synchronize()
        self.setup_s = time.perf_counter() - started
        s = self.solver
        blocks = len(s.geometry.input_blocks)
        self.notes = (f"W: {s.rows:,} rows, {s.nnz:,} nonzeros, built in {self.setup_s:.2f} s "
                      f"({blocks} input block{'s' if blocks > 1 else ''} of {s.geometry.chunk})")

    def sweep(self):
        with self.torch.no_grad():
            return self.solver.sweep()
