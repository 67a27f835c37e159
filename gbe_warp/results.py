"""Result files (`.npz`, readable with `numpy.load` alone; GUIDE §4), written atomically.

Keys: `value` (V at t = 0, float32, grid-shaped); `lower`, `upper`, `points`, `periodic`;
`horizon`; `inputs` (K, m); `rollout_<i>_states` (L+1, n), `rollout_<i>_inputs` (L, m),
`rollout_<i>_status` (kernels/status.py: 0 ran the horizon, 1 reached the target, 2 no
admissible input, 3 infeasible start); the scene's shapes for viewers, one table per region and
registered shape kind — `obstacle_spheres`, `target_boxes`, `keep_in_spheres`, … (rows: each
kind's `pack`, gbe_warp/shapes: spheres center(n) | velocity(n) | axis mask(n) | radius, boxes
lower(n) | upper(n) | velocity(n) with ±inf on untested axes); and `meta`, a JSON string
(scene, name, model, objective, horizon, device, timings, plan, version)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np

from ._files import write_atomic
from ._version import __version__
from .errors import ResultError
from .problem import Problem
from .shapes import SHAPES
from .trajectory import Trajectory


#: Result-file prefix of each region of a Problem.
REGION_KEYS = {"obstacles": "obstacle", "target": "target", "keep_in": "keep_in"}


def region_tables(problem: Problem) -> dict:
    """`<region>_<kind plural>` → the kind's packed rows, for every region and registered kind."""
    n = problem.state_dim
    return {f"{prefix}_{kind.plural}": getattr(problem, region).table(kind, n)
            for region, prefix in REGION_KEYS.items() for kind in SHAPES}


def result_arrays(problem: Problem, value: np.ndarray, trajectories: Sequence[Trajectory], info: dict) -> dict:
    """The arrays of a result file: V(·, 0) `value`, the grid, the shapes, the rollouts and `info`
    (device, timings, plan, …) merged into `meta`."""
    p = problem
    arrays = {
        "value": np.asarray(value, dtype=np.float32),
        "lower": np.asarray(p.grid.lower, dtype=np.float64),
        "upper": np.asarray(p.grid.upper, dtype=np.float64),
        "points": np.asarray(p.grid.points, dtype=np.int64),
        "periodic": np.asarray(p.grid.periodic, dtype=bool),
        "horizon": np.asarray(p.horizon, dtype=np.int64),
        "inputs": p.inputs.astype(np.float64),
        **region_tables(p),
    }
    for i, traj in enumerate(trajectories):
        arrays[f"rollout_{i}_states"] = np.asarray(traj.states, dtype=np.float64)
        arrays[f"rollout_{i}_inputs"] = np.asarray(traj.inputs, dtype=np.float64).reshape(-1, p.input_dim)
        arrays[f"rollout_{i}_status"] = np.asarray(traj.status, dtype=np.int64)
    meta = {
        "name": p.name,
        "description": p.description,
        "model": p.dynamics.name,
        "model_params": list(p.dynamics.params),
        "objective": p.objective.kind,
        "horizon": p.horizon,
        "version": __version__,
        "rollouts": len(trajectories),
    }
    meta.update(info)
    arrays["meta"] = np.asarray(json.dumps(meta, default=str))
    return arrays


def write_result(path, problem: Problem, value: np.ndarray, trajectories: Sequence[Trajectory], info: dict) -> Path:
    """Write to a temporary file beside `path`, then rename: never a half-written result."""
    return write_npz_atomic(path, result_arrays(problem, value, trajectories, info))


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
