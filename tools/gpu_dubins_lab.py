#!/usr/bin/env python3
"""Which kernel structure a GPU Dubins step wants (issue 16, item 2): the engine's step against
small hand-written kernels of the same step, on the same V, in one process.

Dubins (scenes/dubins.toml: 60³ nodes, 100 steering inputs, 15 circles, min time) takes about
90 µs a step on an H100/H200 (BENCHMARKS.md, runs 4–6) for 21.6·10⁶ (node, input) pairs. Its
structure: the next (x1, x2) depends on the node alone (x and its heading), so its cell and
weights — and the obstacle test (hoisted) — are the node's, for all 100 inputs; only the next
heading depends on the input. So a node reads V on at most two heading layers an input, each a
bilinear blend over the same four (x1, x2) cells. Variants:

    node     one thread per node, both layers' four corners read for each input
    cached   one thread per node, inputs in index order (the heading's cell never goes back):
             a layer's blend is kept while the next input reads it again (the engine's layer
             cache without its plan)
    split5, split10   `cached` over blocks of 20 or 10 inputs, one thread per (block, node), then a
             combine (5× or 10× the threads)
    quads    one thread per node over its heading's input runs (inputs sharing the next heading's
             cell; V between two layers is monotone in the weight, so a run's best is one of its
             ends), each layer's four corners read four layers at a time — the heading is the
             fastest axis, so a corner's consecutive layers are one 16-byte load — and the
             corners' sums as selects: what a step with ~1/6 of the engine's instructions a node
             would look like (BENCHMARKS.md run 17). A run's tie goes to its first input (the
             engine walks back to the lowest input of equal value), so argmins may differ on ties.

Every variant reads the same tables (each node's (x1, x2) cells and weights, each (input,
heading)'s layer cells and weight, located as the engine does but computed here in float32 NumPy:
a cell may differ from the card's at a boundary) and the same node flags, and gives V(·, t) and
the argmin of one step from the engine's own V(·, t + 1), checked against the engine's V(·, t).

    python3 tools/gpu_dubins_lab.py [--device cuda:0] [--repeats 5] [--launches 50] [--step 25]

Prints one JSON line per variant (tools/kernel_lab.py). Imports numpy, warp and gbe_warp only."""

from __future__ import annotations

import argparse
import functools
import json
import sys
from pathlib import Path

import numpy as np
import warp as wp

import gbe_warp as gbe
from kernel_lab import DEAD_END, combine_kernel, engine_plans, engine_step, time_and_check

wp.set_module_options({"enable_backward": False})  # forward kernels only: half the compile

SCENE = Path(__file__).resolve().parent.parent / "scenes" / "dubins.toml"
SNAP = 1.0e-4  # kernels/types.py
#: CUDA launch bounds of `quads` (256 threads, blocks an SM): as the engine's runs step (kernels/step.py).
QUAD_BOUNDS = None


def locate(s: np.ndarray, last: int, periodic: bool):
    """kernels/interpolation.py's `locate` on scaled coordinates s (float32): (low, high, frac)."""
    s = s.astype(np.float32)
    low = np.floor(s).astype(np.int64)
    f = (s - low.astype(np.float32)).astype(np.float32)
    up = f > 1.0 - SNAP
    f[(f < SNAP) | up] = 0.0
    low[up] += 1
    if periodic:
        p = last + 1
        low = np.where(low >= p, low - p, low)
        low = np.where(low < 0, low + p, low)
        return low.astype(np.int32), ((low + 1) % p).astype(np.int32), f
    f = np.where(low < 0, np.float32(0.0), f)
    low = np.maximum(low, 0)
    f = np.where(low >= last, np.float32(1.0), f)
    low = np.minimum(low, last - 1)
    return low.astype(np.int32), (low + 1).astype(np.int32), f


def tables(problem):
    """Per (heading j, x-index i): the x1 and x2 cells and weights of the next state (clamped
    walls); per (input k, heading j): the next heading's two layers and weight (periodic)."""
    grid = problem.grid
    P = int(grid.points[0])
    v, wheelbase = (np.float32(p) for p in problem.dynamics.params)
    axis = [np.float32(grid.lower[a]) + np.arange(P, dtype=np.float32) * np.float32(grid.spacing[a]) for a in range(3)]
    heading = axis[2]
    cells = []
    for a, move in ((0, np.cos(heading).astype(np.float32)), (1, np.sin(heading).astype(np.float32))):
        y = np.clip(axis[a][None, :] + v * move[:, None], np.float32(grid.lower[a]), np.float32(grid.upper[a]))
        s = (y - np.float32(grid.lower[a])) * np.float32(1.0 / grid.spacing[a])
        low, _, f = locate(s, P - 1, False)
        cells.append((low, f))  # [j, i]
    u = np.asarray(problem.inputs, dtype=np.float32)[:, 0]
    turn = (v / wheelbase * np.tan(u)).astype(np.float32)
    period = np.float32(grid.upper[2] - grid.lower[2])
    y = heading[None, :] + turn[:, None]
    r = y - np.float32(grid.lower[2])
    r = r - period * np.floor(r / period)
    r = np.where(r >= period, r - period, r).astype(np.float32)
    s = r * np.float32(1.0 / grid.spacing[2])
    layer_low, layer_high, layer_f = locate(s, P - 1, True)  # [k, j]
    return cells, (layer_low, layer_high, layer_f)


def run_tables(layer_low, layer_high, layer_f):
    """Per heading j, the inputs in runs sharing the next heading's cell (inputs in increasing
    order): `counts[j]`, and per (run r, heading j) at r·P + j the run's first and last input, its
    two layers and the weights of its ends."""
    K, P = layer_low.shape
    runs = [[] for _ in range(P)]
    for j in range(P):
        for k in range(K):
            if runs[j] and runs[j][-1][2] == layer_low[k, j] and runs[j][-1][3] == layer_high[k, j]:
                runs[j][-1][1] = k
            else:
                runs[j].append([k, k, int(layer_low[k, j]), int(layer_high[k, j])])
    R = max(len(r) for r in runs)
    inputs = np.zeros((R, P, 2), np.int32)
    layers = np.zeros((R, P, 2), np.int32)
    weights = np.zeros((R, P, 2), np.float32)
    for j in range(P):
        for r, (k0, k1, lo, hi) in enumerate(runs[j]):
            inputs[r, j], layers[r, j], weights[r, j] = (k0, k1), (lo, hi), (layer_f[k0, j], layer_f[k1, j])
    return np.array([len(r) for r in runs], np.int32), inputs, layers, weights


def flags_of(problem, t: int):
    """0: search the inputs; 1: inside an obstacle at t (no value); 2: in the target (V = t);
    3: the next (x1, x2) — every input's — inside an obstacle at t + 1 (a dead end)."""
    grid = problem.grid
    P = int(grid.points[0])
    axis = [np.float32(grid.lower[a]) + np.arange(P, dtype=np.float32) * np.float32(grid.spacing[a]) for a in range(3)]
    nodes = np.stack(np.meshgrid(*axis, indexing="ij"), axis=-1).reshape(-1, 3)
    v = np.float32(problem.dynamics.params[0])
    nxt = nodes.copy()
    nxt[:, 0] = np.clip(nodes[:, 0] + v * np.cos(nodes[:, 2]).astype(np.float32), grid.lower[0], grid.upper[0])
    nxt[:, 1] = np.clip(nodes[:, 1] + v * np.sin(nodes[:, 2]).astype(np.float32), grid.lower[1], grid.upper[1])
    flags = np.zeros(len(nodes), dtype=np.int32)
    flags[problem.obstacles.contains(nxt.astype(np.float64), t + 1)] = 3
    flags[problem.target.contains(nodes, t)] = 2
    flags[problem.obstacles.contains(nodes, t)] = 1
    return flags


def build_kernels(P: int, K: int):
    N = P * P * P

    @wp.func
    def next_cell(cell_low: wp.array(dtype=wp.int32), cell_f: wp.array(dtype=float), i: int) -> wp.vec4:
        """Node i's next (x1, x2) cell: (low x1, low x2, x1 weight, x2 weight), from its heading's tables."""
        ix = i / (P * P)
        iy = (i / P) % P
        j = i % P
        return wp.vec4(float(cell_low[j * P + ix]), float(cell_low[(P + j) * P + iy]), cell_f[j * P + ix],
                       cell_f[(P + j) * P + iy])

    @wp.func
    def layer(value_in: wp.array(dtype=float), base: int, c: int, fx: float, fy: float) -> wp.vec2:
        """(Σ w·v, Σ w) of the four (x1, x2) corners on heading layer c, zero weights skipped and
        corners without a value left out; `base` = the low corner's index at layer 0."""
        total = float(0.0)
        weight = float(0.0)
        for corner in range(4):
            w = float(1.0)
            at = base + c
            if corner & 2:
                w = w * fx
                at = at + P * P
            else:
                w = w * (1.0 - fx)
            if corner & 1:
                w = w * fy
                at = at + P
            else:
                w = w * (1.0 - fy)
            if w > 0.0:
                z = value_in[at]
                if z < wp.inf:
                    total = total + w * z
                    weight = weight + w
        return wp.vec2(total, weight)

    @wp.func
    def between(lo: wp.vec2, hi: wp.vec2, f: float) -> float:
        """V between two layers' sums at weight f, renormalised; +inf where no corner holds a value."""
        total = lo[0]
        weight = lo[1]
        if f > 0.0:
            total = (1.0 - f) * lo[0] + f * hi[0]
            weight = (1.0 - f) * lo[1] + f * hi[1]
        if weight <= 0.0:
            return wp.inf
        if weight == 1.0:
            return total
        return total / weight

    @wp.kernel
    def lab_inputs(value_in: wp.array(dtype=float), cell_low: wp.array(dtype=wp.int32), cell_f: wp.array(dtype=float),
                   layer_low: wp.array(dtype=wp.int32), layer_high: wp.array(dtype=wp.int32),
                   layer_f: wp.array(dtype=float), flags: wp.array(dtype=wp.int32), per: int, cache: int,
                   partial_out: wp.array(dtype=wp.vec2)):
        """One thread per (block b of `per` inputs, node); `cache`: keep the layers read last."""
        tid = wp.tid()
        b = tid / N
        i = tid - b * N
        best = wp.vec2(wp.inf, -1.0)
        if flags[i] == 0:
            cell = next_cell(cell_low, cell_f, i)
            j = i % P
            fx = cell[2]
            fy = cell[3]
            base = (int(cell[0]) * P + int(cell[1])) * P
            at_lo = int(-1)
            at_hi = int(-1)
            lo = wp.vec2()
            hi = wp.vec2()
            for k in range(b * per, wp.min(b * per + per, K)):
                c_lo = layer_low[k * P + j]
                c_hi = layer_high[k * P + j]
                f = layer_f[k * P + j]
                if cache == 0 or c_lo != at_lo:
                    if cache != 0 and c_lo == at_hi:
                        lo = hi
                    else:
                        lo = layer(value_in, base, c_lo, fx, fy)
                    at_lo = c_lo
                if f > 0.0 and (cache == 0 or c_hi != at_hi):
                    hi = layer(value_in, base, c_hi, fx, fy)
                    at_hi = c_hi
                z = between(lo, hi, f)
                if z < best[0]:
                    best = wp.vec2(z, float(k))
        partial_out[tid] = best

    @wp.func
    def corner(total_weight: wp.vec2, w: float, z: float) -> wp.vec2:
        """`layer`'s per-corner step without a branch: a corner counts when weighted and a value."""
        ok = w > 0.0 and z < wp.inf
        return wp.vec2(total_weight[0] + wp.where(ok, w * z, 0.0), total_weight[1] + wp.where(ok, w, 0.0))

    @functools.cache
    def quads_kernel(bounds):
        """`lab_quads` compiled under CUDA launch `bounds` (None: none)."""

        @wp.kernel(module="unique", enable_backward=False, **({"launch_bounds": bounds} if bounds else {}))
        def lab_quads(value4: wp.array(dtype=wp.vec4), cell_low: wp.array(dtype=wp.int32),
                      cell_f: wp.array(dtype=float), run_counts: wp.array(dtype=wp.int32),
                      run_inputs: wp.array(dtype=wp.vec2i), run_layers: wp.array(dtype=wp.vec2i),
                      run_weights: wp.array(dtype=wp.vec2), flags: wp.array(dtype=wp.int32),
                      partial_out: wp.array(dtype=wp.vec2)):
            i = wp.tid()
            best = wp.vec2(wp.inf, -1.0)
            if flags[i] == 0:
                cell = next_cell(cell_low, cell_f, i)
                j = i % P
                fx = cell[2]
                fy = cell[3]
                w00 = (1.0 - fx) * (1.0 - fy)
                w01 = (1.0 - fx) * fy
                w10 = fx * (1.0 - fy)
                w11 = fx * fy
                quad00 = (int(cell[0]) * P + int(cell[1])) * (P / 4)  # P % 4 == 0
                # The layer sums of the quad of layers at_q: read with four 16-byte loads, one a corner.
                at_q = int(-1)
                s0 = wp.vec2()
                s1 = wp.vec2()
                s2 = wp.vec2()
                s3 = wp.vec2()
                at_hi = int(-1)
                hi = wp.vec2()
                for r in range(run_counts[j]):
                    ks = run_inputs[r * P + j]
                    cs = run_layers[r * P + j]
                    fs = run_weights[r * P + j]
                    lo = hi
                    for side in range(2):
                        c = cs[side]
                        # side 0: the first run only (later runs start on the last one's high layer)
                        if (side == 0 and c != at_hi) or (side == 1 and fs[1] > 0.0):
                            if c / 4 != at_q:
                                at_q = c / 4
                                q00 = value4[quad00 + at_q]
                                q01 = value4[quad00 + P / 4 + at_q]
                                q10 = value4[quad00 + P * P / 4 + at_q]
                                q11 = value4[quad00 + P * P / 4 + P / 4 + at_q]
                                s0 = corner(corner(corner(corner(wp.vec2(), w00, q00[0]), w01, q01[0]), w10, q10[0]), w11, q11[0])
                                s1 = corner(corner(corner(corner(wp.vec2(), w00, q00[1]), w01, q01[1]), w10, q10[1]), w11, q11[1])
                                s2 = corner(corner(corner(corner(wp.vec2(), w00, q00[2]), w01, q01[2]), w10, q10[2]), w11, q11[2])
                                s3 = corner(corner(corner(corner(wp.vec2(), w00, q00[3]), w01, q01[3]), w10, q10[3]), w11, q11[3])
                            lane = c % 4
                            layer = s3
                            if lane == 0:
                                layer = s0
                            elif lane == 1:
                                layer = s1
                            elif lane == 2:
                                layer = s2
                            if side == 0:
                                lo = layer
                            else:
                                hi = layer
                    if fs[1] > 0.0:
                        at_hi = cs[1]
                    else:
                        hi = wp.vec2(0.0, 0.0)
                        at_hi = -1
                    z_first = between(lo, hi, fs[0])
                    z_last = between(lo, hi, fs[1])
                    if z_first <= z_last:
                        if z_first < best[0]:
                            best = wp.vec2(z_first, float(ks[0]))
                    elif z_last < best[0]:
                        best = wp.vec2(z_last, float(ks[1]))
            partial_out[i] = best
        return lab_quads

    return lab_inputs, combine_kernel(N), quads_kernel


VARIANTS = {"node": (1, 0), "cached": (1, 1), "split5": (5, 1), "split10": (10, 1)}  # (blocks, cache)
#: `quads` under CUDA launch bounds (256 threads, blocks an SM; None: none): ~128 registers without.
QUADS = {"quads": (256, 4), "quads5": (256, 5), "quads_free": None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda:0")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--launches", type=int, default=50, help="steps a timed replay (CUDA) or run (CPU)")
    ap.add_argument("--step", type=int, default=25, help="t of the step taken (V(·, t + 1) from the engine)")
    ap.add_argument("--only", default=",".join([*VARIANTS, *QUADS]))
    args = ap.parse_args(argv)
    wp.config.quiet = True
    wp.init()
    device = wp.get_device(args.device)
    problem = gbe.load_scene(SCENE)
    P, K = int(problem.grid.points[0]), int(problem.input_count)
    u = np.asarray(problem.inputs)[:, 0]
    if len(set(problem.grid.points)) != 1 or np.any(np.diff(u) <= 0):
        print(f"{SCENE}: this lab takes a cubic grid and inputs in increasing order", file=sys.stderr)
        return 2
    engine = engine_step(problem, device, args.step, args.repeats)
    (x_cells, y_cells), (layer_low, layer_high, layer_f) = tables(problem)
    flags = flags_of(problem, args.step)
    arr = lambda a, dtype: wp.array(np.ascontiguousarray(a).reshape(-1), dtype=dtype, device=device)
    value_in = arr(engine["v_next"].astype(np.float32), float)
    cell_low = arr(np.stack([x_cells[0], y_cells[0]]), wp.int32)
    cell_f = arr(np.stack([x_cells[1], y_cells[1]]), float)
    lows, highs, fracs = arr(layer_low, wp.int32), arr(layer_high, wp.int32), arr(layer_f, float)
    flags_d = arr(flags, wp.int32)
    if P % 4:
        print(f"{SCENE}: this lab's quads take a multiple of 4 points an axis", file=sys.stderr)
        return 2
    lab_inputs, lab_combine, quads_kernel = build_kernels(P, K)
    counts, run_inputs, run_layers, run_weights = run_tables(layer_low, layer_high, layer_f)
    value4 = wp.array(ptr=value_in.ptr, dtype=wp.vec4, shape=(P**3 // 4,), device=device)  # a view of value_in
    counts_d = arr(counts, wp.int32)
    inputs_d = wp.array(run_inputs.reshape(-1, 2), dtype=wp.vec2i, device=device)
    layers_d = wp.array(run_layers.reshape(-1, 2), dtype=wp.vec2i, device=device)
    weights_d = wp.array(run_weights.reshape(-1, 2), dtype=wp.vec2, device=device)
    N = P**3
    partial = wp.empty(max(b for b, _ in VARIANTS.values()) * N, dtype=wp.vec2, device=device)
    value_out = wp.empty(N, dtype=float, device=device)
    policy_out = wp.empty(N, dtype=wp.int32, device=device)
    t = float(args.step)

    def step(variant: str):
        if variant in QUADS:
            wp.launch(quads_kernel(QUADS[variant]), dim=N, inputs=[value4, cell_low, cell_f, counts_d, inputs_d, layers_d, weights_d,
                                                flags_d, partial], device=device)
            wp.launch(lab_combine, dim=N, inputs=[partial, 1, flags_d, t, value_out, policy_out], device=device)
            return
        blocks, cache = VARIANTS[variant]
        per = (K + blocks - 1) // blocks
        wp.launch(lab_inputs, dim=blocks * N, inputs=[value_in, cell_low, cell_f, lows, highs, fracs, flags_d, per,
                                                      cache, partial], device=device)
        wp.launch(lab_combine, dim=N, inputs=[partial, blocks, flags_d, t, value_out, policy_out], device=device)

    print(json.dumps({"device": device.name, "warp": wp.__version__, "nodes": N, "inputs": K, "step": args.step,
                      "engine_step_us": round(engine["step_us"], 2), "engine_plan": engine["plan"]}))
    # The engine's own split step (its runs in input blocks, a combine) at the lab's split5's block count.
    engine_plans(problem, device, args.step, args.repeats, engine,
                 {f"engine_split{b}": {"input_blocks": b} for b in (3, 5)})
    time_and_check(device, args.only.split(","), step, value_out, policy_out, engine,
                   lambda got: (flags == 0) & (got < DEAD_END), args.launches, args.repeats)
    return 0


if __name__ == "__main__":
    sys.exit(main())
