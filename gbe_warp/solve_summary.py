"""The lines `gbe-warp solve` prints at the end of a solve: the problem, the plan, the memory, the
times, V(·, 0)'s figures and each rollout's outcome — and those figures per slab, merged, when
the result stays on the ranks."""

from __future__ import annotations

from pathlib import Path

from .errors import format_bytes
from .kernels.status import RAN_HORIZON


def value_stats(problem, value, converged) -> dict:
    """The figures of the summary's V(.,0) line, over `value` (the grid, or one slab of it):
    the range and count of the nodes that hold a value (below the cap for min_time), the
    nodes, and how many have V < 0 and V <= 0 — sums and extremes, so slabs' figures merge."""
    import numpy as np

    v = np.asarray(value, dtype=np.float64)
    held = v < problem.horizon if problem.objective.kind == "min_time" and not converged else np.isfinite(v)
    count = int(np.count_nonzero(held))
    return {"low": float(v[held].min()) if count else None, "high": float(v[held].max()) if count else None,
            "count": count, "size": int(v.size), "negative": int(np.count_nonzero(v < 0)),
            "non_positive": int(np.count_nonzero(v <= 0))}


def merged_stats(parts: list[dict]) -> dict:
    """`value_stats` of the whole grid from those of its slabs."""
    lows = [p["low"] for p in parts if p["count"]]
    highs = [p["high"] for p in parts if p["count"]]
    out = {key: sum(p[key] for p in parts) for key in ("count", "size", "negative", "non_positive")}
    return {"low": min(lows) if lows else None, "high": max(highs) if highs else None, **out}


def summary(problem, solution, trajectories, scene_path: Path, out: Path, timings: dict,
            stats: dict | None = None) -> str:
    """The few lines `gbe-warp solve` prints at the end (`stats`: value_stats of V(.,0), when
    the solution holds one slab of it)."""

    g = problem.grid
    axes = []
    for k in range(g.ndim):
        close = ")" if g.periodic[k] else "]"
        tag = " periodic" if g.periodic[k] else (" clamped" if g.clamped[k] else "")
        axes.append(f"[{_num(g.lower[k])}, {_num(g.upper[k])}{close}{tag}")
    shape = "x".join(str(p) for p in g.points)
    converged = solution.converged
    steps = (f"converged in {converged['steps']:,} steps (max {converged['max_steps']:,})" if converged
             else f"horizon {problem.horizon}")
    lines = [f"{problem.name or scene_path.stem}: {problem.objective.kind}, model {problem.dynamics.name}, "
             f"{steps}  ({scene_path})"]
    lines.append(f"  grid     {shape} = {g.size:,} nodes on " + " x ".join(axes))
    lines.append(f"  inputs   {problem.input_count:,} ({problem.input_dim}-D)")
    threads = solution.timings.get("threads", 1)
    lines.append(f"  device   {solution.device}" + (f" ({threads} threads)" if threads > 1 else ""))
    ranks = solution.timings.get("ranks", 1)
    if ranks > 1:
        behind, ahead = solution.timings["halo_layers"]
        halo = max(solution.timings["halo_bytes_per_step"])
        lines.append(f"  ranks    {ranks} MPI ranks, a slab of axis 0 each; halo {behind} + {ahead} layers, at most "
                     f"{format_bytes(halo)} a step per rank, exchange {solution.timings['exchange_s']:.2f} s")
    lines.append(f"  plan     {solution.plan.describe()}")
    memory = solution.memory
    kept = "V for every t" if memory.keep_values else ("the policy for every t" if memory.keep_policy else "V(.,0)")
    from .memory import host_copy_bytes

    per_rank = " per rank" if ranks > 1 else ""
    where = ("the result stays on the slabs" if stats is not None else
             f"{format_bytes(host_copy_bytes(problem))} more on the host for the result")
    lines.append(f"  memory   {format_bytes(memory.device_bytes)} planned{per_rank} on {solution.device}, keeping {kept}; "
                 f"{where}")
    t = solution.timings
    lines.append(f"  time     {timings['solve_s']:.2f} s (compile {t.get('compile_s', 0):.2f} s, sweep "
                 f"{t.get('sweep_s', 0):.2f} s = {1000 * t.get('step_s', 0):.1f} ms/step), rollouts "
                 f"{timings['rollout_s']:.2f} s")
    v = value_stats(problem, solution.value(0), converged) if stats is None else stats
    if problem.objective.kind == "min_time" and converged:
        lines.append(f"  V(.,0)   {_num(v['low']) if v['count'] else '-'} .. "
                     f"{_num(v['high']) if v['count'] else '-'} steps to the target on {v['count']:,} "
                     f"nodes; {v['size'] - v['count']:,} unreachable or infeasible (+inf)")
    elif problem.objective.kind == "min_time":
        T = problem.horizon
        if v["count"]:
            lines.append(f"  V(.,0)   {_num(v['low'])} .. {_num_down(v['high'])} steps to the target "
                         f"on {v['count']:,} nodes; {v['size'] - v['count']:,} at the cap {T} "
                         "(not reached in time, or infeasible)")
        else:
            lines.append(f"  V(.,0)   the target is reached from no node within {T} steps")
    else:
        if v["count"]:
            lines.append(f"  V(.,0)   {_num(v['low'])} .. {_num(v['high'])} on {v['count']:,} "
                         f"nodes; {v['size'] - v['count']:,} infeasible (+inf)")
        else:
            lines.append("  V(.,0)   +inf everywhere: no node has an admissible input sequence")
        if problem.objective.kind == "max":
            lines.append(f"           {v['negative']:,} nodes with V < 0 (in the invariant set)")
        if problem.objective.obstacles_are_levels:
            words = {"reach": "the target is reached by T", "avoid": "every obstacle is avoided until T",
                     "reach_avoid": "the target is reached by T, touching no obstacle"}[problem.objective.kind]
            against = " against every disturbance" if problem.disturbance is not None and \
                problem.disturbance.mode == "worst" else ""
            lines.append(f"           {v['non_positive']:,} nodes with V <= 0 ({words}{against})")
    for i, (start, tr) in enumerate(zip(problem.starts, trajectories)):
        where = "(" + ", ".join(_num(x) for x in start) + ")"
        if tr.reached_target:
            what = f"reached the target in {tr.steps} steps"
        elif tr.status == RAN_HORIZON and problem.objective.kind == "min_time":
            what = f"ran the horizon ({tr.steps} steps) without reaching the target"
        elif tr.status == RAN_HORIZON:
            end = "(" + ", ".join(_num(x) for x in tr.states[-1]) + ")"
            what = f"ran the horizon ({tr.steps} steps), ends at {end}"
            if problem.objective.kind == "max" and problem.keep_in:
                g = max(float(problem.keep_in.keep_in_value(tr.states[k], k)) for k in range(len(tr.states)))
                what += f"; max_t g_t = {_num(g)} ({'inside' if g < 0 else 'leaves'} the keep-in sets)"
            if problem.objective.obstacles_are_levels and problem.obstacles:
                hit = [k for k in range(len(tr.states)) if problem.obstacles.contains(tr.states[k], k)]
                what += f"; enters an obstacle at step {hit[0]}" if hit else "; touches no obstacle"
        else:
            what = f"{tr.status_text} after {tr.steps} steps"
        lines.append(f"  rollout {i}  from {where}: {what}")
    lines.append(f"  wrote    {out}")
    return "\n".join(lines)


def _num(x: float) -> str:
    return f"{float(x):.4g}"


def _num_down(x: float) -> str:
    """Rounded down to 2 decimals, so 59.996 steps (interpolated) is not shown as the cap 60."""
    import math

    return _num(math.floor(float(x) * 100.0) / 100.0)
