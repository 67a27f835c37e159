"""Checkpoints of a long sweep: what `solve(..., checkpoint=DIR)` writes every few steps, and
what `resume=True` reads back — V(·, t) of the lowest t done (and the kept history), with a
fingerprint of the problem and plan, so a resume continues exactly the solve that was stopped."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

from .errors import ProblemError, ResultError
from .kernels.plan import StepPlan
from .memory import MemoryPlan
from .problem import Problem

FILE = "gbe-checkpoint.npz"


def fingerprint(problem: Problem, plan: StepPlan, memory: MemoryPlan) -> str:
    """A digest of everything the sweep's numbers depend on."""
    d, o = problem.dynamics, problem.objective
    parts = {
        "grid": [problem.grid.lower, problem.grid.upper, problem.grid.points, problem.grid.periodic,
                 problem.grid.clamped],
        "inputs": hashlib.sha256(np.ascontiguousarray(problem.inputs).tobytes()).hexdigest(),
        "dynamics": [d.name, d.params, getattr(d.func, "key", repr(d.func))],
        "objective": [o.kind, repr(sorted(o.options.items())), o.params,
                      [getattr(f, "key", None) for f in (o.stage, o.terminal, o.empty)]],
        "regions": [repr(problem.obstacles), repr(problem.target), repr(problem.keep_in)],
        # A packed level (or none) gives the same floats, and the memory plan may choose either;
        # the node flags (or the tests they hold, made each step) too.
        "horizon": problem.horizon,
        "plan": dataclasses.replace(plan.kernel_key, pass_packed=False, node_flags=False).as_dict(),
        "keep": [memory.keep_values, memory.keep_policy],
        "disturbance": None if problem.disturbance is None else [
            problem.disturbance.mode, hashlib.sha256(problem.disturbance.values.tobytes()).hexdigest(),
            hashlib.sha256(problem.disturbance.probabilities.tobytes()).hexdigest()],
    }
    return hashlib.sha256(json.dumps(parts, default=str).encode()).hexdigest()


def path_in(folder) -> Path:
    folder = Path(folder)
    if not folder.is_dir():
        raise ProblemError("checkpoint", f"{folder} is not a folder")
    return folder / FILE


#: The members of a checkpoint and the dtype kinds each may have.
KEYS = {"fingerprint": ("U",), "t": ("i",), "values": ("f",), "policy": ("u",)}


def save(folder, digest: str, t: int, values: np.ndarray, policy: np.ndarray | None, path=None) -> None:
    """Write the checkpoint (to `path`, default the folder's one file) atomically: a kill
    mid-write leaves the previous one."""
    from ._files import write_atomic

    arrays = {"fingerprint": np.asarray(digest), "t": np.asarray(t, dtype=np.int64), "values": values}
    if policy is not None:
        arrays["policy"] = policy
    write_atomic(path or path_in(folder), lambda f: np.savez(f, **arrays))  # uncompressed: written often


def read(path, budget_bytes: int) -> dict:
    """A checkpoint file's arrays (ResultError for a file that is not one)."""
    from ._npz import read_npz

    return read_npz(path, budget_bytes, KEYS, what="checkpoint")


def load(folder, digest: str, budget_bytes: int) -> tuple[int, np.ndarray, np.ndarray | None]:
    """(t, values, policy) of the checkpoint in `folder`, refused unless it is this solve's."""
    path = path_in(folder)
    if not path.is_file():
        raise ProblemError("checkpoint", f"{path}: no checkpoint to resume from")
    arrays = read(path, budget_bytes)
    for key in ("fingerprint", "t", "values"):
        if key not in arrays:
            raise ResultError(f"{path}: missing key {key!r}; not a gbe-warp checkpoint")
    if str(arrays["fingerprint"]) != digest:
        raise ProblemError("checkpoint", f"{path} is of another problem, plan or memory plan; solve without "
                                         f"--resume, or resume with the same scene and options")
    if np.isnan(arrays["values"]).any():  # V is finite or +inf: NaN is no solve's
        raise ResultError(f"{path}: values holds NaN; not a value function a solve wrote")
    return int(arrays["t"]), arrays["values"], arrays.get("policy")


def check_policy(saved: np.ndarray, plan: StepPlan, input_count: int, checkpoint) -> None:
    """A checkpoint's policy holds input indices (or 'no input'): a rollout reads the input an
    index names, so one beyond them, in a tampered file, would read past the inputs' array."""
    want = np.dtype(np.uint8 if plan.policy.no_input == 255 else np.uint16)
    if saved.dtype != want:
        raise ProblemError("checkpoint", f"{checkpoint}: its policy is {saved.dtype}, this solve's {want}")
    bad = (saved >= input_count) & (saved != plan.policy.no_input)
    if bad.any():
        raise ProblemError("checkpoint", f"{checkpoint}: its policy holds input index {int(saved[bad][0])}; this "
                                         f"problem has {input_count} inputs")


def remove(folder) -> None:
    path_in(folder).unlink(missing_ok=True)
