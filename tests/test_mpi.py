"""Distributed solves through real MPI ranks (`mpiexec -n 2`, MPICH or Open MPI with mpi4py; CI
installs both): values, policies and rollouts bit-identical to one process on the issue's
problems — Dubins (periodic heading), the point mass among moving spheres (uneven slabs), 4-D
and 6-D double integrators, a halo wider than a slab, a periodic axis 0, a game, a fixed point — the CLI's
result file identical to one process's, and a rank that hangs ending the job with one line."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
MPIEXEC = shutil.which("mpiexec")


def _mpi_missing() -> str | None:
    try:
        import mpi4py  # noqa: F401
    except ImportError:
        return "mpi4py is not installed (pip install mpi4py mpich)"
    return None if MPIEXEC else "no mpiexec on PATH (pip install mpich)"


_MISSING = _mpi_missing()
if _MISSING and os.environ.get("CI"):  # CI installs MPI: a skip there would hide the whole feature
    raise RuntimeError(f"test_mpi: {_MISSING}, but CI must run these tests (.ci/run installs mpi4py and mpich)")
pytestmark = pytest.mark.skipif(_MISSING is not None, reason=_MISSING or "")


def _mpiexec(ranks: int, *command: str, timeout: float = 400, env: dict | None = None) -> subprocess.CompletedProcess:
    environment = {**os.environ, "GBE_THREADS": "1", **(env or {})}
    return subprocess.run([MPIEXEC, "-n", str(ranks), *command], capture_output=True, text=True, timeout=timeout,
                          env=environment, cwd=HERE.parent)


def test_two_ranks_bit_identical_to_one_process():
    cases = ["dubins", "point_mass_moving", "double_integrator_4d", "double_integrator_6d", "drift_short", "ring",
             "air3d", "pendulum_converge"]
    run = _mpiexec(2, sys.executable, str(HERE / "_mpi_solve.py"), *cases)
    assert run.returncode == 0, run.stderr[-2000:]
    lines = [json.loads(line) for line in run.stdout.splitlines() if line.startswith("{")]
    assert [line["case"] for line in lines] == cases
    for line in lines:
        assert line["ranks"] == 2 and line["diffs"] == [], line
    short = next(line for line in lines if line["case"] == "drift_short")
    assert short["halo_layers"][1] == 3  # wider than the second rank's slab of 2 layers


def test_the_cli_under_mpiexec_writes_the_one_process_result(tmp_path):
    scene = HERE.parent / "scenes" / "dubins.toml"
    one, many = tmp_path / "one.npz", tmp_path / "many.npz"
    single = subprocess.run([sys.executable, "-m", "gbe_warp", "solve", str(scene), "--horizon", "4", "-q",
                             "-o", str(one)], capture_output=True, text=True, timeout=300)
    assert single.returncode == 0, single.stderr
    run = _mpiexec(2, sys.executable, "-m", "gbe_warp", "solve", str(scene), "--horizon", "4", "-o", str(many))
    assert run.returncode == 0, run.stderr[-2000:]
    assert "2 MPI ranks" in run.stdout and run.stdout.count("wrote") == 1  # rank 0 alone reports
    a, b = np.load(one), np.load(many)
    arrays = [k for k in a.files if a[k].dtype.kind in "fiub"]
    assert "value" in arrays and set(a.files) == set(b.files)
    for key in arrays:
        assert np.array_equal(a[key], b[key]), key


def test_the_cli_splits_the_result_into_part_files_read_as_one(tmp_path):
    """--split-result: each rank writes its slab of V(., 0), rank 0 the index; rollouts handed
    between the ranks; read_result gives the one-process result file's arrays."""
    import gbe_warp as gbe

    scene = HERE.parent / "scenes" / "dubins.toml"
    one, many = tmp_path / "one.npz", tmp_path / "many.npz"
    single = subprocess.run([sys.executable, "-m", "gbe_warp", "solve", str(scene), "--horizon", "4", "-q",
                             "-o", str(one)], capture_output=True, text=True, timeout=300)
    assert single.returncode == 0, single.stderr
    run = _mpiexec(2, sys.executable, "-m", "gbe_warp", "solve", str(scene), "--horizon", "4", "--split-result",
                   "-o", str(many))
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.count("wrote") == 1 and "in 2 part files beside it" in run.stdout
    assert len(list(tmp_path.glob("many.part*of2.*.npz"))) == 2
    a, b = gbe.read_result(one), gbe.read_result(many)
    assert np.array_equal(a["value"], b["value"])
    assert len(a["rollouts"]) == len(b["rollouts"]) > 0
    for p, q in zip(a["rollouts"], b["rollouts"]):
        assert np.array_equal(p["states"], q["states"]) and np.array_equal(p["inputs"], q["inputs"])
    # the same summary as one process's (but for the ranks and where the result is)
    single_summary = subprocess.run([sys.executable, "-m", "gbe_warp", "solve", str(scene), "--horizon", "4",
                                     "-o", str(one)], capture_output=True, text=True, timeout=300).stdout
    assert [line for line in single_summary.splitlines() if "V(.,0)" in line] == \
        [line for line in run.stdout.splitlines() if line.startswith("  V(.,0)")]


def test_a_bad_scene_under_mpiexec_is_one_line_from_rank_0(tmp_path):
    scene = tmp_path / "bad.toml"
    scene.write_text((HERE.parent / "scenes" / "dubins.toml").read_text().replace("points = [60, 60, 60]",
                                                                                    "points = [60, 60, -3]"))
    run = _mpiexec(2, sys.executable, "-m", "gbe_warp", "solve", str(scene), "-o", str(tmp_path / "x.npz"))
    assert run.returncode == 2
    errors = [line for line in run.stderr.splitlines() if line.startswith("gbe-warp: error:")]
    assert len(errors) == 1 and "states.points" in errors[0], run.stderr


def test_a_rank_that_hangs_ends_the_job_with_one_line():
    run = _mpiexec(2, sys.executable, str(HERE / "_mpi_solve.py"), "--hang-rank", "1", timeout=120,
                   env={"GBE_MPI_TIMEOUT_S": "3"})
    assert run.returncode != 0
    errors = [line for line in run.stderr.splitlines() if line.startswith("gbe-warp: error:")]
    assert len(errors) == 1 and "rank 0: no host name from rank 1 within 3 s" in errors[0], run.stderr


def test_mpi_is_asked_whether_it_is_cuda_aware():
    """The pip MPICH is built without CUDA: MPIX_Query_cuda_support (found in the loaded library,
    not None) says so, and the halo of a GPU rank goes through host buffers."""
    from mpi4py import MPI

    from gbe_warp.ranks import _mpi_cuda_support, cuda_aware

    assert MPI.Get_library_version()  # MPI is loaded in this process
    assert _mpi_cuda_support() is False and cuda_aware(MPI.COMM_WORLD) is False
