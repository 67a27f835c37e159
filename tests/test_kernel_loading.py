"""What a solve compiles before its first step (gbe_warp/sweep.py, gbe_warp/_warp.py): the step's
kernels, and with them the rollout kernel of the problem's listed starts — all in one parallel
load, so that the first `gbe-warp solve` does not compile the rollout afterwards."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
import warp as wp

import gbe_warp as gbe
import gbe_warp.sweep as sweep_module
from gbe_warp._warp import load_kernels
from gbe_warp.rollout import rollout_kernel

from test_plans import PROBLEMS


@pytest.fixture
def loaded(monkeypatch):
    """The kernels each Sweep hands to load_kernels, one list per Sweep."""
    calls = []

    def recording(kernels, device):
        calls.append(list(kernels))
        load_kernels(kernels, device)

    monkeypatch.setattr(sweep_module, "load_kernels", recording)
    return calls


def _with_starts():
    problem = PROBLEMS["dubins"]()[0]
    return problem.replace(starts=((-0.6, 0.5, 1.0), (0.2, -0.7, 4.0)))


@pytest.mark.parametrize("keep, source", [("values", "values"), ("policy", "policy")])
def test_the_rollout_of_listed_starts_compiles_with_the_step(loaded, keep, source):
    problem = _with_starts()
    solution = gbe.solve(problem, device="cpu", keep=keep)
    (kernels,) = loaded
    expected = rollout_kernel(problem, solution.plan, source)
    assert expected in kernels, [k.key for k in kernels]
    assert kernels[0] is not expected  # the step's kernel first: the largest compile starts first
    trajectories = solution.rollout()
    assert len(trajectories) == 2 and all(len(t.states) >= 1 for t in trajectories)


def test_no_rollout_kernel_without_starts_or_history(loaded):
    problem = PROBLEMS["dubins"]()[0]
    assert not problem.starts
    gbe.solve(problem, device="cpu", keep="values")
    gbe.solve(_with_starts(), device="cpu", keep="final")  # nothing kept to roll out from
    assert len(loaded) == 2
    for kernels in loaded:
        assert not any("rollout" in k.key for k in kernels), [k.key for k in kernels]


def test_a_converging_solve_compiles_its_iteration_and_rollout_kernels(loaded):
    from gbe_warp.kernels.convergence import build_change_kernel, build_raise_cap_kernel, build_unreachable_kernel

    problem = _with_starts()
    solution = gbe.solve(problem, device="cpu", until_converged=True, max_steps=200)
    (kernels,) = loaded
    for kernel in (build_change_kernel(), build_raise_cap_kernel(), build_unreachable_kernel(),
                   rollout_kernel(problem, solution.plan, "values")):
        assert kernel in kernels, (kernel.key, [k.key for k in kernels])
    assert len(solution.rollout()) == 2


def test_load_kernels_takes_each_module_once(monkeypatch):
    problem = PROBLEMS["dubins"]()[0]
    kernel = rollout_kernel(problem, gbe.solve(problem, device="cpu", keep="final").plan, "values")
    seen = []
    monkeypatch.setattr(wp, "force_load", lambda device, modules, max_workers: seen.append((modules, max_workers)))
    load_kernels([kernel, None, kernel], "cpu")
    assert seen == [([kernel.module], 0)]


def test_the_cpu_objects_name_is_settled_before_the_parallel_load():
    """Warp 1.20.1 names a CPU object after a target hash it reads from its native library on first
    use; first used by load_kernels' worker threads at once, one can cache an empty LLVM version,
    and that process then names every object differently and compiles what other processes had
    cached (gbe_warp/_warp.py). So gbe_warp's set-up computes the hash on one thread: in a fresh
    interpreter, after it, Warp's cached version is filled in and the key names the target."""
    code = ("import gbe_warp._warp as w; w.init(); import warp; from warp._src import context as c; "
            "print(repr(c._cpu_toolchain_version_cache)); print(warp.get_cpu_kernel_cache_key())")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-1000:]
    version, key = done.stdout.split()[-2:]
    assert version not in ("None", "''") and version.strip("'")[0].isdigit(), version
    assert key.rsplit("-", 1)[-1].isalnum() and len(key.rsplit("-", 1)[-1]) == 8, key


def test_a_second_process_compiles_nothing(tmp_path):
    """Solved once into an empty kernel cache, the same problem solved by further fresh processes
    loads every module from it (a process naming its objects otherwise would compile again)."""
    code = ("import gbe_warp as gbe; from test_plans import PROBLEMS; "
            "s = gbe.solve(PROBLEMS['dubins']()[0], device='cpu', keep='final'); print(s.timings['compile_s'])")
    env = dict(os.environ, WARP_CACHE_PATH=str(tmp_path / "cache"), PYTHONPATH=str(Path(__file__).parent))
    compiles = []
    for _ in range(4):
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
        assert done.returncode == 0, done.stderr[-1000:]
        compiles.append(float(done.stdout.split()[-1]))
    assert compiles[0] > 1.0 and max(compiles[1:]) < 1.0, compiles  # compiling takes seconds, loading 0.2 s
