"""JAX peer: `jax.jit` of the whole backward sweep, `lax.scan` over t.

The step is the torch_eager step written in `jax.numpy` (per-axis broadcasting arrays, the
2^n-corner gather, a min over inputs); XLA fuses it. Corners that hold no value (+inf: obstacle
nodes) are left out of the blend and the others' weights renormalised (docs/semantics.md): the
corner loop accumulates the weighted sum and the weight sum of the corners that hold a value
with `jnp.where`, in the same fused expression. The scan carries V(·, t+1) (+inf at obstacle
nodes, 2^30 steps at dead ends; only the returned V(·, 0) is capped at T); the time and the
obstacle and target tables at t and t+1 are the scanned inputs, so moving obstacles cost nothing extra to
trace. Inputs are processed in equal blocks (an inner `lax.scan` with a running minimum) when
all of them at once would not fit. Run in its own process on a GPU:
JAX's allocator is told not to preallocate (XLA_PYTHON_CLIENT_PREALLOCATE=false) so that it
can share the card, and its peak counter (`memory_stats()['peak_bytes_in_use']`) cannot be
reset, so it covers the whole process."""

from __future__ import annotations

import os
import time

import numpy as np

from .common import PeerProblem, choose_chunk, host_available_bytes, needs_message

NAME = "jax_scan"

#: Device bytes per (state, input) pair of a block that XLA may materialise (gather indices, values).
PAIR_BYTES = 24


def _import_jax():
    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    os.environ.setdefault("XLA_PYTHON_CLIENT_MEM_FRACTION", "0.92")
    import jax

    return jax


def unavailable() -> str | None:
    try:
        _import_jax()
    except ImportError as exc:
        return f"JAX is not installed ({exc})"
    return None


def jax_device(device: str):
    jax = _import_jax()
    name = str(device)
    if name == "cpu":
        return jax.devices("cpu")[0]
    index = int(name.split(":", 1)[1]) if ":" in name else 0
    try:
        gpus = jax.devices("gpu")
    except RuntimeError as exc:
        raise RuntimeError(f"JAX sees no GPU for {name!r} ({exc}); install jax[cuda12] or jax[cuda13]") from None
    return gpus[index]


def free_bytes(device: str) -> int:
    if str(device) == "cpu":
        return host_available_bytes()
    stats = jax_device(device).memory_stats() or {}
    limit = stats.get("bytes_limit")
    if limit is None:
        return host_available_bytes()
    return int(limit - stats.get("bytes_in_use", 0))


def resident_bytes(problem: PeerProblem) -> int:
    return 4 * 4 * problem.nodes + (1 << 24)


def plan_chunk(problem: PeerProblem, device: str) -> tuple[int, str | None]:
    free = free_bytes(device)
    chunk = choose_chunk(problem, resident_bytes(problem), PAIR_BYTES, free)
    if chunk == 0:
        return 0, needs_message(resident_bytes(problem) + PAIR_BYTES * problem.nodes, free, 0.6)
    return chunk, None


def memory_check(problem: PeerProblem, device: str) -> str | None:
    return plan_chunk(problem, device)[1]


class JaxMinTime:
    """The min_time sweep as one jitted function of the problem's arrays."""

    def __init__(self, problem: PeerProblem, device: str, chunk: int):
        jax = _import_jax()
        import jax.numpy as jnp

        self.jax, self.jnp = jax, jnp
        self.problem = p = problem
        self.device = jax_device(device)
        self.chunk = int(chunk)
        T = p.horizon
        ts = np.arange(T - 1, -1, -1)
        put = lambda a: jax.device_put(np.ascontiguousarray(a), self.device)  # noqa: E731
        self.axes = tuple(put(p.axis(k)) for k in range(p.ndim))
        self.blocks = put(p.input_chunks(self.chunk))
        oc, ob = p.obstacles.centers_all(T), p.obstacles.boxes_all(T)
        tc, tb = p.target.centers_all(T), p.target.boxes_all(T)
        self.scanned = {
            "t": put(ts.astype(np.float32)),
            "obstacle_centers_next": put(oc[ts + 1]), "obstacle_boxes_next": put(ob[ts + 1]),
            "obstacle_centers": put(oc[ts]), "obstacle_boxes": put(ob[ts]),
            "target_centers": put(tc[ts]), "target_boxes": put(tb[ts]),
        }
        self.terminal = {"obstacle_centers": put(oc[T]), "obstacle_boxes": put(ob[T])}
        self.index_dtype = jnp.int32 if p.nodes < 2**31 else jnp.int64
        self._sweep = jax.jit(self._sweep_impl)

    # --- geometry, as in torch_eager.TorchMinTime ------------------------------------------------
    def node_coordinates(self, axes):
        n = self.problem.ndim
        out = []
        for k in range(n):
            view = [1] * (n + 1)
            view[k] = self.problem.shape[k]
            out.append(axes[k].reshape(view))
        return out

    def next_state(self, x, block):
        jnp, p = self.jnp, self.problem
        n = p.ndim
        view = [1] * n + [block.shape[0]]
        u = [block[:, j].reshape(view) for j in range(block.shape[1])]
        if p.dynamics == "dubins":
            v, v_over_l = p.dubins_constants()
            y = [x[0] + v * jnp.cos(x[2]), x[1] + v * jnp.sin(x[2]), x[2] + v_over_l * jnp.tan(u[0])]
        elif p.dynamics == "integrator":
            y = [x[k] + u[k] for k in range(n)]
        elif p.dynamics == "linear":
            A, B = p.linear_matrices()
            y = []
            for i in range(n):
                acc = None
                for coef, term in [(A[i, j], x[j]) for j in range(n)] + [(B[i, j], u[j]) for j in range(B.shape[1])]:
                    if coef == 0.0:
                        continue
                    prod = float(coef) * term
                    acc = prod if acc is None else acc + prod
                y.append(acc if acc is not None else jnp.zeros_like(x[i]))
        else:
            raise NotImplementedError(p.dynamics)
        for k in range(n):
            if p.periodic[k]:
                period = float(p.period[k])
                r = y[k] - float(p.lower[k])
                r = r - period * jnp.floor(r / period)
                r = jnp.where(r >= period, r - period, r)
                y[k] = float(p.lower[k]) + r
            elif p.clamped[k]:
                y[k] = jnp.clip(y[k], float(p.lower[k]), float(p.upper[k]))
        return y

    @staticmethod
    def inside(region, y, centers, boxes):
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

    def node_mask(self, region, x, centers, boxes):
        jnp = self.jnp
        shape = self.problem.shape
        mask = self.inside(region, x, centers, boxes)
        if mask is None:
            return jnp.zeros(shape, dtype=bool)
        return jnp.broadcast_to(mask, (*shape, 1)).reshape(shape)

    def axis_cells(self, k, yk):
        jnp, p = self.jnp, self.problem
        s = (yk - float(p.lower[k])) * float(p.inv_spacing[k])
        out = None
        if not p.periodic[k]:
            out = (s < p.minus_snap) | (s > p.upper_index_bound(k))
        fl = jnp.floor(s)
        f = s - fl
        j = fl.astype(self.index_dtype)
        small = f < p.snap
        big = (~small) & (f > p.one_minus_snap)
        f = jnp.where(small | big, 0.0, f)
        j = jnp.where(big, j + 1, j)
        points = p.shape[k]
        if not p.periodic[k]:
            below = j < 0
            j = jnp.where(below, 0, j)
            f = jnp.where(below, 0.0, f)
            top = j >= points - 1
            j = jnp.where(top, points - 2, j)
            f = jnp.where(top, 1.0, f)
            high = j + 1
        else:
            j = jnp.remainder(j, points)
            high = jnp.remainder(j + 1, points)
        stride = p.strides[k]
        return j * stride, high * stride, f, out

    def block_minimum(self, value_flat, x, block, centers_next, boxes_next):
        """min over the block's admissible inputs of V(y, t+1): Σ w·V / Σ w over the weighted
        corners that hold a value (the plain sum where none was left out), +inf where none does
        or the input is inadmissible."""
        jnp, p = self.jnp, self.problem
        n = p.ndim
        y = self.next_state(x, block)
        cells = [self.axis_cells(k, y[k]) for k in range(n)]
        one_minus = [1.0 - f for _, _, f, _ in cells]
        total = weight = left_out = None
        for c in range(2**n):
            idx = w = None
            for k in range(n):
                low, high, f, _ = cells[k]
                off, wk = (high, f) if (c >> k) & 1 else (low, one_minus[k])
                idx = off if idx is None else idx + off
                w = wk if w is None else w * wk
            v = value_flat.at[idx].get(mode="promise_in_bounds")
            held = ~jnp.isinf(v)
            term = jnp.where(held, w * v, 0.0)
            kept = jnp.where(held, w, 0.0)
            lost = (w > 0.0) & ~held
            if total is None:
                total, weight, left_out = term, kept, lost
            else:
                total, weight, left_out = total + term, weight + kept, left_out | lost
        z = jnp.where(left_out, jnp.where(weight > 0.0, total / weight, jnp.inf), total)
        bad = None
        for *_, out in cells:
            if out is not None:
                bad = out if bad is None else bad | out
        blocked = self.inside(p.obstacles, y, centers_next, boxes_next)
        if blocked is not None:
            bad = blocked if bad is None else bad | blocked
        if bad is not None:
            z = jnp.where(bad, jnp.inf, z)
        full = (*p.shape, block.shape[0])
        return jnp.broadcast_to(z, full).min(axis=-1)

    def _sweep_impl(self, axes, blocks, scanned, terminal):
        jax, jnp, p = self.jax, self.jnp, self.problem
        x = self.node_coordinates(axes)
        static_obstacle = None if p.obstacles.moving else \
            self.node_mask(p.obstacles, x, scanned["obstacle_centers"][0], scanned["obstacle_boxes"][0])
        static_target = None if p.target.moving else \
            self.node_mask(p.target, x, scanned["target_centers"][0], scanned["target_boxes"][0])

        def step(value_next, s):
            value_flat = value_next.reshape(-1)
            if blocks.shape[0] == 1:
                best = self.block_minimum(value_flat, x, blocks[0], s["obstacle_centers_next"], s["obstacle_boxes_next"])
            else:
                def over_blocks(best, block):
                    m = self.block_minimum(value_flat, x, block, s["obstacle_centers_next"], s["obstacle_boxes_next"])
                    return jnp.minimum(best, m), None

                best, _ = jax.lax.scan(over_blocks, jnp.full(p.shape, jnp.inf, dtype=jnp.float32), blocks)
            node_obstacle = static_obstacle if static_obstacle is not None else \
                self.node_mask(p.obstacles, x, s["obstacle_centers"], s["obstacle_boxes"])
            node_target = static_target if static_target is not None else \
                self.node_mask(p.target, x, s["target_centers"], s["target_boxes"])
            # min_time: target nodes t, else the best input (2^30 steps, a dead end, where none
            # is admissible); obstacle nodes hold no value.
            value = jnp.where(jnp.isinf(best), p.dead_end_value, best)
            value = jnp.where(node_target, s["t"], value)
            return jnp.where(node_obstacle, jnp.inf, value), None

        # V(x, T) = T ("not yet arrived"), no value inside obstacles at T.
        obstacle_at_T = static_obstacle if static_obstacle is not None else \
            self.node_mask(p.obstacles, x, terminal["obstacle_centers"], terminal["obstacle_boxes"])
        value = jnp.where(obstacle_at_T, jnp.inf, jnp.full(p.shape, float(p.horizon), dtype=jnp.float32))
        value, _ = jax.lax.scan(step, value, scanned)
        return jnp.minimum(value, p.infeasible_value)  # reported: past the horizon is the cap T

    def sweep(self):
        return self._sweep(self.axes, self.blocks, self.scanned, self.terminal)


class Peer:
    def __init__(self, problem: PeerProblem, device: str, chunk: int | None = None):
        self.jax = _import_jax()
        started = time.perf_counter()
        message = None
        if chunk is None:
            chunk, message = plan_chunk(problem, device)
        if chunk == 0:
            raise MemoryError(f"out of memory: {message}")
        self.solver = JaxMinTime(problem, device, chunk)
        self.setup_s = time.perf_counter() - started
        blocks = int(self.solver.blocks.shape[0])
        self.notes = f"inputs in {blocks} block{'s' if blocks > 1 else ''} of {chunk}"
        self._last = None

    def sweep(self):
        self._last = self.solver.sweep()
        return self._last

    def synchronize(self) -> None:
        if self._last is not None:
            self._last.block_until_ready()

    def to_numpy(self, value) -> np.ndarray:
        return np.asarray(self.jax.device_get(value), dtype=np.float32)

    def reset_peak(self) -> None:
        """XLA's peak counter cannot be reset: it covers the process."""

    def peak_bytes(self) -> int | None:
        stats = self.solver.device.memory_stats() if self.solver.device.platform != "cpu" else None
        if not stats:
            return None
        return int(stats.get("peak_bytes_in_use", 0)) or None
