"""Result files (`.npz`, readable with `numpy.load` alone; GUIDE §4), written atomically.

Keys: `value` (V at t = 0, float32, grid-shaped); `lower`, `upper`, `points`, `periodic`;
`horizon`; `inputs` (K, m); `rollout_<i>_states` (L+1, n), `rollout_<i>_inputs` (L, m),
`rollout_<i>_disturbances` (L, q) and `disturbances` (J, q), `disturbance_probabilities` (J,)
in a game; `rollout_<i>_status` (kernels/status.py: 0 ran the horizon, 1 reached the target, 2 no
admissible input, 3 infeasible start); the scene's shapes for viewers, one table per region and
registered shape kind — `obstacle_spheres`, `target_boxes`, `keep_in_spheres`, … (rows: each
kind's `pack`, gbe_warp/shapes: spheres center(n) | velocity(n) | axis mask(n) | radius, boxes
lower(n) | upper(n) | velocity(n) with ±inf on untested axes); and `meta`, a JSON string
(scene, name, model, objective, horizon, device, timings, plan, version).

A distributed solve that keeps its result on its slabs (slab_solution.py) writes `value` as one
part file per rank beside the index: the index holds every other key plus `value_parts` (the
part files' names, in slab order), `value_part_layers` ([begin, end) of axis 0 per part) and
`value_token` (the save's random token, also in each part: a part of another save is refused).
`read_result` assembles `value` from the parts; the index and every part are written
atomically, and the previous save's parts are removed only once the new index is in place."""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path
from typing import Sequence

import numpy as np

from ._files import write_atomic
from ._version import __version__
from .errors import ProblemError, ResultError
from .grid import MAX_STATE_DIM
from .problem import MAX_STARTS, Problem
from .shapes import SHAPES
from .trajectory import Trajectory

#: Result-file prefix of each region of a Problem.
REGION_KEYS = {"obstacles": "obstacle", "target": "target", "keep_in": "keep_in"}


def region_tables(problem: Problem) -> dict:
    """`<region>_<kind plural>` → the kind's packed rows, for every region and registered kind."""
    n = problem.state_dim
    tables = {f"{prefix}_{kind.plural}": getattr(problem, region).table(kind, n)
              for region, prefix in REGION_KEYS.items() for kind in SHAPES}
    for region, prefix in REGION_KEYS.items():  # what a row alone cannot hold: a mesh's triangles
        for kind in SHAPES:
            for i, shape in enumerate(getattr(problem, region).of_kind(kind)):
                for name, array in shape.side_arrays().items():
                    tables[f"{prefix}_{kind.plural}_{i}_{name}"] = np.asarray(array)
    return tables


def result_arrays(problem: Problem, value: np.ndarray, trajectories: Sequence[Trajectory], info: dict) -> dict:
    """The arrays of a result file: V(·, 0) `value`, the grid, the shapes, the rollouts and `info`
    (device, timings, plan, …) merged into `meta`."""
    p = problem
    if len(trajectories) > MAX_ROLLOUTS:
        raise ProblemError("trajectories", f"{len(trajectories):,} rollouts; a result file holds at most "
                                           f"{MAX_ROLLOUTS:,} (save a subset)")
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
        if p.disturbance is not None:
            arrays[f"rollout_{i}_disturbances"] = np.asarray(traj.disturbances, dtype=np.float64).reshape(
                -1, p.disturbance.dim)
    if p.disturbance is not None:
        arrays["disturbances"] = p.disturbance.values.astype(np.float64)
        arrays["disturbance_probabilities"] = p.disturbance.probabilities.astype(np.float64)
    meta = {
        "name": p.name,
        "description": p.description,
        "model": p.dynamics.name,
        "model_params": list(p.dynamics.params),
        "objective": p.objective.kind,
        "horizon": p.horizon,
        "version": __version__,
        "rollouts": len(trajectories),
        "disturbance_mode": p.disturbance.mode if p.disturbance is not None else None,
    }
    meta.update(info)
    arrays["meta"] = np.asarray(json.dumps(meta, default=str))
    return arrays


#: The most rollouts a result file holds (each is 3 or 4 arrays; a problem's listed starts all fit),
#: and so the most arrays a reader takes from one before it calls the file foreign.
MAX_ROLLOUTS = MAX_STARTS
MAX_MEMBERS = 4 * MAX_ROLLOUTS + 256


def _check_path(path) -> None:
    if not isinstance(path, (str, os.PathLike)):
        raise ProblemError("path", f"expected a result file's path (a str or a Path), got {type(path).__name__}")


def write_result(path, problem: Problem, value: np.ndarray, trajectories: Sequence[Trajectory], info: dict) -> Path:
    """Write to a temporary file beside `path`, then rename: never a half-written result."""
    return write_npz_atomic(path, result_arrays(problem, value, trajectories, info))


def write_npz_atomic(path, arrays: dict, compressed: bool = True) -> Path:
    _check_path(path)
    return write_atomic(path, lambda f: (np.savez_compressed if compressed else np.savez)(f, **arrays))


def write_result_parts(path, problem: Problem, value_layers: np.ndarray, layers: tuple[int, int], ranks,
                       trajectories: Sequence[Trajectory], info: dict) -> Path:
    """Collective over `ranks`: this rank's V(·, 0) layers [begin, end) of axis 0 to its part
    file (uncompressed: a part may hold gigabytes), then the index at `path` from rank 0. A
    failure on any rank is raised on every rank, and leaves the previous result readable."""
    import secrets

    _check_path(path)
    path = Path(path)
    if path.exists() and not path.is_file():  # every rank sees the same path: all refuse, none waits
        raise OSError(errno.EINVAL, "a split result is an index with its part files beside it: name a file, "
                                    "not a folder, a device or a pipe")
    path = Path(os.path.realpath(path))  # through a link: the parts beside the file it names, where its reader looks
    token = ranks.allgather(secrets.token_hex(8) if ranks.rank == 0 else None, "result token")[0]
    name = f"{path.stem}.part{ranks.rank}of{ranks.size}.{token}.npz"
    error = None
    try:
        write_npz_atomic(path.with_name(name), {"value": np.asarray(value_layers, dtype=np.float32),
                                                "layers": np.asarray(layers, dtype=np.int64),
                                                "points": np.asarray(problem.grid.points, dtype=np.int64),
                                                "value_token": np.asarray(token)}, compressed=False)
    except OSError as exc:
        error = OSError(f"{path.with_name(name)}: {exc.strerror or exc}")
    try:
        ranks.agree(error)
        parts = ranks.allgather((name, tuple(int(v) for v in layers)), "result part")
        _write_index(path, problem, ranks, parts, token, trajectories, info)
    except BaseException:  # this save failed somewhere: its parts are of no index
        path.with_name(name).unlink(missing_ok=True)
        raise
    return path


def _write_index(path: Path, problem: Problem, ranks, parts: list, token: str, trajectories, info: dict) -> None:
    """Rank 0 writes the index of `parts` (name, layers) at `path`, then removes the parts of the
    index it replaced; a failure is raised on every rank."""
    error, stale = None, set()
    if ranks.rank == 0:
        try:
            stale = _part_names(path) - {p[0] for p in parts}
            arrays = result_arrays(problem, np.zeros(0, dtype=np.float32), trajectories, info)
            del arrays["value"]
            arrays.update(value_parts=np.asarray([p[0] for p in parts]),
                          value_part_layers=np.asarray([p[1] for p in parts], dtype=np.int64),
                          value_token=np.asarray(token))
            write_npz_atomic(path, arrays)
        except OSError as exc:
            error = exc
    ranks.agree(error)
    for old in stale:  # the new index is in place: the old parts are nobody's (best effort)
        try:
            path.with_name(old).unlink(missing_ok=True)
        except OSError:
            pass


def _part_names(index: Path) -> set[str]:
    """The part files the result index at `index` names, if it is one (else none): the files a
    new save replaces. Only names of the part pattern beside it, whatever the index says."""
    import re

    if not index.is_file():
        return set()
    try:
        with np.load(index, allow_pickle=False) as archive:
            names = [str(v) for v in archive["value_parts"].ravel()] if "value_parts" in archive.files else []
    except Exception:  # noqa: BLE001 — not a readable index: nothing of ours to remove
        return set()
    pattern = re.compile(re.escape(index.stem) + r"\.part\d+of\d+\.[0-9a-f]{16}\.npz")
    return {n for n in names if pattern.fullmatch(n)}


#: dtype kinds each key of a result file may have ('*': a prefix).
_KINDS = {"value": ("f", "i", "u"), "lower": ("f", "i"), "upper": ("f", "i"), "points": ("i", "u"),
          "periodic": ("b",), "horizon": ("i", "u"), "inputs": ("f", "i"), "meta": ("U",),
          "rollout_*": ("f", "i", "u"), "obstacle_*": ("f", "i"), "target_*": ("f", "i"), "keep_in_*": ("f", "i"),
          "disturbances": ("f",), "disturbance_probabilities": ("f",), "value_parts": ("U",),
          "value_part_layers": ("i",), "value_token": ("U",)}
#: dtype kinds of a part file's keys.
_PART_KINDS = {"value": ("f",), "layers": ("i",), "points": ("i",), "value_token": ("U",)}
#: The most state axes a result file may have, and the deepest `meta` JSON it may hold.
MAX_AXES = MAX_STATE_DIM
MAX_META_DEPTH = 64


def read_result(path, budget_bytes: int | None = None) -> dict:
    """Load and check a result file into plain NumPy arrays, with `meta` parsed and `rollouts`
    gathered. Every header is checked before anything is allocated (`_npz.read_npz`; `budget_bytes`
    defaults to half the available memory), then dtypes and shapes against each other: anything
    wrong is one `ResultError` line naming the file and the key."""
    from ._npz import read_npz
    from .memory import host_available_bytes

    budget = host_available_bytes() // 2 if budget_bytes is None else int(budget_bytes)
    arrays = read_npz(path, budget, _KINDS, max_members=MAX_MEMBERS)
    if "value" not in arrays and "value_parts" in arrays and "points" in arrays:
        arrays["value"] = _assembled_value(path, arrays, budget)
    for key in ("value", "lower", "upper", "points", "periodic", "meta"):
        if key not in arrays:
            raise ResultError(f"{path}: missing key {key!r}; is this a gbe-warp result file?")
    points = arrays["points"]
    n = points.size
    if points.ndim != 1 or not 1 <= n <= MAX_AXES:
        raise ResultError(f"{path}: points must list 1 to {MAX_AXES} axes, got shape {points.shape}")
    for key in ("lower", "upper", "periodic"):
        if arrays[key].shape != (n,):
            raise ResultError(f"{path}: {key} has shape {arrays[key].shape}; the grid has {n} axes")
    lower, upper = arrays["lower"].astype(np.float64), arrays["upper"].astype(np.float64)
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and np.all(lower < upper)):
        raise ResultError(f"{path}: lower and upper must be finite with lower < upper on every axis")
    if np.any(points < 2) or np.any(points > 2**31 - 1):
        raise ResultError(f"{path}: points must be at least 2 per axis")
    if arrays["value"].shape != tuple(int(p) for p in points):
        raise ResultError(f"{path}: value has shape {arrays['value'].shape} but the grid has points "
                          f"{tuple(int(p) for p in points)}")
    meta = arrays["meta"]
    if meta.shape != ():
        raise ResultError(f"{path}: meta must be one JSON string, got shape {meta.shape}")
    arrays["meta"] = _parse_meta(str(meta), path)
    if "horizon" in arrays and (arrays["horizon"].shape != () or int(arrays["horizon"]) < 0):
        raise ResultError(f"{path}: horizon must be one whole number >= 0")
    rollouts = []
    i = 0
    while f"rollout_{i}_states" in arrays:
        states = arrays[f"rollout_{i}_states"]
        if states.ndim != 2 or states.shape[1] != n or states.shape[0] < 1:
            raise ResultError(f"{path}: rollout_{i}_states has shape {states.shape}, expected (L+1, {n})")
        inputs = arrays.get(f"rollout_{i}_inputs", np.zeros((states.shape[0] - 1, 0)))
        if inputs.ndim != 2 or inputs.shape[0] != states.shape[0] - 1:
            raise ResultError(f"{path}: rollout_{i}_inputs has shape {inputs.shape}, expected "
                              f"({states.shape[0] - 1}, m)")
        status = arrays.get(f"rollout_{i}_status", np.asarray(-1))
        if status.shape != () or status.dtype.kind not in "iu":
            raise ResultError(f"{path}: rollout_{i}_status must be one whole number")
        rollouts.append({"states": states, "inputs": inputs, "status": int(status)})
        i += 1
    arrays["rollouts"] = rollouts
    return arrays


def _assembled_value(path, index: dict, budget: int) -> np.ndarray:
    """`value` of a result index from its part files, every part checked against the index (its
    name, token, grid and layers) and the whole against `budget` before anything is allocated."""
    import math

    from ._npz import read_npz

    points = index["points"]
    if points.ndim != 1 or not 1 <= points.size <= MAX_AXES or np.any(points < 2) or np.any(points > 2**31 - 1):
        raise ResultError(f"{path}: points must list 1 to {MAX_AXES} axes of at least 2 points")
    shape = tuple(int(p) for p in points)
    names, layers = index["value_parts"], index.get("value_part_layers")
    token = index.get("value_token")
    if names.ndim != 1 or not names.size or layers is None or layers.shape != (names.size, 2) or token is None \
            or token.shape != ():
        raise ResultError(f"{path}: value_parts, value_part_layers and value_token do not describe the part files")
    if layers[0, 0] != 0 or layers[-1, 1] != shape[0] or np.any(layers[1:, 0] != layers[:-1, 1]) or \
            np.any(layers[:, 1] <= layers[:, 0]):
        raise ResultError(f"{path}: value_part_layers must cover axis 0's {shape[0]} layers in order")
    nbytes = 4 * math.prod(shape)
    budget -= sum(a.nbytes for a in index.values() if isinstance(a, np.ndarray))  # the index's own arrays
    if nbytes > budget:
        raise ResultError(f"{path}: value takes {nbytes:,} bytes from {names.size} part files, more than the "
                          f"{max(budget, 0):,} bytes this reader may still use")
    value = np.empty(shape, dtype=np.float32)
    folder = Path(path).parent
    for name, (begin, end) in zip((str(v) for v in names), layers):
        if Path(name).name != name or not name.endswith(".npz"):
            raise ResultError(f"{path}: value_parts: {name!r} is not a file name beside the index")
        part = folder / name
        if not part.is_file():
            raise ResultError(f"{part}: missing (a part of {path}); were all the part files copied with it?")
        # what is left after `value`, plus this part's share of it and its few small keys
        arrays = read_npz(part, budget - nbytes + 4 * (end - begin) * math.prod(shape[1:]) + 1024, _PART_KINDS)
        for key in _PART_KINDS:
            if key not in arrays:
                raise ResultError(f"{part}: missing key {key!r}; is this a part of {path}?")
        if str(arrays["value_token"]) != str(token):
            raise ResultError(f"{part}: value_token belongs to another save than {path}'s")
        if arrays["points"].shape != points.shape or np.any(arrays["points"] != points) or \
                arrays["layers"].shape != (2,) or np.any(arrays["layers"] != (begin, end)):
            raise ResultError(f"{part}: points or layers do not match {path}")
        if arrays["value"].shape != (int(end - begin), *shape[1:]):
            raise ResultError(f"{part}: value has shape {arrays['value'].shape}, expected "
                              f"{(int(end - begin), *shape[1:])}")
        value[begin:end] = arrays["value"]
    return value


def _parse_meta(text: str, path) -> dict:
    """`meta` as a dict: JSON of bounded nesting (deeper is refused before the parser recurses)."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
            if deepest > MAX_META_DEPTH:
                raise ResultError(f"{path}: meta nests deeper than {MAX_META_DEPTH} levels")
        elif ch in "]}":
            depth -= 1
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise ResultError(f"{path}: meta is not valid JSON ({str(exc)[:120]})") from None
    if not isinstance(meta, dict):
        raise ResultError(f"{path}: meta must be a JSON object, got {type(meta).__name__}")
    return meta
