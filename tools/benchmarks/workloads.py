"""The benchmark workloads of issue 5, each at its full size (GPU) and a tiny `--smoke` size (CPU).

The paper's workloads are the bundled scene files (scenes/dubins.toml, scenes/point_mass.toml,
scenes/point_mass_moving.toml); their smoke sizes keep the scene's model, objective and regions
and shrink only the grid, the inputs and the horizon. Workloads with no scene file (the large
Dubins car, the 6-D double integrator) are built here in code."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

import gbe_warp as gbe

SCENES = Path(__file__).resolve().parents[2] / "scenes"


@dataclass(frozen=True)
class Workload:
    """A benchmark problem, built at its full or its smoke (tiny, CPU) size."""

    name: str
    title: str
    build: Callable[[bool], gbe.Problem]  # smoke -> Problem

    def problem(self, smoke: bool = False, horizon: int | None = None) -> gbe.Problem:
        problem = self.build(smoke)
        return problem if horizon is None else problem.with_horizon(int(horizon))


def scene(name: str) -> gbe.Problem:
    """The bundled scene `scenes/<name>.toml` of the checkout."""
    return gbe.load_scene(SCENES / f"{name}.toml")


def shrunk(problem: gbe.Problem, points: Sequence[int], inputs: Sequence[int], horizon: int,
           input_bounds: tuple[Sequence[float], Sequence[float]] | None = None) -> gbe.Problem:
    """`problem` on a grid of `points` over the same box, with a grid of `inputs` per input axis
    over the same input box (or `input_bounds`), for `horizon` steps: same model, objective and
    regions."""
    g = problem.grid
    lower, upper = input_bounds or (problem.inputs.min(axis=0), problem.inputs.max(axis=0))
    return problem.replace(
        grid=gbe.Grid(g.lower, g.upper, tuple(points), g.periodic, g.clamped),
        inputs=gbe.input_grid(lower, upper, inputs),
        horizon=horizon,
        description=f"{problem.description} (smoke size)",
    )


def _dubins(smoke: bool) -> gbe.Problem:
    problem = scene("dubins")
    return shrunk(problem, (14, 12, 16), (9,), 8) if smoke else problem


def _dubins_large(smoke: bool) -> gbe.Problem:
    """The Dubins scene on a 128³ grid (smoke: 20×18×24 × 15 inputs, T = 6)."""
    problem = scene("dubins")
    g = problem.grid
    large = problem.replace(grid=gbe.Grid(g.lower, g.upper, (128,) * 3, g.periodic, g.clamped), name="dubins_large",
                            description="the Dubins scene on a 128³ grid: 100 inputs, T = 50, 15 circles")
    return shrunk(large, (20, 18, 24), (15,), 6) if smoke else large


def _point_mass(name: str) -> Callable[[bool], gbe.Problem]:
    """A point-mass scene; its smoke size moves by up to 0.25 per axis (about one cell of the
    9×10×11 grid) so that most nodes reach the target within the smoke horizon."""

    def build(smoke: bool) -> gbe.Problem:
        problem = scene(name)
        return shrunk(problem, (9, 10, 11), (3, 3, 3), 8, ([-0.25] * 3, [0.25] * 3)) if smoke else problem

    return build


def _random_spheres(count: int, seed: int, radius: tuple[float, float], lower, upper) -> tuple[gbe.Sphere, ...]:
    """As a scene's [[obstacles.random_spheres]]: centres, then radii, from default_rng(seed)."""
    rng = np.random.default_rng(seed)
    lower = np.asarray(lower, dtype=np.float64)
    upper = np.asarray(upper, dtype=np.float64)
    centers = rng.uniform(lower, upper, size=(count, lower.size))
    radii = rng.uniform(radius[0], radius[1], size=count)
    return tuple(gbe.Sphere(tuple(centers[i]), float(radii[i])) for i in range(count))


def _double_integrator(smoke: bool) -> gbe.Problem:
    """6-D double integrator in 3-D: x = (p, v), p' = p + dt v + dt²/2 a, v' = v + dt a."""
    if smoke:
        points, dt, horizon = (5, 4, 5, 4, 5, 4), 0.5, 4
    else:
        points, dt, horizon = (32,) * 6, 0.1, 10
    eye, zero = np.eye(3), np.zeros((3, 3))
    A = np.block([[eye, dt * eye], [zero, eye]])
    B = np.vstack([0.5 * dt * dt * eye, dt * eye])
    return gbe.Problem(
        grid=gbe.Grid((-1.0,) * 6, (1.0,) * 6, points),
        inputs=gbe.input_grid([-1.0] * 3, [1.0] * 3, [3] * 3),
        dynamics=gbe.dynamics.linear(A, B),
        objective=gbe.objectives.min_time(),
        horizon=horizon,
        obstacles=gbe.Region(spheres=_random_spheres(6, 11, (0.1, 0.2), (-0.6,) * 3, (0.6,) * 3)),
        target=gbe.Region(boxes=(gbe.Box((0.3, 0.3, 0.3), (1.0, 1.0, 1.0)),)),
        name="double_integrator_6d",
        description="6-D double integrator in 3-D" + (", smoke size" if smoke else
                                                       f": 32⁶ = {32**6:,} states × 27 inputs, T = {horizon}"),
    )


WORKLOADS: dict[str, Workload] = {
    w.name: w
    for w in (
        Workload("dubins", "Dubins car (paper; scenes/dubins.toml)", _dubins),
        Workload("point_mass", "3-D point mass, static spheres (paper; scenes/point_mass.toml)",
                 _point_mass("point_mass")),
        Workload("point_mass_moving", "3-D point mass, moving spheres (scenes/point_mass_moving.toml)",
                 _point_mass("point_mass_moving")),
        Workload("dubins_large", "large Dubins car (the Dubins scene on 128³)", _dubins_large),
        Workload("double_integrator_6d", "6-D double integrator (10⁹ states)", _double_integrator),
    )
}

WORKLOAD_GROUPS = {
    "all": tuple(WORKLOADS),
    "paper": ("dubins", "point_mass", "point_mass_moving"),
}


def size_text(problem: gbe.Problem) -> str:
    """'60^3 × 100, T=50': grid points, input count and horizon."""
    points = problem.grid.points
    grid = f"{points[0]}^{len(points)}" if len(set(points)) == 1 else "×".join(str(p) for p in points)
    return f"{grid} × {problem.input_count}, T={problem.horizon}"


def pairs(problem: gbe.Problem) -> int:
    """State-input pairs of a whole sweep: nodes × inputs × T."""
    return problem.grid.size * problem.input_count * problem.horizon

