#!/usr/bin/env python3
"""Which kernel structure a GPU point-mass step wants (issue 16, item 2): the engine's step
against small hand-written kernels of the same step, on the same V, in one process.

The static point mass (scenes/point_mass.toml: 40³ nodes, 5³ inputs, 35 spheres, min time) takes
about 100 µs a step on an H100/H200 (BENCHMARKS.md, runs 4–6) — 8·10⁶ (node, input) pairs, so
about 12 ns per thousand pairs, where the card's issue rate and L1/L2 bandwidth leave room for
well under 20 µs. Before the engine's kernel is restructured, this lab times the candidate
structures as bare kernels on one step of the real problem:

    node       one thread per node, the 125 inputs' 8-corner blends (the engine's layout, no plan)
    split      one thread per (slowest input value, node), then a combine (5× the threads)
    passes     V interpolated along axis 2 for each of its 5 values, then along axis 1 for the 25
               (value, weight) pairs, into arrays of the grid; then one thread per node reads two
               layers of axis 0 for each of the 125 inputs (2 + 3 launches a step, 30 MB of L2)
    passes_split  the same, the last pass one thread per (slowest input value, node) + combine
    tile       one launch a step: a block per tile of nodes (`--tiles`, e.g. 4x8x8) loads V on the
               tile and a halo into shared memory and makes both first passes there, then a thread
               per node the last (Warp's tile_zeros / tile_scatter_masked / tile_extract)
    fused      the two first passes in one launch, one thread per (v1, v2, node) reading V's 4
               cells itself (no axis-2 array); fused_split: its last pass split as above
    engine_stencil  the engine itself under other plans, static and moving spheres: its CPU
               stencil, and its block passes (block_passes.py), a launch a level (the lab's
               `passes` structure) and as the tree of launches (run 8: 490 µs, 55 launches a step)

Every variant reads the same per-axis tables (each axis's cell and weight for each of its input
values at each node index, located as the engine does), the same feasibility bits and node flags,
and gives V(·, t) and the argmin of one step from the engine's own V(·, t + 1) (a `keep='values'`
solve). Each is checked against the engine's V(·, t) (max |ΔV| on nodes finite in both, nodes
whose finiteness differs, argmins that differ from the engine's) and against `node` (argmins
that differ: float32 ties only).

    python3 tools/gpu_pm_lab.py [--device cuda:0] [--repeats 5] [--launches 50] [--step 30]

Prints one JSON line per variant: µs a step (median of `--repeats` replays of `--launches`
steps captured in a CUDA graph; on the CPU launched directly, for correctness only), the
engine's µs a step from its own sweep (`sweep_s / T`, `keep='final'`), and the checks. Imports
numpy, warp and gbe_warp only."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import warp as wp

import gbe_warp as gbe
from kernel_lab import DEAD_END, combine_kernel, engine_plans, engine_step, time_and_check

wp.set_module_options({"enable_backward": False})  # forward kernels only: half the compile

SCENE = Path(__file__).resolve().parent.parent / "scenes" / "point_mass.toml"
SNAP = 1.0e-4  # kernels/types.py


def axis_tables(problem, values_per_axis):
    """Per axis a, input value v and node index j: the low cell of y = x_j + u_v (−1: off the
    grid) and its weight, located as kernels/interpolation.py's `locate` does (bounded axes)."""
    grid = problem.grid
    points = int(max(grid.points))
    low = np.full((3, len(values_per_axis[0]), points), -1, dtype=np.int32)
    frac = np.zeros(low.shape, dtype=np.float32)
    for a in range(3):
        lower = np.float32(grid.lower[a])
        spacing = np.float32((grid.upper[a] - grid.lower[a]) / (grid.points[a] - 1))
        last = grid.points[a] - 1
        for v, u in enumerate(values_per_axis[a]):
            for j in range(grid.points[a]):
                y = np.float32(lower + np.float32(j) * spacing) + np.float32(u)
                s = np.float32((y - lower) * np.float32(1.0 / spacing))
                if s < -SNAP or s > last + SNAP:
                    continue
                cell = int(np.floor(s))
                f = np.float32(s - np.float32(cell))
                if f < SNAP:
                    f = np.float32(0.0)
                elif f > 1.0 - SNAP:
                    f, cell = np.float32(0.0), cell + 1
                if cell < 0:
                    cell, f = 0, np.float32(0.0)
                if cell >= last:
                    cell, f = last - 1, np.float32(1.0)
                low[a, v, j], frac[a, v, j] = cell, f
    return low, frac


def step_inputs(problem, t: int):
    """The per-node flags (1: inside an obstacle at t, 2: in the target, 0: else) and feasibility
    bits (bit k % 32 of word k / 32: f(x, u_k) outside every obstacle at t + 1) of step t."""
    grid = problem.grid
    axes = [np.float32(grid.lower[a]) + np.arange(grid.points[a], dtype=np.float32)
            * np.float32((grid.upper[a] - grid.lower[a]) / (grid.points[a] - 1)) for a in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    flags = np.zeros(len(nodes), dtype=np.int32)
    flags[problem.target.contains(nodes, t)] = 2
    flags[problem.obstacles.contains(nodes, t)] = 1
    inputs = np.asarray(problem.inputs, dtype=np.float32)
    words = (len(inputs) + 31) // 32
    bits = np.zeros((words, len(nodes)), dtype=np.int64)
    for k, u in enumerate(inputs):
        free = ~problem.obstacles.contains((nodes + u).astype(np.float64), t + 1)
        bits[k // 32] |= free.astype(np.int64) << (k % 32)
    bits = np.where(bits >= 2**31, bits - 2**32, bits).astype(np.int32)
    return flags, bits.reshape(-1)


@wp.func
def lerp_pair(a: wp.vec2, b: wp.vec2, f: float) -> wp.vec2:
    """Two (Σ w·v, Σ w) pairs at weight f; a pair off the grid (Σ w < 0) stays off it."""
    if a[1] < 0.0 or b[1] < 0.0:
        return wp.vec2(0.0, -1.0)
    if f <= 0.0:
        return a
    if f >= 1.0:
        return b
    return wp.vec2(a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))


def build_kernels(M: int, N: int, strides: tuple, points: int):
    """The lab's kernels for M values per input axis, N nodes, the grid's strides."""
    S0, S1 = strides[0], strides[1]
    P = points
    MM = M * M

    @wp.func
    def node_axes(i: int):
        return wp.vec3i(i / S0, (i / S1) % P, i % P)

    @wp.func
    def corners(value_in: wp.array(dtype=float), l0: int, l1: int, l2: int, f0: float, f1: float, f2: float) -> wp.vec2:
        """(Σ w·v, Σ w) over the 8 corners, zero weights skipped, +inf corners left out."""
        total = float(0.0)
        weight = float(0.0)
        for c in range(8):
            w = float(1.0)
            at = int(0)
            if c & 4:
                w = w * f0
                at = at + (l0 + 1) * S0
            else:
                w = w * (1.0 - f0)
                at = at + l0 * S0
            if c & 2:
                w = w * f1
                at = at + (l1 + 1) * S1
            else:
                w = w * (1.0 - f1)
                at = at + l1 * S1
            if c & 1:
                w = w * f2
                at = at + l2 + 1
            else:
                w = w * (1.0 - f2)
                at = at + l2
            if w > 0.0:
                z = value_in[at]
                if z < wp.inf:
                    total = total + w * z
                    weight = weight + w
        return wp.vec2(total, weight)

    @wp.func
    def value_of(s: wp.vec2) -> float:
        if s[1] <= 0.0:
            return wp.inf
        if s[1] == 1.0:
            return s[0]
        return s[0] / s[1]

    @wp.kernel
    def lab_node(value_in: wp.array(dtype=float), low: wp.array(dtype=wp.int32), frac: wp.array(dtype=float),
                 bits: wp.array(dtype=wp.int32), flags: wp.array(dtype=wp.int32), t: float, per: int,
                 partial_out: wp.array(dtype=wp.vec2)):
        """One thread per (block b of `per` slowest input values, node): the best input of the block."""
        tid = wp.tid()
        b = tid / N
        i = tid - b * N
        best = wp.vec2(wp.inf, -1.0)
        if flags[i] == 0:
            j = node_axes(i)
            v0 = b * per
            while v0 < wp.min(b * per + per, M):
                l0 = low[v0 * P + j[0]]
                if l0 >= 0:
                    f0 = frac[v0 * P + j[0]]
                    for v1 in range(M):
                        l1 = low[(M + v1) * P + j[1]]
                        if l1 >= 0:
                            f1 = frac[(M + v1) * P + j[1]]
                            for v2 in range(M):
                                k = v0 * MM + v1 * M + v2
                                l2 = low[(2 * M + v2) * P + j[2]]
                                if l2 >= 0 and (bits[(k / 32) * N + i] >> (k & 31)) & 1 != 0:
                                    z = value_of(corners(value_in, l0, l1, l2, f0, f1, frac[(2 * M + v2) * P + j[2]]))
                                    if z < best[0]:
                                        best = wp.vec2(z, float(k))
                v0 = v0 + 1
        partial_out[tid] = best

    @wp.kernel
    def lab_pass2(value_in: wp.array(dtype=float), low: wp.array(dtype=wp.int32), frac: wp.array(dtype=float),
                  pass_out: wp.array(dtype=wp.vec2)):
        """(v2, node): V along axis 2 at the node's next coordinate for value v2."""
        tid = wp.tid()
        v2 = tid / N
        i = tid - v2 * N
        j2 = i % P
        l2 = low[(2 * M + v2) * P + j2]
        out = wp.vec2(0.0, -1.0)
        if l2 >= 0:
            f = frac[(2 * M + v2) * P + j2]
            row = i - j2 + l2
            a = value_in[row]
            wa = float(1.0)
            if not (a < wp.inf):
                a = 0.0
                wa = 0.0
            out = wp.vec2(a, wa)
            if f > 0.0:
                c = value_in[row + 1]
                wc = float(1.0)
                if not (c < wp.inf):
                    c = 0.0
                    wc = 0.0
                out = lerp_pair(out, wp.vec2(c, wc), f)
        pass_out[tid] = out

    @wp.kernel
    def lab_pass1(pass_in: wp.array(dtype=wp.vec2), low: wp.array(dtype=wp.int32), frac: wp.array(dtype=float),
                  pass_out: wp.array(dtype=wp.vec2)):
        """(v1, v2, node): the axis-2 pass along axis 1 at value v1."""
        tid = wp.tid()
        v1 = tid / (M * N)
        rest = tid - v1 * M * N
        v2 = rest / N
        i = rest - v2 * N
        j1 = (i / S1) % P
        l1 = low[(M + v1) * P + j1]
        out = wp.vec2(0.0, -1.0)
        if l1 >= 0:
            f = frac[(M + v1) * P + j1]
            at = v2 * N + i + (l1 - j1) * S1
            out = pass_in[at]
            if f > 0.0:
                out = lerp_pair(out, pass_in[at + S1], f)
        pass_out[tid] = out

    @wp.func
    def along_2(value_in: wp.array(dtype=float), row: int, l2: int, f: float) -> wp.vec2:
        """(Σ w·v, Σ w) of V along axis 2 on one row at cell l2, weight f."""
        a = value_in[row + l2]
        wa = float(1.0)
        if not (a < wp.inf):
            a = 0.0
            wa = 0.0
        out = wp.vec2(a, wa)
        if f > 0.0:
            c = value_in[row + l2 + 1]
            wc = float(1.0)
            if not (c < wp.inf):
                c = 0.0
                wc = 0.0
            out = lerp_pair(out, wp.vec2(c, wc), f)
        return out

    @wp.kernel
    def lab_pass12(value_in: wp.array(dtype=float), low: wp.array(dtype=wp.int32), frac: wp.array(dtype=float),
                   pass_out: wp.array(dtype=wp.vec2)):
        """(v1, v2, node): both first passes at once, straight from V (4 reads, no axis-2 array)."""
        tid = wp.tid()
        v1 = tid / (M * N)
        rest = tid - v1 * M * N
        v2 = rest / N
        i = rest - v2 * N
        j1 = (i / S1) % P
        j2 = i % P
        l1 = low[(M + v1) * P + j1]
        l2 = low[(2 * M + v2) * P + j2]
        out = wp.vec2(0.0, -1.0)
        if l1 >= 0 and l2 >= 0:
            f1 = frac[(M + v1) * P + j1]
            f2 = frac[(2 * M + v2) * P + j2]
            row = i - j2 + (l1 - j1) * S1
            out = along_2(value_in, row, l2, f2)
            if f1 > 0.0:
                out = lerp_pair(out, along_2(value_in, row + S1, l2, f2), f1)
        pass_out[tid] = out

    @wp.kernel
    def lab_last(pass_in: wp.array(dtype=wp.vec2), low: wp.array(dtype=wp.int32), frac: wp.array(dtype=float),
                 bits: wp.array(dtype=wp.int32), flags: wp.array(dtype=wp.int32), t: float, per: int,
                 partial_out: wp.array(dtype=wp.vec2)):
        """(block b, node): the axis-0 lerp of the two passes for each input, the block's best."""
        tid = wp.tid()
        b = tid / N
        i = tid - b * N
        best = wp.vec2(wp.inf, -1.0)
        if flags[i] == 0:
            j0 = i / S0
            v0 = b * per
            while v0 < wp.min(b * per + per, M):
                l0 = low[v0 * P + j0]
                if l0 >= 0:
                    f = frac[v0 * P + j0]
                    at = i + (l0 - j0) * S0
                    for q in range(MM):
                        k = v0 * MM + q
                        if (bits[(k / 32) * N + i] >> (k & 31)) & 1 != 0:
                            s = pass_in[q * N + at]
                            if f > 0.0:
                                s = lerp_pair(s, pass_in[q * N + at + S0], f)
                            if s[1] > 0.0:
                                z = value_of(s)
                                if z < best[0]:
                                    best = wp.vec2(z, float(k))
                v0 = v0 + 1
        partial_out[tid] = best

    return lab_node, combine_kernel(N), lab_pass2, lab_pass1, lab_pass12, lab_last


def build_tile_kernel(M: int, N: int, strides: tuple, points: int, tile: tuple, halo: tuple):
    """Kernel `lab_tile`, one block per tile of B0 × B1 × B2 nodes, one step in one launch: V on the
    tile's region (the tile and `halo` = (cells below, cells above) of every axis) into shared
    memory, the axis-2 pass and the axis-1 pass into shared memory, then a thread per node takes
    the axis-0 lerps of its 125 inputs from there. Every phase is a loop of the block's lanes over
    its entries (the CPU runs one lane per block, which then does them all)."""
    S0, S1 = strides[0], strides[1]
    P = points
    MM = M * M
    B0, B1, B2 = tile
    LO, HI = halo
    R0, R1, R2 = B0 + LO + HI, B1 + LO + HI, B2 + LO + HI
    SIZE_S = R0 * R1 * R2
    SIZE_A = M * R0 * R1 * B2
    SIZE_B = MM * R0 * B1 * B2
    NODES = B0 * B1 * B2
    TILES1, TILES2 = P // B1, P // B2

    @wp.kernel
    def lab_tile(value_in: wp.array(dtype=float), low: wp.array(dtype=wp.int32), frac: wp.array(dtype=float),
                 bits: wp.array(dtype=wp.int32), flags: wp.array(dtype=wp.int32), t: float,
                 value_out: wp.array(dtype=float), policy_out: wp.array(dtype=wp.int32)):
        block, lane = wp.tid()
        lanes = wp.block_dim()
        o0 = (block / (TILES1 * TILES2)) * B0
        o1 = ((block / TILES2) % TILES1) * B1
        o2 = (block % TILES2) * B2
        # V on the region: (value, 1), or (0, 0) where it holds none or lies off the grid.
        region = wp.tile_zeros(shape=SIZE_S, dtype=wp.vec2, storage="shared")
        for r in range((SIZE_S + lanes - 1) / lanes):
            e = r * lanes + lane
            g0 = o0 - LO + e / (R1 * R2)
            g1 = o1 - LO + (e / R2) % R1
            g2 = o2 - LO + e % R2
            cell = wp.vec2(0.0, 0.0)
            if e < SIZE_S and g0 >= 0 and g0 < P and g1 >= 0 and g1 < P and g2 >= 0 and g2 < P:
                z = value_in[g0 * S0 + g1 * S1 + g2]
                if z < wp.inf:
                    cell = wp.vec2(z, 1.0)
            wp.tile_scatter_masked(region, e, cell, e < SIZE_S)
        # Along axis 2, for each of its values: [((v2 · R0 + r0) · R1 + r1) · B2 + c2].
        along2 = wp.tile_zeros(shape=SIZE_A, dtype=wp.vec2, storage="shared")
        for r in range((SIZE_A + lanes - 1) / lanes):
            e = r * lanes + lane
            out = wp.vec2(0.0, -1.0)
            if e < SIZE_A:
                c2 = e % B2
                row = e / B2  # (v2 · R0 + r0) · R1 + r1
                v2 = row / (R0 * R1)
                l2 = low[(2 * M + v2) * P + o2 + c2]
                if l2 >= 0:
                    at = (row - v2 * R0 * R1) * R2 + l2 - (o2 - LO)
                    out = wp.tile_extract(region, at)
                    f = frac[(2 * M + v2) * P + o2 + c2]
                    if f > 0.0:
                        out = lerp_pair(out, wp.tile_extract(region, at + 1), f)
            wp.tile_scatter_masked(along2, e, out, e < SIZE_A)
        # Along axis 1, for each (v1, v2): [(((v1 · M + v2) · R0 + r0) · B1 + c1) · B2 + c2].
        along1 = wp.tile_zeros(shape=SIZE_B, dtype=wp.vec2, storage="shared")
        for r in range((SIZE_B + lanes - 1) / lanes):
            e = r * lanes + lane
            out = wp.vec2(0.0, -1.0)
            if e < SIZE_B:
                c2 = e % B2
                c1 = (e / B2) % B1
                rest = e / (B1 * B2)  # (v1 · M + v2) · R0 + r0
                r0 = rest % R0
                q = rest / R0
                v1 = q / M
                v2 = q - v1 * M
                l1 = low[(M + v1) * P + o1 + c1]
                if l1 >= 0:
                    at = ((v2 * R0 + r0) * R1 + l1 - (o1 - LO)) * B2 + c2
                    out = wp.tile_extract(along2, at)
                    f = frac[(M + v1) * P + o1 + c1]
                    if f > 0.0:
                        out = lerp_pair(out, wp.tile_extract(along2, at + B2), f)
            wp.tile_scatter_masked(along1, e, out, e < SIZE_B)
        # A thread per node: the axis-0 lerp of each input, the best, stored.
        for r in range((NODES + lanes - 1) / lanes):
            e = r * lanes + lane
            if e < NODES:
                c0 = e / (B1 * B2)
                c1 = (e / B2) % B1
                c2 = e % B2
                i = (o0 + c0) * S0 + (o1 + c1) * S1 + o2 + c2
                best = wp.vec2(wp.inf, -1.0)
                if flags[i] == 0:
                    word_at = int(-1)
                    word = int(0)
                    for v0 in range(M):
                        l0 = low[v0 * P + o0 + c0]
                        if l0 >= 0:
                            f = frac[v0 * P + o0 + c0]
                            base = (l0 - (o0 - LO)) * B1 * B2 + c1 * B2 + c2
                            for q in range(MM):
                                k = v0 * MM + q
                                if k / 32 != word_at:
                                    word_at = k / 32
                                    word = bits[word_at * N + i]
                                if (word >> (k & 31)) & 1 != 0:
                                    s = wp.tile_extract(along1, q * R0 * B1 * B2 + base)
                                    if f > 0.0:
                                        s = lerp_pair(s, wp.tile_extract(along1, q * R0 * B1 * B2 + base + B1 * B2), f)
                                    if s[1] > 0.0:
                                        z = s[0]
                                        if s[1] != 1.0:
                                            z = s[0] / s[1]
                                        if z < best[0]:
                                            best = wp.vec2(z, float(k))
                if flags[i] == 1:
                    value_out[i] = wp.inf
                    policy_out[i] = -1
                elif flags[i] == 2:
                    value_out[i] = t
                    policy_out[i] = -1
                elif best[1] < 0.0:
                    value_out[i] = DEAD_END
                    policy_out[i] = -1
                else:
                    value_out[i] = best[0]
                    policy_out[i] = int(best[1])

    return lab_tile, NODES, 8 * (SIZE_S + SIZE_A + SIZE_B)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--launches", type=int, default=50, help="steps a timed replay (CUDA) or run (CPU)")
    ap.add_argument("--step", type=int, default=30, help="t of the step taken (V(·, t + 1) from the engine)")
    ap.add_argument("--only", default="engine_stencil,node,split,passes,passes_split,fused,fused_split,tile")
    ap.add_argument("--tiles", default="4x8x8,4x4x8,8x4x8", help="tile shapes (nodes per axis) of the tile variant")
    args = ap.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    device = wp.get_device(args.device)
    problem = gbe.load_scene(SCENE)
    grid = problem.grid
    inputs = np.asarray(problem.inputs, dtype=np.float64)
    values = [np.unique(inputs[:, a]) for a in range(3)]
    M = len(values[0])
    order = np.stack(np.meshgrid(*values, indexing="ij"), axis=-1).reshape(-1, 3)
    if inputs.shape[0] != M**3 or not np.array_equal(order, inputs):
        print(f"{SCENE}: the inputs are not the product grid this lab assumes", file=sys.stderr)
        return 2
    points = int(grid.points[0])
    N = int(np.prod(grid.points))
    strides = (int(grid.points[1] * grid.points[2]), int(grid.points[2]))

    engine = engine_step(problem, device, args.step, args.repeats)
    v_next = engine["v_next"]

    low, frac = axis_tables(problem, values)
    flags, bits = step_inputs(problem, args.step)
    arr = lambda a, dtype: wp.array(np.ascontiguousarray(a).reshape(-1), dtype=dtype, device=device)
    value_in = arr(v_next.astype(np.float32), float)
    low_d, frac_d = arr(low, wp.int32), arr(frac, float)
    bits_d, flags_d = arr(bits, wp.int32), arr(flags, wp.int32)
    lab_node, lab_combine, lab_pass2, lab_pass1, lab_pass12, lab_last = build_kernels(M, N, strides, points)
    partial = wp.empty(M * N, dtype=wp.vec2, device=device)
    second = wp.empty(M * N, dtype=wp.vec2, device=device)
    first = wp.empty(M * M * N, dtype=wp.vec2, device=device)
    value_out = wp.empty(N, dtype=float, device=device)
    policy_out = wp.empty(N, dtype=wp.int32, device=device)
    t = float(args.step)

    low_cells = np.where(low >= 0, low - np.arange(points), 0)
    up_cells = np.where((low >= 0) & (frac > 0), low + 1 - np.arange(points), 0)
    halo = (int(max(0, -low_cells.min())), int(max(0, up_cells.max())))
    tile_kernels = {}
    for shape in args.tiles.split(","):
        tile = tuple(int(b) for b in shape.split("x"))
        if any(points % b for b in tile):
            continue
        tile_kernels["tile" + shape] = build_tile_kernel(M, N, strides, points, tile, halo)
    variants = []
    for variant in args.only.split(","):
        if variant != "engine_stencil":
            variants += sorted(tile_kernels) if variant == "tile" else [variant]

    def step(variant: str):
        if variant.startswith("tile"):
            kernel, threads, _ = tile_kernels[variant]
            wp.launch_tiled(kernel, dim=[points**3 // threads], inputs=[value_in, low_d, frac_d, bits_d, flags_d, t,
                            value_out, policy_out], block_dim=threads, device=device)
            return
        blocks = M if variant.endswith("split") else 1
        per = 1 if blocks == M else M
        if variant.startswith("fused"):
            wp.launch(lab_pass12, dim=M * M * N, inputs=[value_in, low_d, frac_d, first], device=device)
        elif variant.startswith("passes"):
            wp.launch(lab_pass2, dim=M * N, inputs=[value_in, low_d, frac_d, second], device=device)
            wp.launch(lab_pass1, dim=M * M * N, inputs=[second, low_d, frac_d, first], device=device)
        if variant.startswith(("fused", "passes")):
            wp.launch(lab_last, dim=blocks * N, inputs=[first, low_d, frac_d, bits_d, flags_d, t, per, partial],
                      device=device)
        else:
            wp.launch(lab_node, dim=blocks * N, inputs=[value_in, low_d, frac_d, bits_d, flags_d, t, per, partial],
                      device=device)
        wp.launch(lab_combine, dim=N, inputs=[partial, blocks, flags_d, t, value_out, policy_out], device=device)

    print(json.dumps({"device": device.name, "warp": wp.__version__, "nodes": N, "inputs": M**3, "step": args.step,
                      "engine_step_us": round(engine["step_us"], 2), "engine_plan": engine["plan"]}))
    if "engine_stencil" in args.only.split(","):  # the engine's own CPU stencil and block passes, on this device
        engine_plans(problem, device, args.step, args.repeats, engine, {"engine_stencil": {"interpolation": "stencil"},
                                                                        **_passes_plans("engine")})
        moving = gbe.load_scene(SCENE.with_name("point_mass_moving.toml"))
        default = engine_step(moving, device, args.step, args.repeats)
        print(json.dumps({"variant": "moving_engine", "step_us": round(default["step_us"], 2), "plan": default["plan"]}))
        engine_plans(moving, device, args.step, args.repeats, default,
                     {"moving_engine_stencil": {"interpolation": "stencil"},
                      **_passes_plans("moving_engine")})
    time_and_check(device, variants, step, value_out, policy_out, engine,
                   lambda got: (flags == 0) & (got < DEAD_END), args.launches, args.repeats,
                   lambda v: {"shared_bytes": tile_kernels[v][2], "halo": halo} if v in tile_kernels else {})
    return 0


def _passes_plans(prefix: str) -> dict:
    """The engine's block passes: its default on this device (by levels, the minimising pass split
    on a GPU), unsplit, split in 5 (the lab's passes_split), and the tree of launches."""
    return {f"{prefix}_passes": {"interpolation": "passes"},
            f"{prefix}_passes_unsplit": {"interpolation": "passes", "input_blocks": 1},
            f"{prefix}_passes_split5": {"interpolation": "passes", "input_blocks": 5},
            f"{prefix}_passes_tree": {"interpolation": "passes", "pass_levels": False}}


if __name__ == "__main__":
    sys.exit(main())
