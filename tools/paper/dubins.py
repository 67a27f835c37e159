"""Paper §6.2: the Dubins car reaching a square in minimum time around 15 random circles.

The scene is `scenes/dubins.toml` (60×60×60 grid on [−1,1]²×[0,2π), 100 steering inputs
in [−1, 1], v = 0.1, L = 1/6, min_time objective). The paper's obstacles are random and not
given, so ours differ and so do the step counts (the paper: 25, 18 and 10)."""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from . import scenes

PAPER_STARTS = ((-0.8, 1.0, -0.55 * math.pi), (0.275, 0.25, 0.75 * math.pi), (-0.2, 0.95, 0.5 * math.pi))
PAPER_STEPS = (25, 18, 10)


def fallback_problem():
    """The same problem built in Python (used only while the scene file is missing or invalid)."""
    import gbe_warp as gbe

    rng = np.random.default_rng(6)
    spheres = []
    while len(spheres) < 15:
        c = rng.uniform(-1.0, 1.0, 2)
        r = rng.uniform(0.05, 0.15)
        if any(np.linalg.norm(c - np.asarray(s[:2])) < r + 0.05 for s in PAPER_STARTS):
            continue
        spheres.append(gbe.Sphere(center=tuple(c), radius=r))
    return gbe.Problem(
        grid=gbe.Grid(lower=(-1.0, -1.0, 0.0), upper=(1.0, 1.0, 2 * math.pi), points=(60, 60, 60),
                      periodic=(False, False, True), clamped=(True, True, False)),
        inputs=gbe.input_grid([-1.0], [1.0], [100]),
        dynamics=gbe.dynamics.dubins(0.1, 1.0 / 6.0),
        objective=gbe.objectives.min_time(),
        horizon=50,
        obstacles=gbe.Region(spheres=tuple(spheres)),
        target=gbe.Region(boxes=(gbe.Box(lower=(0.5, -1.0), upper=(1.0, -0.5)),)),
        starts=PAPER_STARTS,
        name="dubins (built in Python)",
    )


def get_problem(quick: bool):
    try:
        problem, source = scenes.load("dubins"), "scenes/dubins.toml"
    except Exception as exc:  # noqa: BLE001 — any loader failure falls back, and the report says so
        problem, source = fallback_problem(), f"built in Python (scenes/dubins.toml not usable: {exc})"
    full = problem
    if quick:
        problem = scenes.reduced(problem, points=(30, 30, 30), input_points=(21,), horizon=40)
    return full, problem, source


def run(quick: bool, device: str = "cpu", log: Callable[[str], None] = print) -> dict:
    import gbe_warp as gbe

    full, problem, source = get_problem(quick)
    log(f"  dubins: grid {problem.grid.points}, {problem.input_count} inputs, T = {problem.horizon} ({source})")
    started = time.perf_counter()
    solution = gbe.solve(problem, device=device)
    solve_s = time.perf_counter() - started
    starts = problem.starts or PAPER_STARTS
    trajectories = []
    for i, tr in enumerate(solution.rollout(starts)):
        clearance = scenes.segment_clearance(tr.states, problem.obstacles)
        trajectories.append({
            "start": list(starts[i]), "steps": tr.steps, "status": tr.status_text, "reached": tr.reached_target,
            "states": tr.states.tolist(), "inputs": tr.inputs[:, 0].tolist(),
            "paper_steps": PAPER_STEPS[i] if i < len(PAPER_STEPS) else None,
            "clearance_at_steps": clearance["at_steps"], "clearance_along_segments": clearance["along_segments"],
        })
        log(f"    start {np.round(starts[i], 3).tolist()}: {tr.steps} steps, {tr.status_text}")
    return {
        "source": source,
        "quick": quick,
        "grid": list(problem.grid.points),
        "full_grid": list(full.grid.points),
        "inputs": problem.input_count,
        "full_inputs": full.input_count,
        "horizon": problem.horizon,
        "timings": solution.timings,
        "solve_s": solve_s,
        "obstacles": [{"center": list(s.center), "radius": s.radius} for s in problem.obstacles.spheres],
        "target": [{"lower": list(b.lower), "upper": list(b.upper)} for b in problem.target.boxes],
        "clamped": list(problem.grid.clamped),
        "trajectories": trajectories,
    }
