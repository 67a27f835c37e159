"""`gbe-warp bench`: the engine against the peers of tools/peers on the workloads of issue 5.

For each (workload, solver) the harness times the whole backward sweep (warm-up excluded,
device synchronised, median of `--repeats` runs) and reports time per step, state-input pairs
per second (nodes × inputs × T / sweep time), peak device memory, and agreement of V(·, 0) with
the engine (max |ΔV| over entries finite in both, and how many nodes disagree on being at the
infeasible value). Peers that cannot fit say "OOM" and the run goes on.

Workloads are defined here in code (not read from scene files), each with a full size for the
GPU and a tiny `--smoke` size for CI on the CPU. On CUDA every case runs in its own process
(`--isolate`, the default there): peak-memory counters start clean, one framework's allocator
cannot starve the next, and a crash or a hang (`--case-timeout`) costs one row, not the table.

Only numpy, warp and the engine are imported up front; torch and JAX only by the peers."""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

ENGINE = "engine"
PEERS = ("torch_eager", "torch_compile", "torch_sparse", "jax_scan")
SOLVERS = (ENGINE, *PEERS)
_PEER_PACKAGE = "gbe_bench_peers"


# --- workloads -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Workload:
    """A benchmark problem, built in code at its full or its smoke (tiny, CPU) size."""

    name: str
    title: str
    build: Callable[[bool], object]  # smoke -> gbe_warp.Problem

    def problem(self, smoke: bool = False, horizon: int | None = None):
        problem = self.build(smoke)
        return problem if horizon is None else problem.with_horizon(int(horizon))


def _random_spheres(count: int, seed: int, radius: tuple[float, float], lower, upper, velocity=None):
    from .regions import Sphere

    rng = np.random.default_rng(seed)
    lower = np.asarray(lower, dtype=np.float64)
    upper = np.asarray(upper, dtype=np.float64)
    centers = rng.uniform(lower, upper, size=(count, lower.size))
    radii = rng.uniform(radius[0], radius[1], size=count)
    velocities = None if velocity is None else rng.uniform(-velocity, velocity, size=(count, lower.size))
    return tuple(
        Sphere(tuple(centers[i]), float(radii[i]), None if velocities is None else tuple(velocities[i]))
        for i in range(count)
    )


def _dubins(points: Sequence[int], inputs: int, horizon: int, name: str, description: str):
    from . import dynamics, objectives
    from .grid import Grid
    from .problem import Problem, input_grid
    from .regions import Box, Region

    return Problem(
        grid=Grid((-1.0, -1.0, 0.0), (1.0, 1.0, 2 * math.pi), tuple(points), (False, False, True)),
        inputs=input_grid([-1.0], [1.0], [inputs]),
        dynamics=dynamics.dubins(speed=0.1, wheelbase=1.0 / 6.0),
        objective=objectives.min_time(),
        horizon=horizon,
        obstacles=Region(spheres=_random_spheres(15, 5, (0.05, 0.15), (-0.8, -0.8), (0.8, 0.8))),
        target=Region(boxes=(Box((0.5, -1.0), (1.0, -0.5)),)),
        name=name,
        description=description,
    )


def _build_dubins(smoke: bool):
    if smoke:
        return _dubins((14, 12, 16), 9, 8, "dubins", "Dubins car, smoke size")
    return _dubins((60, 60, 60), 100, 50, "dubins", "paper Dubins car: 60³ × 100 inputs, T = 50, 15 circles")


def _build_dubins_large(smoke: bool):
    if smoke:
        return _dubins((20, 18, 24), 15, 6, "dubins_large", "large Dubins car, smoke size")
    return _dubins((128, 128, 128), 100, 50, "dubins_large", "large Dubins car: 128³ × 100 inputs, T = 50, 15 circles")


def _point_mass(smoke: bool, moving: bool):
    from . import dynamics, objectives
    from .grid import Grid
    from .problem import Problem, input_grid
    from .regions import Box, Region

    if smoke:
        points, step, horizon, count, velocity = (9, 10, 11), 0.25, 8, 6, 0.05
    else:
        points, step, horizon, count, velocity = (40, 40, 40), 0.05, 60, 35, 0.01
    name = "point_mass_moving" if moving else "point_mass"
    kind = "moving" if moving else "static"
    return Problem(
        grid=Grid((-1.0,) * 3, (1.0,) * 3, points),
        inputs=input_grid([-step] * 3, [step] * 3, [5 if not smoke else 3] * 3),
        dynamics=dynamics.integrator(3),
        objective=objectives.min_time(),
        horizon=horizon,
        obstacles=Region(spheres=_random_spheres(count, 20, (0.1, 0.3), (-1.0,) * 3, (1.0,) * 3,
                                                 velocity if moving else None)),
        target=Region(boxes=(Box((0.5, -1.0, -1.0), (1.0, -0.5, -0.5)),)),
        name=name,
        description=f"3-D point mass, {kind} spheres" + (", smoke size" if smoke else
                                                          ": 40³ × 5³ inputs, T = 60, 35 spheres"),
    )


def _double_integrator(smoke: bool):
    """6-D double integrator in 3-D: x = (p, v), p' = p + dt v + dt²/2 a, v' = v + dt a."""
    from . import dynamics, objectives
    from .grid import Grid
    from .problem import Problem, input_grid
    from .regions import Box, Region

    if smoke:
        points, dt, horizon = (5, 4, 5, 4, 5, 4), 0.5, 4
    else:
        points, dt, horizon = (32,) * 6, 0.1, 10
    eye, zero = np.eye(3), np.zeros((3, 3))
    A = np.block([[eye, dt * eye], [zero, eye]])
    B = np.vstack([0.5 * dt * dt * eye, dt * eye])
    return Problem(
        grid=Grid((-1.0,) * 6, (1.0,) * 6, points),
        inputs=input_grid([-1.0] * 3, [1.0] * 3, [3] * 3),
        dynamics=dynamics.linear(A, B),
        objective=objectives.min_time(),
        horizon=horizon,
        obstacles=Region(spheres=_random_spheres(6, 11, (0.1, 0.2), (-0.6,) * 3, (0.6,) * 3)),
        target=Region(boxes=(Box((0.3, 0.3, 0.3), (1.0, 1.0, 1.0)),)),
        name="double_integrator_6d",
        description="6-D double integrator in 3-D" + (", smoke size" if smoke else
                                                       f": 32⁶ = {32**6:,} states × 27 inputs, T = {horizon}"),
    )


WORKLOADS: dict[str, Workload] = {
    w.name: w
    for w in (
        Workload("dubins", "Dubins car (paper)", _build_dubins),
        Workload("point_mass", "3-D point mass, static spheres (paper)", lambda smoke: _point_mass(smoke, False)),
        Workload("point_mass_moving", "3-D point mass, moving spheres", lambda smoke: _point_mass(smoke, True)),
        Workload("dubins_large", "large Dubins car", _build_dubins_large),
        Workload("double_integrator_6d", "6-D double integrator (10⁹ states)", _double_integrator),
    )
}

WORKLOAD_GROUPS = {
    "all": tuple(WORKLOADS),
    "paper": ("dubins", "point_mass", "point_mass_moving"),
}


def size_text(problem) -> str:
    points = problem.grid.points
    grid = f"{points[0]}^{len(points)}" if len(set(points)) == 1 else "×".join(str(p) for p in points)
    return f"{grid} × {problem.input_count}, T={problem.horizon}"


# --- solvers ---------------------------------------------------------------------------------------
def default_peers_dir() -> Path | None:
    """tools/peers of the source checkout this package runs from (or $GBE_WARP_PEERS)."""
    env = os.environ.get("GBE_WARP_PEERS")
    if env:
        return Path(env)
    here = Path(__file__).resolve().parent.parent / "tools" / "peers"
    return here if (here / "__init__.py").is_file() else None


def load_peers(peers_dir: Path | str | None = None):
    """The tools/peers folder as a package (named `gbe_bench_peers`, so it clashes with nothing)."""
    if _PEER_PACKAGE in sys.modules:
        return sys.modules[_PEER_PACKAGE]
    peers_dir = Path(peers_dir) if peers_dir else default_peers_dir()
    if peers_dir is None or not (peers_dir / "__init__.py").is_file():
        raise ImportError("the peers (tools/peers) were not found: run from a source checkout or pass --peers-dir")
    spec = importlib.util.spec_from_file_location(
        _PEER_PACKAGE, peers_dir / "__init__.py", submodule_search_locations=[str(peers_dir)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[_PEER_PACKAGE] = module
    spec.loader.exec_module(module)
    return module


def load_peer(name: str, peers_dir: Path | str | None = None):
    load_peers(peers_dir)
    return importlib.import_module(f"{_PEER_PACKAGE}.{name}")


_OOM_MARKERS = ("RESOURCE_EXHAUSTED", "out of memory", "Out of memory", "OUT_OF_MEMORY", "cudaErrorMemoryAllocation",
                "CUBLAS_STATUS_ALLOC_FAILED", "Failed to allocate")


def is_out_of_memory(exc: BaseException) -> bool:
    from .errors import MemoryBudgetError

    if isinstance(exc, (MemoryError, MemoryBudgetError)):
        return True
    if "OutOfMemory" in type(exc).__name__:
        return True
    text = str(exc)
    return any(marker in text for marker in _OOM_MARKERS)


def _short(exc: BaseException, limit: int = 160) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    text = text.replace("out of memory: ", "")
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _record(workload: str, solver: str, problem, device: str) -> dict:
    nodes, inputs, T = problem.grid.size, problem.input_count, problem.horizon
    return {
        "workload": workload,
        "solver": solver,
        "status": "ok",
        "message": "",
        "size": size_text(problem),
        "nodes": nodes,
        "inputs": inputs,
        "horizon": T,
        "pairs": nodes * inputs * T,
        "device": device,
        "device_name": None,
        "runs": 0,
        "sweep_s": None,
        "sweep_s_runs": [],
        "step_ms": None,
        "pairs_per_s": None,
        "wall_s": None,
        "setup_s": None,
        "warmup_s": None,
        "peak_bytes": None,
        "peak_source": None,
        "max_abs_dv": None,
        "mask_mismatch": None,
        "speedup": None,
        "notes": "",
        "versions": {},
    }


def _finish_timing(record: dict, sweeps: list[float], walls: list[float] | None = None) -> None:
    record["runs"] = len(sweeps)
    record["sweep_s_runs"] = [float(s) for s in sweeps]
    if sweeps:
        median = float(statistics.median(sweeps))
        record["sweep_s"] = median
        record["step_ms"] = 1e3 * median / record["horizon"]
        record["pairs_per_s"] = record["pairs"] / median if median > 0 else None
        record["wall_s"] = float(statistics.median(walls)) if walls else median


def _enough(elapsed: float, runs: Sequence[float], repeats: int, budget_s: float | None) -> bool:
    """Stop after `repeats` runs, or (with a budget) before a run that would end past it."""
    if len(runs) >= repeats:
        return True
    if budget_s is None or not runs:
        return False
    return elapsed + float(np.median(runs)) > budget_s


def agreement(value: np.ndarray, reference: np.ndarray, infeasible: float,
              tolerance: float = 1e-4) -> tuple[float | None, int]:
    """(max |ΔV| over entries finite in both, number of infeasible-mask mismatches): nodes where
    one solver holds the infeasible value (±inf, or the cap T of min_time to 1e-6 relative) and
    the other does not, beyond `tolerance` (values a float32 rounding below the cap are dense,
    so an exact comparison at the cap would count rounding as disagreement)."""
    dtype = np.float64 if np.size(value) <= 1 << 26 else np.float32  # float32 differences of 10⁹ values
    value = np.asarray(value, dtype=dtype)
    reference = np.asarray(reference, dtype=dtype)
    if value.shape != reference.shape:
        return None, int(max(value.size, reference.size))

    def at_cap(v):
        out = ~np.isfinite(v)
        if np.isfinite(infeasible):
            out |= v >= infeasible - 1e-6 * max(1.0, abs(infeasible))
        return out

    both = np.isfinite(value) & np.isfinite(reference)
    diff = np.zeros(value.shape, dtype=value.dtype)
    np.subtract(value, reference, out=diff, where=both)
    np.abs(diff, out=diff)
    dv = float(diff.max()) if np.any(both) else 0.0
    close = both & (diff <= tolerance)
    return dv, int(np.count_nonzero((at_cap(value) != at_cap(reference)) & ~close))


def _run_engine(record: dict, problem, device: str, repeats: int, budget_s: float | None):
    from . import _warp
    from .solver import solve

    import warp as wp

    _warp.init()
    device = _warp.resolve_device(device)
    record["device_name"] = wp.get_device(device).name
    record["versions"] = {"warp": wp.__version__}
    started = time.perf_counter()
    solve(problem.with_horizon(1), device, keep="final")  # compiles/loads the kernels: the warm-up
    record["warmup_s"] = time.perf_counter() - started
    sweeps, walls, prepares = [], [], []
    solution = None
    timed = time.perf_counter()
    while not _enough(time.perf_counter() - timed, walls, repeats, budget_s):
        solution = None
        started = time.perf_counter()
        solution = solve(problem, device, keep="final")
        walls.append(time.perf_counter() - started)
        sweeps.append(solution.timings["sweep_s"])
        prepares.append(solution.timings["prepare_s"])
    _finish_timing(record, sweeps, walls)
    record["setup_s"] = float(statistics.median(prepares))
    peak = None
    if wp.get_device(device).is_cuda and wp.is_mempool_enabled(device):
        peak = int(wp.get_mempool_used_mem_high(device))
        record["peak_source"] = "warp mempool high-water"
    if not peak:
        peak = int(solution.plan.device_bytes)
        record["peak_source"] = "engine memory plan"
    record["peak_bytes"] = peak
    record["notes"] = "wall = whole solve call (alloc + graph capture + sweep); " + engine_notes(solution)
    return solution.value(0)


def engine_notes(solution) -> str:
    """Which of the kernel's optimisations this solve used (docs/kernels.md)."""
    flags = solution.timings["flags"]
    names = {"hoist_obstacles": "obstacles hoisted", "feasible_mask": "feasibility mask",
             "cull_obstacles": "obstacle cull", "table_axes": "axis tables", "layer_cache": "layer cache",
             "input_runs": "input runs", "axis_passes": "axis passes"}
    skipped = {"layer_cache"} if flags.get("axis_passes") else set()  # the passes' own kernels have none
    used = [text for key, text in names.items() if flags.get(key) and key not in skipped]
    split = solution.timings.get("input_split", 1)
    return ", ".join(used + ([f"inputs split in {split}"] if split > 1 else [])) or "plain kernel"


def _run_peer(record: dict, problem, solver: str, device: str, repeats: int, budget_s: float | None,
              peers_dir=None, chunk: int | None = None):
    module = load_peer(solver, peers_dir)
    reason = module.unavailable()
    if reason:
        record["status"], record["message"] = "unavailable", reason
        return None
    common = load_peer("common", peers_dir)
    try:
        peer_problem = common.PeerProblem.from_problem(problem)
    except NotImplementedError as exc:
        record["status"], record["message"] = "unsupported", str(exc)
        return None
    message = module.memory_check(peer_problem, device)
    if message:
        record["status"], record["message"] = "OOM", message
        return None
    record["versions"] = _framework_versions(solver)
    record["device_name"] = _framework_device_name(solver, device)
    peer = module.Peer(peer_problem, device) if chunk is None else module.Peer(peer_problem, device, chunk=chunk)
    record["setup_s"] = float(peer.setup_s)
    record["notes"] = getattr(peer, "notes", "")
    started = time.perf_counter()
    value = peer.sweep()
    peer.synchronize()
    record["warmup_s"] = time.perf_counter() - started
    sweeps = []
    timed = time.perf_counter()
    while not _enough(time.perf_counter() - timed, sweeps, repeats, budget_s):
        value = None
        peer.synchronize()
        started = time.perf_counter()
        value = peer.sweep()
        peer.synchronize()
        sweeps.append(time.perf_counter() - started)
    _finish_timing(record, sweeps)
    record["peak_bytes"] = peer.peak_bytes()
    record["peak_source"] = {"jax_scan": "XLA peak_bytes_in_use (process)"}.get(solver, "torch max_memory_allocated") \
        if record["peak_bytes"] is not None else None
    result = peer.to_numpy(value).reshape(problem.grid.shape)
    del peer, value
    return result


def _framework_versions(solver: str) -> dict:
    if solver.startswith("torch"):
        import torch

        return {"torch": torch.__version__}
    if solver.startswith("jax"):
        import jax

        return {"jax": jax.__version__}
    return {}


def _framework_device_name(solver: str, device: str) -> str | None:
    try:
        if solver.startswith("torch"):
            import torch

            return torch.cuda.get_device_name(torch.device(device)) if device.startswith("cuda") else "cpu"
        if solver.startswith("jax"):
            from_module = load_peer("jax_scan")
            return str(from_module.jax_device(device).device_kind)
    except Exception:  # noqa: BLE001 - a name is only a label
        return None
    return None


def _release(solver: str) -> None:
    import gc

    gc.collect()
    if solver.startswith("torch") and "torch" in sys.modules:
        torch = sys.modules["torch"]
        if torch.cuda.is_available():
            torch.cuda.empty_cache()


def run_case(workload: str, solver: str, device: str = "cpu", repeats: int = 5, smoke: bool = False,
             horizon: int | None = None, reference: np.ndarray | None = None, budget_s: float | None = None,
             peers_dir=None, chunk: int | None = None, tolerance: float = 1e-4) -> tuple[dict, np.ndarray | None]:
    """Run one (workload, solver) case in this process: (record, V(·, 0) or None). `reference` is the
    engine's V(·, 0) to compare with; `chunk` forces a peer's inputs-per-block."""
    problem = WORKLOADS[workload].problem(smoke, horizon)
    record = _record(workload, solver, problem, device)
    value = None
    try:
        if solver == ENGINE:
            value = _run_engine(record, problem, device, repeats, budget_s)
        else:
            value = _run_peer(record, problem, solver, device, repeats, budget_s, peers_dir, chunk)
    except Exception as exc:  # noqa: BLE001 - one failing case must not stop the table
        if is_out_of_memory(exc):
            record["status"], record["message"] = "OOM", _short(exc)
        else:
            record["status"], record["message"] = "error", f"{type(exc).__name__}: {_short(exc)}"
            record["traceback"] = traceback.format_exc(limit=8)
        value = None
    finally:
        _release(solver)
    if value is not None and reference is not None and solver != ENGINE:
        record["max_abs_dv"], record["mask_mismatch"] = agreement(value, reference, float(problem.horizon), tolerance)
    return record, value


# --- running cases in their own processes ----------------------------------------------------------
def _package_parent() -> str:
    return str(Path(__file__).resolve().parent.parent)


def _worker_main(argv: Sequence[str] | None = None) -> int:
    """Child process of an isolated case: spec JSON path in, record JSON (and value .npy) out."""
    argv = list(sys.argv[1:] if argv is None else argv)
    with open(argv[0]) as f:
        spec = json.load(f)
    reference = np.load(spec["reference"]) if spec.get("reference") and os.path.exists(spec["reference"]) else None
    record, value = run_case(spec["workload"], spec["solver"], spec["device"], spec["repeats"], spec["smoke"],
                             spec.get("horizon"), reference, spec.get("budget_s"), spec.get("peers_dir"),
                             tolerance=spec.get("tolerance", 1e-4))
    if value is not None and spec.get("value_out"):
        import shutil

        folder = os.path.dirname(spec["value_out"]) or "."
        if shutil.disk_usage(folder).free > 3 * value.nbytes:
            np.save(spec["value_out"], value)
    with open(argv[1], "w") as f:
        json.dump(record, f)
    return 0


def _run_isolated(spec: dict, workdir: str, timeout: float | None, echo: bool) -> dict:
    import signal

    tag = f"{spec['workload']}.{spec['solver']}"
    spec_path = os.path.join(workdir, tag + ".spec.json")
    result_path = os.path.join(workdir, tag + ".result.json")
    with open(spec_path, "w") as f:
        json.dump(spec, f)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([_package_parent()] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    code = "import sys; from gbe_warp.bench import _worker_main; sys.exit(_worker_main())"
    log_path = os.path.join(workdir, tag + ".log")
    with open(log_path, "wb") as log:
        proc = subprocess.Popen([sys.executable, "-c", code, spec_path, result_path], env=env, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
        try:
            rc = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            rc = None
    with open(log_path, "rb") as f:
        log_text = f.read().decode(errors="replace")
    if echo and log_text.strip():
        sys.stderr.write(log_text)
    if os.path.exists(result_path):
        with open(result_path) as f:
            return json.load(f)
    problem = WORKLOADS[spec["workload"]].problem(spec["smoke"], spec.get("horizon"))
    record = _record(spec["workload"], spec["solver"], problem, spec["device"])
    tail = " | ".join(line.strip() for line in log_text.strip().splitlines()[-3:])
    if rc is None:
        record["status"], record["message"] = "timeout", f"killed after {timeout:g} s"
    elif is_out_of_memory(RuntimeError(log_text[-4000:])):
        record["status"], record["message"] = "OOM", f"process died (rc={rc}): {tail[-200:]}"
    else:
        record["status"], record["message"] = "error", f"process died (rc={rc}): {tail[-200:]}"
    return record


# --- the whole table -------------------------------------------------------------------------------
def parse_list(text: str | Sequence[str] | None, known: Sequence[str], groups: dict | None = None,
               what: str = "item") -> list[str]:
    if text is None:
        return list(groups["all"] if groups else known)
    items = text.split(",") if isinstance(text, str) else list(text)
    out: list[str] = []
    for item in (i.strip() for i in items):
        if not item:
            continue
        if groups and item in groups:
            out.extend(groups[item])
        elif item == "all":
            out.extend(known)
        elif item in known:
            out.append(item)
        else:
            raise ValueError(f"unknown {what} {item!r}; expected one of {', '.join(list(known) + list(groups or ()))}")
    return list(dict.fromkeys(out))


def run_benchmarks(workloads: Sequence[str] | str | None = None, solvers: Sequence[str] | str | None = None,
                   device: str = "cpu", repeats: int = 5, smoke: bool = False, horizon: int | None = None,
                   isolate: bool | None = None, case_timeout: float | None = None, budget_s: float | None = None,
                   deadline_s: float | None = None, peers_dir=None, progress: Callable[[str], None] | None = None,
                   echo_logs: bool = False, tolerance: float = 1e-4) -> list[dict]:
    """Run every (workload, solver) case and return one record per case (see `_record` for the keys;
    times in seconds, memory in bytes). The engine runs first in each workload so that the peers
    are compared with its V(·, 0). `isolate` (default: on for CUDA devices) runs each case in its
    own process; `case_timeout` kills a case after that many seconds; `budget_s` stops repeating a
    case once its timed runs took that long (at least one run); `deadline_s` skips the cases that
    would start after that many seconds."""
    workloads = parse_list(workloads, tuple(WORKLOADS), WORKLOAD_GROUPS, "workload")
    solvers = parse_list(solvers, SOLVERS, None, "solver")
    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    if isolate is None:
        isolate = str(device).startswith("cuda")
    peers_dir = str(peers_dir) if peers_dir else (str(default_peers_dir()) if default_peers_dir() else None)
    solvers = sorted(solvers, key=lambda s: SOLVERS.index(s))
    say = progress or (lambda line: None)
    records: list[dict] = []
    started = time.perf_counter()
    total = len(workloads) * len(solvers)
    with tempfile.TemporaryDirectory(prefix="gbe-bench-") as workdir:
        for w in workloads:
            reference = None
            reference_path = os.path.join(workdir, f"{w}.engine.npy")
            for s in solvers:
                index = len(records) + 1
                problem = WORKLOADS[w].problem(smoke, horizon)
                if deadline_s is not None and time.perf_counter() - started > deadline_s:
                    record = _record(w, s, problem, device)
                    record["status"], record["message"] = "skipped", f"past the {deadline_s:g} s deadline"
                    records.append(record)
                    say(f"[{index}/{total}] {w} · {s}: skipped (deadline)")
                    continue
                say(f"[{index}/{total}] {w} ({size_text(problem)}) · {s} …")
                case_started = time.perf_counter()
                if isolate:
                    spec = {"workload": w, "solver": s, "device": device, "repeats": repeats, "smoke": smoke,
                            "horizon": horizon, "budget_s": budget_s, "peers_dir": peers_dir, "tolerance": tolerance,
                            "reference": reference_path if s != ENGINE else None,
                            "value_out": reference_path if s == ENGINE and len(solvers) > 1 else None}
                    record = _run_isolated(spec, workdir, case_timeout, echo_logs)
                else:
                    record, value = run_case(w, s, device, repeats, smoke, horizon, reference, budget_s, peers_dir,
                                             tolerance=tolerance)
                    if s == ENGINE:
                        reference = value
                record["case_s"] = time.perf_counter() - case_started
                records.append(record)
                say(f"    {_status_text(record)}; {_fmt_seconds(record.get('sweep_s'))} per sweep"
                    f" ({record['case_s']:.1f} s in all)")
    _fill_speedups(records)
    return records


def _fill_speedups(records: list[dict]) -> None:
    engine = {r["workload"]: r["sweep_s"] for r in records if r["solver"] == ENGINE and r.get("sweep_s")}
    for r in records:
        if r["solver"] != ENGINE and r.get("sweep_s") and engine.get(r["workload"]):
            r["speedup"] = r["sweep_s"] / engine[r["workload"]]


def failures(records: Sequence[dict], tolerance: float = 1e-4) -> list[str]:
    """Cases that errored or whose V(·, 0) disagrees with the engine (for CI's smoke check)."""
    out = []
    for r in records:
        name = f"{r['workload']} · {r['solver']}"
        if r["status"] in ("error", "timeout"):
            out.append(f"{name}: {r['status']}: {r['message']}")
        elif r["status"] == "ok" and r["solver"] != ENGINE:
            if r["max_abs_dv"] is None:
                continue
            if r["max_abs_dv"] > tolerance or r["mask_mismatch"]:
                out.append(f"{name}: disagrees with the engine: max |ΔV| = {r['max_abs_dv']:.3g}, "
                           f"{r['mask_mismatch']} infeasible-mask mismatches")
    return out


# --- output --------------------------------------------------------------------------------------------
def _fmt_seconds(value) -> str:
    if value is None:
        return "—"
    if value >= 100:
        return f"{value:.0f} s"
    if value >= 1:
        return f"{value:.2f} s"
    return f"{value * 1e3:.3g} ms"


def _fmt(value, spec: str, scale: float = 1.0) -> str:
    if value is None:
        return "—"
    return format(value * scale if scale != 1.0 else value, spec)


def _status_text(r: dict) -> str:
    if r["status"] == "ok":
        return "ok"
    return f"{r['status']} ({r['message']})" if r["message"] else r["status"]


def environment(device: str) -> dict:
    from ._version import __version__

    return {
        "gbe_warp": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "device": device,
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }


def format_markdown(records: Sequence[dict], meta: dict | None = None) -> str:
    lines = []
    names = sorted({r["device_name"] for r in records if r.get("device_name")})
    versions: dict = {}
    for r in records:
        versions.update(r.get("versions") or {})
    if meta:
        lines.append(f"Device: {meta.get('device')} ({', '.join(names) or 'unknown'}); gbe-warp {meta.get('gbe_warp')}, "
                     + ", ".join(f"{k} {v}" for k, v in sorted(versions.items())) + f"; {meta.get('date')}")
        lines.append("")
    lines.append("| workload | solver | sweep | ms/step | G pairs/s | peak GiB | set-up s | warm-up s | "
                 "max abs ΔV | mask ≠ | runs | engine faster | status |")
    lines.append("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    for r in records:
        lines.append(
            "| " + " | ".join([
                f"{r['workload']} ({r['size']})",
                r["solver"],
                _fmt_seconds(r.get("sweep_s")),
                _fmt(r.get("step_ms"), ".3g"),
                _fmt(r.get("pairs_per_s"), ".3g", 1e-9),
                _fmt(r.get("peak_bytes"), ".2f", 1.0 / (1 << 30)),
                _fmt(r.get("setup_s"), ".2f"),
                _fmt(r.get("warmup_s"), ".2f"),
                "ref" if r["solver"] == ENGINE and r["status"] == "ok" else _fmt(r.get("max_abs_dv"), ".2g"),
                "" if r["solver"] == ENGINE else _fmt(r.get("mask_mismatch"), "d"),
                str(r.get("runs") or 0),
                "" if r.get("speedup") is None else f"{r['speedup']:.1f}×",
                _status_text(r).replace("|", "/"),
            ]) + " |"
        )
    lines.append("")
    lines.append("sweep: median over the timed runs of the whole backward sweep (terminal + T steps, device "
                 "synchronised, warm-up excluded); G pairs/s = nodes × inputs × T / sweep / 10⁹; peak: device "
                 "memory high-water of the case (engine: Warp mempool or its memory plan); set-up: engine "
                 "allocation + graph capture, peers' precomputation (W for torch_sparse); warm-up: first run "
                 "(compilation for torch_compile and jax_scan); engine faster: peer sweep / engine sweep.")
    return "\n".join(lines) + "\n"


def format_json(records: Sequence[dict], meta: dict | None = None) -> str:
    return json.dumps({"meta": meta or {}, "results": list(records)}, indent=2, default=float) + "\n"


# --- command line --------------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `gbe-warp bench` (also `python tools/bench.py`)."""
    parser.add_argument("--device", default="cpu", help="cpu, cuda or cuda:N (default cpu)")
    parser.add_argument("--workloads", default=None,
                        help="comma-separated: " + ", ".join(WORKLOADS) + "; or 'paper' (the first three) or "
                             "'all' (default)")
    parser.add_argument("--solvers", default=None, help="comma-separated: " + ", ".join(SOLVERS) + " (default all)")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per case; the median is reported (default 5)")
    parser.add_argument("--smoke", action="store_true",
                        help="tiny sizes for a CPU smoke test; exits 1 if a peer disagrees with the engine")
    parser.add_argument("--horizon", type=int, default=None, help="override every workload's horizon T")
    parser.add_argument("--format", choices=("markdown", "json"), default="markdown", help="output format")
    parser.add_argument("--output", "-o", default=None,
                        help="also write the results to this file: JSON if it ends in .json, else markdown")
    iso = parser.add_mutually_exclusive_group()
    iso.add_argument("--isolate", dest="isolate", action="store_true", default=None,
                     help="run each case in its own process (default on CUDA)")
    iso.add_argument("--no-isolate", dest="isolate", action="store_false", help="run every case in this process")
    parser.add_argument("--case-timeout", type=float, default=None,
                        help="with --isolate: kill a case after this many seconds and report 'timeout'")
    parser.add_argument("--budget-s", type=float, default=None,
                        help="stop repeating a case once its timed runs took this long (at least one run)")
    parser.add_argument("--deadline-s", type=float, default=None,
                        help="skip the cases that would start after this many seconds")
    parser.add_argument("--tolerance", type=float, default=1e-4, help="--smoke: largest accepted max |ΔV| (default 1e-4)")
    parser.add_argument("--peers-dir", default=None, help="folder of the peers (default: tools/peers of the checkout)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    parser.add_argument("--show-logs", action="store_true", help="with --isolate: print each case's output")


def run(args: argparse.Namespace) -> int:
    """Run the benchmarks from parsed arguments; print the table; 0 ok, 1 smoke check failed, 2 bad input."""
    def progress(line: str) -> None:
        if not args.quiet:
            print(line, file=sys.stderr, flush=True)

    try:
        records = run_benchmarks(args.workloads, args.solvers, args.device, args.repeats, args.smoke, args.horizon,
                                 args.isolate, args.case_timeout, args.budget_s, args.deadline_s, args.peers_dir,
                                 progress, args.show_logs, args.tolerance)
    except ValueError as exc:
        print(f"gbe-warp bench: {exc}", file=sys.stderr)
        return 2
    meta = environment(args.device)
    meta["argv"] = sys.argv
    text = format_json(records, meta) if args.format == "json" else format_markdown(records, meta)
    sys.stdout.write(text)
    if args.output:
        as_json = str(args.output).endswith(".json")
        Path(args.output).write_text(format_json(records, meta) if as_json else format_markdown(records, meta))
    if args.smoke:
        bad = failures(records, args.tolerance)
        for line in bad:
            print(f"gbe-warp bench: {line}", file=sys.stderr)
        return 1 if bad else 0
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="gbe-warp bench", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
