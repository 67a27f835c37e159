"""Paper §6.3: the 3-D point mass x(t+1) = x + u reaching a cube in minimum time around 35
random spheres, static (`scenes/point_mass.toml`) and moving (`scenes/point_mass_moving.toml`).

The paper: 40×40×40 grid on [−1,1]³, 5×5×5 inputs on [−0.05, 0.05]³, four trajectories (its
figure), and a GIF of the moving-obstacle case (not in the text). Its obstacles are random and
not given, so ours differ."""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from . import scenes

FALLBACK_STARTS = ((-0.8, 0.8, 0.8), (-0.8, -0.8, 0.8), (0.8, 0.8, -0.8), (-0.8, 0.8, -0.8))


def fallback_problem(moving: bool):
    """The same problem built in Python (used only while the scene file is missing or invalid)."""
    import gbe_warp as gbe

    rng = np.random.default_rng(63)
    spheres = []
    while len(spheres) < 35:
        c = rng.uniform(-1.0, 1.0, 3)
        r = rng.uniform(0.05, 0.15)
        if any(np.linalg.norm(c - np.asarray(s)) < r + 0.1 for s in FALLBACK_STARTS):
            continue
        v = tuple(rng.uniform(-0.01, 0.01, 3)) if moving else None
        spheres.append(gbe.Sphere(center=tuple(c), radius=r, velocity=v))
    return gbe.Problem(
        grid=gbe.Grid(lower=(-1.0,) * 3, upper=(1.0,) * 3, points=(40, 40, 40)),
        inputs=gbe.input_grid([-0.05] * 3, [0.05] * 3, [5] * 3),
        dynamics=gbe.dynamics.integrator(3),
        objective=gbe.objectives.min_time(),
        horizon=80,
        obstacles=gbe.Region(spheres=tuple(spheres)),
        target=gbe.Region(boxes=(gbe.Box(lower=(0.5, -1.0, -1.0), upper=(1.0, -0.5, -0.5)),)),
        starts=FALLBACK_STARTS,
        name="point mass (built in Python)",
    )


def get_problem(moving: bool, quick: bool):
    name = "point_mass_moving" if moving else "point_mass"
    try:
        problem, source = scenes.load(name), f"scenes/{name}.toml"
    except Exception as exc:  # noqa: BLE001 — any loader failure falls back, and the report says so
        problem, source = fallback_problem(moving), f"built in Python (scenes/{name}.toml not usable: {exc})"
    full = problem
    if quick:
        problem = scenes.reduced(problem, points=(20, 20, 20), input_points=(3, 3, 3), horizon=min(problem.horizon, 50))
    return full, problem, source


def solve_case(moving: bool, quick: bool, device: str, log: Callable[[str], None]) -> dict:
    import gbe_warp as gbe

    full, problem, source = get_problem(moving, quick)
    label = "moving" if moving else "static"
    log(f"  point mass ({label}): grid {problem.grid.points}, {problem.input_count} inputs, "
        f"T = {problem.horizon} ({source})")
    started = time.perf_counter()
    solution = gbe.solve(problem, device=device)
    solve_s = time.perf_counter() - started
    trajectories = []
    starts = problem.starts or FALLBACK_STARTS
    for i, tr in enumerate(solution.rollout(starts)):
        clearance = scenes.segment_clearance(tr.states, problem.obstacles)
        trajectories.append({
            "start": list(starts[i]), "steps": tr.steps, "status": tr.status_text, "reached": tr.reached_target,
            "states": tr.states.tolist(), "clearance_at_steps": clearance["at_steps"],
            "clearance_along_segments": clearance["along_segments"],
        })
        log(f"    start {np.round(starts[i], 3).tolist()}: {tr.steps} steps, {tr.status_text}")
    return {
        "source": source, "grid": list(problem.grid.points), "full_grid": list(full.grid.points),
        "inputs": problem.input_count, "full_inputs": full.input_count, "horizon": problem.horizon,
        "timings": solution.timings, "solve_s": solve_s,
        "obstacles": [{"center": list(s.center), "radius": s.radius, "velocity": list(s.velocity)}
                      for s in problem.obstacles.spheres],
        "target": [{"lower": list(b.lower), "upper": list(b.upper), "velocity": list(b.velocity)}
                   for b in problem.target.boxes],
        "trajectories": trajectories,
        "moving": problem.obstacles.moving,
    }


def run(quick: bool, device: str = "cpu", log: Callable[[str], None] = print) -> dict:
    return {"static": solve_case(False, quick, device, log), "moving": solve_case(True, quick, device, log)}
