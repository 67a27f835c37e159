"""Result files (`.npz`, readable with `numpy.load` alone; GUIDE §4), written atomically.

Keys: `value` (V at t = 0, float32, grid-shaped); `lower`, `upper`, `points`, `periodic`;
`horizon`; `inputs` (K, m); `rollout_<i>_states` (L+1, n), `rollout_<i>_inputs` (L, m),
`rollout_<i>_status` (0 ran the horizon, 1 reached the target, 2 no admissible input,
3 infeasible start); the scene's shapes for viewers — `obstacle_spheres`, `target_spheres`,
`keep_in_spheres` (rows: center(n) | velocity(n) | axis mask(n) | radius) and `obstacle_boxes`,
`target_boxes` (rows: lower(n) | upper(n) | velocity(n), ±inf on untested axes); and `meta`, a
JSON string (scene, name, model, objective, horizon, device, timings, version)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from ._files import write_atomic
from .errors import ResultError

if TYPE_CHECKING:
    from .solution import Solution, Trajectory


def result_arrays(solution: "Solution", trajectories: Sequence["Trajectory"], meta: dict) -> dict:
    from . import __version__

    p = solution.problem
    n = p.state_dim
    arrays = {
        "value": solution.value(0).astype(np.float32),
        "lower": np.asarray(p.grid.lower, dtype=np.float64),
        "upper": np.asarray(p.grid.upper, dtype=np.float64),
        "points": np.asarray(p.grid.points, dtype=np.int64),
        "periodic": np.asarray(p.grid.periodic, dtype=bool),
        "horizon": np.asarray(p.horizon, dtype=np.int64),
        "inputs": p.inputs.astype(np.float64),
        "obstacle_spheres": p.obstacles.sphere_table(n),
        "obstacle_boxes": p.obstacles.box_table(n),
        "target_spheres": p.target.sphere_table(n),
        "target_boxes": p.target.box_table(n),
        "keep_in_spheres": p.keep_in.sphere_table(n),
    }
    for i, traj in enumerate(trajectories):
        arrays[f"rollout_{i}_states"] = np.asarray(traj.states, dtype=np.float64)
        arrays[f"rollout_{i}_inputs"] = np.asarray(traj.inputs, dtype=np.float64).reshape(-1, p.input_dim)
        arrays[f"rollout_{i}_status"] = np.asarray(traj.status, dtype=np.int64)
    info = {
        "name": p.name,
        "description": p.description,
        "model": p.dynamics.name,
        "model_params": list(p.dynamics.params),
        "objective": p.objective.kind,
        "horizon": p.horizon,
        "device": solution.device,
        "timings": solution.timings,
        "version": __version__,
        "rollouts": len(trajectories),
    }
    info.update(meta)
    arrays["meta"] = np.asarray(json.dumps(info, default=str))
    return arrays


def write_result(path, solution: "Solution", trajectories: Sequence["Trajectory"], meta: dict) -> Path:
    """Write to a temporary file beside `path`, then rename: never a half-written result."""
    return write_npz_atomic(path, result_arrays(solution, trajectories, meta))


def write_npz_atomic(path, arrays: dict) -> Path:
    return write_atomic(path, lambda f: np.savez_compressed(f, **arrays))


def read_result(path) -> dict:
    """Load a result file into plain NumPy arrays, with `meta` parsed and `rollouts` gathered."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise ResultError(f"{path}: not a readable result file ({exc})") from None
    for key in ("value", "lower", "upper", "points", "periodic", "meta"):
        if key not in arrays:
            raise ResultError(f"{path}: missing key {key!r}; is this a gbe-warp result file?")
    arrays["meta"] = json.loads(str(arrays["meta"]))
    rollouts = []
    i = 0
    while f"rollout_{i}_states" in arrays:
        rollouts.append({
            "states": arrays[f"rollout_{i}_states"],
            "inputs": arrays[f"rollout_{i}_inputs"],
            "status": int(arrays.get(f"rollout_{i}_status", -1)),
        })
        i += 1
    arrays["rollouts"] = rollouts
    return arrays
