"""PyTorch eager peer: one GBE step vectorised over every (state, input) pair of an input block.

Written as a strong PyTorch user would: float32 on the device; the grid is an n-D tensor and
every per-axis quantity (node coordinate, next state, cell index, weight) is a broadcasting
tensor that is only as large as what it depends on (for the Dubins car the position update and
the circle tests do not depend on the steering input; for the point mass each axis of y depends
on one state axis and the input). Inside the sweep an obstacle node holds no value (+inf) and
a dead end 2^30 steps; the interpolation leaves corners with no value out and renormalises the
others' weights (docs/semantics.md): the 2^n corners' rows of a (nodes, 3) table — V with +inf
zeroed, 1 where a node holds a value, 1 where it holds none — are gathered with `index_select`
(int32 indices) and accumulated with their weights (`addcmul_`) into (Σ w·V, Σ w, Σ w left
out). The minimum over inputs is one reduction. Inputs are processed all at once when memory
allows, else in equal blocks with a running minimum. Only the returned V(·, 0) is capped at T.

`TorchMinTime` holds the geometry and the step; `torch_compile` compiles the same step and
`torch_sparse` reuses the geometry to build its interpolation matrix."""

from __future__ import annotations

import time

import numpy as np

from .common import PeerProblem, choose_chunk, host_available_bytes, needs_message

NAME = "torch_eager"

#: Device bytes per (state, input) pair of a block at the peak of a step: about 32 live (the
#: running (Σ w·V, Σ w, Σ w left out) blend, one corner's gathered rows, index and weight, the
#: masks), with the margin over the live bytes that the single-column step measured (48 for
#: about 20 live); not yet re-measured on a GPU.
PAIR_BYTES = 80


def unavailable() -> str | None:
    try:
        import torch  # noqa: F401
    except ImportError as exc:
        return f"PyTorch is not installed ({exc})"
    return None


def _torch():
    import torch

    return torch


def free_bytes(device: str) -> int:
    torch = _torch()
    dev = torch.device(device)
    if dev.type == "cuda":
        free, _total = torch.cuda.mem_get_info(dev)
        return int(free) + int(torch.cuda.memory_reserved(dev) - torch.cuda.memory_allocated(dev))
    return host_available_bytes()


def resident_bytes(problem: PeerProblem) -> int:
    """V(·,t+1), V(·,t), the running minimum and the node masks."""
    return 4 * 4 * problem.nodes + (1 << 24)


def plan_chunk(problem: PeerProblem, device: str, pair_bytes: float = PAIR_BYTES) -> tuple[int, str | None]:
    free = free_bytes(device)
    chunk = choose_chunk(problem, resident_bytes(problem), pair_bytes, free)
    if chunk == 0:
        return 0, needs_message(resident_bytes(problem) + pair_bytes * problem.nodes, free, 0.6)
    return chunk, None


def memory_check(problem: PeerProblem, device: str) -> str | None:
    return plan_chunk(problem, device)[1]


class TorchMinTime:
    """Geometry of the min_time GBE on a grid, as broadcasting torch tensors, and its step."""

    def __init__(self, problem: PeerProblem, device: str, chunk: int | None = None):
        torch = _torch()
        self.torch = torch
        self.problem = p = problem
        self.device = torch.device(device)
        n = p.ndim
        self.n = n
        self.shape = p.shape
        self.index_dtype = torch.int32 if p.nodes < 2**31 else torch.int64
        # Python floats, made before any tracing: torch.compile cannot branch on traced numbers.
        self.linear = tuple(M.tolist() for M in p.linear_matrices()) if p.dynamics == "linear" else None
        tensor = lambda a, dtype=torch.float32: torch.as_tensor(np.ascontiguousarray(a), dtype=dtype, device=self.device)  # noqa: E731
        # Node coordinates: axis k as a tensor of shape (1, .., points_k, .., 1 | 1).
        self.x = []
        for k in range(n):
            view = [1] * (n + 1)
            view[k] = p.shape[k]
            self.x.append(tensor(p.axis(k)).reshape(view))
        if chunk is None:
            chunk, message = plan_chunk(p, device)
            if chunk == 0:
                raise MemoryError(f"out of memory: {message}")
        self.chunk = int(chunk)
        self.input_blocks = [tensor(block) for block in p.input_chunks(self.chunk)]
        T = p.horizon
        # Region tables for every t (tiny): one tensor per step, so compiled graphs see equal inputs.
        self.obstacle_centers = [tensor(c) for c in p.obstacles.centers_all(T)]
        self.obstacle_boxes = [tensor(b) for b in p.obstacles.boxes_all(T)]
        self.target_centers = [tensor(c) for c in p.target.centers_all(T)]
        self.target_boxes = [tensor(b) for b in p.target.boxes_all(T)]
        self.times = [torch.tensor(float(t), dtype=torch.float32, device=self.device) for t in range(T + 1)]
        self.cap = p.infeasible_value  # the reported V(·, 0) is min(V, T)
        self.dead_end = p.dead_end_value
        self.static_obstacles = not p.obstacles.moving
        self.static_target = not p.target.moving
        self.node_obstacle = self.node_mask(p.obstacles, self.obstacle_centers[0], self.obstacle_boxes[0]) \
            if self.static_obstacles else None
        self.node_target = self.node_mask(p.target, self.target_centers[0], self.target_boxes[0]) \
            if self.static_target else None
        self.step_fn = self.step

    # --- geometry ----------------------------------------------------------------------------
    def input_columns(self, block):
        """Input coordinate j of a block as a tensor of shape (1, ..., 1 | chunk)."""
        view = [1] * self.n + [block.shape[0]]
        return [block[:, j].reshape(view) for j in range(block.shape[1])]

    def next_state(self, block):
        """y = f(x, u) per axis, each a tensor broadcasting to (grid | chunk); then wrapped/clamped."""
        torch, p, x = self.torch, self.problem, self.x
        u = self.input_columns(block)
        if p.dynamics == "dubins":
            v, v_over_l = p.dubins_constants()
            y = [x[0] + v * torch.cos(x[2]), x[1] + v * torch.sin(x[2]), x[2] + v_over_l * torch.tan(u[0])]
        elif p.dynamics == "integrator":
            y = [x[k] + u[k] for k in range(self.n)]
        elif p.dynamics == "linear":
            A, B = self.linear
            y = []
            for i in range(self.n):
                acc = None
                for coef, term in [(A[i][j], x[j]) for j in range(self.n)] + [(B[i][j], u[j]) for j in range(len(B[i]))]:
                    if coef == 0.0:
                        continue  # exact: the kernel adds ±0
                    prod = float(coef) * term
                    acc = prod if acc is None else acc + prod
                y.append(acc if acc is not None else torch.zeros_like(x[i]))
        else:
            raise NotImplementedError(p.dynamics)
        for k in range(self.n):
            if p.periodic[k]:
                period = float(p.period[k])
                r = y[k] - float(p.lower[k])
                r = r - period * torch.floor(r / period)
                r = torch.where(r >= period, r - period, r)
                y[k] = float(p.lower[k]) + r
            elif p.clamped[k]:
                y[k] = torch.clamp(y[k], float(p.lower[k]), float(p.upper[k]))
        return y

    def inside(self, region, y, centers, boxes):
        """Strictly inside any sphere or box of `region` (tables at the time of the test), or None."""
        hit_any = None
        for s, (K, r2) in enumerate(zip(region.sphere_axes, region.sphere_radius2)):
            d2 = None
            for k in range(K):
                d = y[k] - centers[s, k]
                d2 = d * d if d2 is None else d2 + d * d
            hit = d2 < r2
            hit_any = hit if hit_any is None else hit_any | hit
        for b, K in enumerate(region.box_axes):
            hit = None
            for k in range(K):
                h = (y[k] > boxes[b, 0, k]) & (y[k] < boxes[b, 1, k])
                hit = h if hit is None else hit & h
            if hit is not None:
                hit_any = hit if hit_any is None else hit_any | hit
        return hit_any

    def node_mask(self, region, centers, boxes):
        """Grid nodes inside `region`, shape = grid."""
        torch = self.torch
        mask = self.inside(region, self.x, centers, boxes)
        if mask is None:
            return torch.zeros(self.shape, dtype=torch.bool, device=self.device)
        return mask.expand(*self.shape, 1).reshape(self.shape)

    def axis_cells(self, k: int, yk):
        """(low offset, high offset, fraction, out-of-bounds or None) of axis k (docs/semantics.md)."""
        torch, p = self.torch, self.problem
        s = (yk - float(p.lower[k])) * float(p.inv_spacing[k])
        out = None
        if not p.periodic[k]:
            out = (s < p.minus_snap) | (s > p.upper_index_bound(k))
        fl = torch.floor(s)
        f = s - fl
        j = fl.to(self.index_dtype)
        small = f < p.snap
        big = (~small) & (f > p.one_minus_snap)
        f = torch.where(small | big, 0.0, f)
        j = torch.where(big, j + 1, j)
        points = p.shape[k]
        if not p.periodic[k]:
            below = j < 0
            j = torch.where(below, 0, j)
            f = torch.where(below, 0.0, f)
            top = j >= points - 1
            j = torch.where(top, points - 2, j)
            f = torch.where(top, 1.0, f)
            high = j + 1
        else:
            j = torch.remainder(j, points)
            high = torch.remainder(j + 1, points)
        stride = p.strides[k]
        return j * stride, high * stride, f, out

    def corners(self, y):
        """Yield (flat index, weight) of each of the 2^n corners in the kernel's order, plus the
        out-of-bounds mask (or None)."""
        cells = [self.axis_cells(k, y[k]) for k in range(self.n)]
        out = None
        for *_, o in cells:
            if o is not None:
                out = o if out is None else out | o
        one_minus = [1.0 - f for _, _, f, _ in cells]

        def generate():
            for c in range(2**self.n):
                idx = w = None
                for k in range(self.n):
                    low, high, f, _ = cells[k]
                    bit = (c >> k) & 1
                    off, wk = (high, f) if bit else (low, one_minus[k])
                    idx = off if idx is None else idx + off
                    w = wk if w is None else w * wk
                yield idx, w

        return generate(), out

    def full_shape(self, block) -> tuple[int, ...]:
        return (*self.shape, block.shape[0])

    # --- the step ----------------------------------------------------------------------------
    def value_table(self, value_next):
        """(nodes, 3) float32: V with its +inf entries (no value) zeroed, 1 where a node holds a
        value, 1 where it holds none. A blend of the table's rows is (Σ w·V, Σ w, Σ w left out)
        over the corners that hold a value."""
        torch = self.torch
        v = value_next.reshape(-1)
        held = torch.isfinite(v)
        return torch.stack([torch.where(held, v, 0.0), held.float(), (~held).float()], dim=1)

    def renormalised(self, blend):
        """z from the (Σ w·V, Σ w, Σ w left out) of a blend: the plain sum where no corner was left
        out, else Σ w·V / Σ w, and +inf where no weighted corner holds a value."""
        torch = self.torch
        total, weight, left_out = blend.unbind(-1)
        z = torch.where(weight > 0.0, total / weight, float("inf"))
        return torch.where(left_out > 0.0, z, total)

    def block_minimum(self, table, block, centers_next, boxes_next):
        """min over the block's admissible inputs of V(y, t+1) (+inf where none is admissible):
        the corners' rows of the value table, gathered and accumulated with their weights in
        the kernel's corner order, then renormalised."""
        torch = self.torch
        full = self.full_shape(block)
        y = self.next_state(block)
        blocked = self.inside(self.problem.obstacles, y, centers_next, boxes_next)
        corners, out = self.corners(y)
        blend = None
        for idx, w in corners:
            idx = idx.expand(full).reshape(-1)
            rows = torch.index_select(table, 0, idx).view(*full, 3)
            w = w.unsqueeze(-1)
            blend = w * rows if blend is None else blend.addcmul_(w, rows)
        z = self.renormalised(blend)
        bad = out
        if blocked is not None:
            bad = blocked if bad is None else bad | blocked
        if bad is not None:
            z = torch.where(bad, float("inf"), z)
        return z.amin(dim=-1)

    def step(self, value_next, t_now, centers_next, boxes_next, node_obstacle, node_target):
        """V(·, t) from V(·, t+1) (min_time): target nodes t, else the best input (2^30 steps, a
        dead end, where none is admissible); obstacle nodes no value (+inf)."""
        torch = self.torch
        table = self.value_table(value_next)
        best = None
        for block in self.input_blocks:
            m = self.block_minimum(table, block, centers_next, boxes_next)
            best = m if best is None else torch.minimum(best, m)
        value = torch.where(torch.isinf(best), self.dead_end, best)
        value = torch.where(node_target, t_now, value)
        return torch.where(node_obstacle, float("inf"), value)

    def terminal(self):
        """V(·, T) for min_time: T ("not yet arrived"), +inf (no value) inside obstacles at T."""
        torch, p = self.torch, self.problem
        T = p.horizon
        value = torch.full(self.shape, float(T), dtype=torch.float32, device=self.device)
        node_obstacle = self.node_obstacle if self.static_obstacles else \
            self.node_mask(p.obstacles, self.obstacle_centers[T], self.obstacle_boxes[T])
        return torch.where(node_obstacle, float("inf"), value)

    def reported(self, value):
        """V as the engine reports it: every arrival past the horizon (obstacle nodes, dead ends,
        moves read partly from one) is the cap T."""
        return self.torch.clamp(value, max=self.cap)

    def sweep(self):
        """V(·, 0), as reported."""
        p = self.problem
        value = self.terminal()
        for t in range(p.horizon - 1, -1, -1):
            node_obstacle = self.node_obstacle if self.static_obstacles else \
                self.node_mask(p.obstacles, self.obstacle_centers[t], self.obstacle_boxes[t])
            node_target = self.node_target if self.static_target else \
                self.node_mask(p.target, self.target_centers[t], self.target_boxes[t])
            value = self.step_fn(value, self.times[t], self.obstacle_centers[t + 1], self.obstacle_boxes[t + 1],
                                 node_obstacle, node_target)
        return self.reported(value)


class TorchPeer:
    """Common timing interface over a `TorchMinTime`-style solver."""

    def __init__(self, device: str):
        torch = _torch()
        self.torch = torch
        self.device = torch.device(device)
        self.setup_s = 0.0
        self.notes = ""
        self.reset_peak()

    def synchronize(self) -> None:
        if self.device.type == "cuda":
            self.torch.cuda.synchronize(self.device)

    def to_numpy(self, value) -> np.ndarray:
        return value.detach().to("cpu").numpy().astype(np.float32, copy=False)

    def reset_peak(self) -> None:
        if self.device.type == "cuda":
            self.torch.cuda.reset_peak_memory_stats(self.device)

    def peak_bytes(self) -> int | None:
        if self.device.type == "cuda":
            return int(self.torch.cuda.max_memory_allocated(self.device))
        return None


class Peer(TorchPeer):
    def __init__(self, problem: PeerProblem, device: str, chunk: int | None = None):
        super().__init__(device)
        started = time.perf_counter()
        with self.torch.no_grad():
            self.solver = TorchMinTime(problem, device, chunk=chunk)
        self.synchronize()
        self.setup_s = time.perf_counter() - started
        blocks = len(self.solver.input_blocks)
        self.notes = f"inputs in {blocks} block{'s' if blocks > 1 else ''} of {self.solver.chunk}"

    def sweep(self):
        with self.torch.no_grad():
            return self.solver.sweep()
