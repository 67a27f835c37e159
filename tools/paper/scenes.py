"""Loading the bundled scene files of the paper's path-planning examples, and making reduced
copies of them for --quick runs."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"


def load(name: str):
    """The Problem of scenes/<name>.toml (raises the loader's SceneError if it is not valid)."""
    import gbe_warp as gbe

    return gbe.load_scene(SCENES / f"{name}.toml")


def reduced(problem, points=None, input_points=None, horizon=None):
    """A coarser copy of a problem: same obstacles, target, starts and dynamics; fewer grid
    nodes (`points` per axis), a coarser input grid over the same box, a shorter horizon."""
    import gbe_warp as gbe

    changes = {}
    if points is not None:
        g = problem.grid
        changes["grid"] = gbe.Grid(lower=g.lower, upper=g.upper, points=tuple(points), periodic=g.periodic,
                                   clamped=g.clamped)
    if input_points is not None:
        lo, hi = problem.inputs.min(axis=0), problem.inputs.max(axis=0)
        changes["inputs"] = gbe.input_grid(lo, hi, input_points)
    if horizon is not None:
        changes["horizon"] = int(horizon)
    return dataclasses.replace(problem, **changes) if changes else problem


def segment_clearance(states: np.ndarray, region, t0: int = 0, samples: int = 20) -> dict:
    """Smallest (distance − radius) to the region's spheres, at the step states and along the
    straight segments between them (the engine tests feasibility only at the step states)."""
    states = np.asarray(states, dtype=np.float64)
    at_steps = np.inf
    along = np.inf
    for t in range(states.shape[0]):
        for s in region.spheres:
            k = s.ndim
            at_steps = min(at_steps, float(np.linalg.norm(states[t, :k] - s.center_at(t0 + t)) - s.radius))
    for t in range(states.shape[0] - 1):
        a, b = states[t], states[t + 1]
        for w in np.linspace(0.0, 1.0, samples):
            p = (1 - w) * a + w * b
            for s in region.spheres:
                k = s.ndim
                along = min(along, float(np.linalg.norm(p[:k] - s.center_at(t0 + t + w)) - s.radius))
    return {"at_steps": at_steps, "along_segments": along}
