"""The benchmark harness (tools/benchmarks) and its peers (tools/peers), CPU smoke sizes only.

Every peer must reproduce the engine's V(·, 0) to float32 rounding (docs/semantics.md): max |ΔV|
≤ 1e-4 and the same nodes at the infeasible value. Benchmarks are never timed here."""

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import gbe_warp as gbe

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))
import benchmarks as bench  # noqa: E402
TOLERANCE = 1e-4

HAS_TORCH = importlib.util.find_spec("torch") is not None
HAS_JAX = importlib.util.find_spec("jax") is not None
needs_torch = pytest.mark.skipif(not HAS_TORCH, reason="PyTorch is not installed (pip install torch --index-url "
                                                        "https://download.pytorch.org/whl/cpu)")
needs_jax = pytest.mark.skipif(not HAS_JAX, reason="JAX is not installed (pip install jax)")

# Each peer on the workloads that exercise its code paths: periodic heading and trig (dubins),
# grid-aligned moves that snap onto nodes and moving obstacles (point_mass_moving), a linear
# model in 6-D with 64 corners (double_integrator_6d). torch.compile only on one: it compiles
# for ~20 s per graph on a CPU.
CASES = [
    ("torch_eager", "dubins"), ("torch_eager", "point_mass_moving"), ("torch_eager", "double_integrator_6d"),
    ("torch_sparse", "dubins"), ("torch_sparse", "point_mass"), ("torch_sparse", "point_mass_moving"),
    ("torch_sparse", "double_integrator_6d"),
    ("jax_scan", "dubins"), ("jax_scan", "point_mass_moving"), ("jax_scan", "double_integrator_6d"),
    ("torch_compile", "point_mass_moving"),
]
MARKS = {"torch_eager": needs_torch, "torch_compile": needs_torch, "torch_sparse": needs_torch, "jax_scan": needs_jax}

_ENGINE: dict = {}


def engine_value(workload: str) -> np.ndarray:
    if workload not in _ENGINE:
        record, value = bench.run_case(workload, "engine", repeats=1, smoke=True)
        assert record["status"] == "ok", record
        _ENGINE[workload] = value
    return _ENGINE[workload]


def check_agrees(record: dict, value: np.ndarray, reference: np.ndarray) -> None:
    assert record["status"] == "ok", record.get("traceback") or record
    assert value.shape == reference.shape
    assert np.all(np.isfinite(value))
    assert record["max_abs_dv"] is not None and record["max_abs_dv"] <= TOLERANCE, record
    assert record["mask_mismatch"] == 0, record
    assert np.max(np.abs(value - reference)) <= TOLERANCE


@pytest.mark.parametrize("peer,workload", [pytest.param(p, w, marks=MARKS[p], id=f"{p}-{w}") for p, w in CASES])
def test_peer_agrees_with_engine(peer, workload):
    reference = engine_value(workload)
    T = bench.WORKLOADS[workload].problem(True).horizon
    # The 6-D smoke grid has 4 points per velocity axis: most cells there touch a state whose every
    # move leaves the grid (a dead end, docs/semantics.md), so few nodes arrive within T = 4.
    share = 0.03 if workload == "double_integrator_6d" else 0.3
    assert np.count_nonzero(reference < T) > share * reference.size, "the smoke case must be non-trivial"
    assert np.count_nonzero(reference != np.round(reference)) > (share * 2 / 3) * reference.size
    record, value = bench.run_case(workload, peer, repeats=1, smoke=True, reference=reference)
    check_agrees(record, value, reference)
    assert record["runs"] == 1 and record["sweep_s"] > 0 and record["pairs_per_s"] > 0


@pytest.mark.parametrize("peer,workload,chunk", [
    pytest.param("torch_eager", "dubins", 4, marks=needs_torch, id="torch_eager-blocks"),
    pytest.param("torch_sparse", "point_mass_moving", 5, marks=needs_torch, id="torch_sparse-blocks"),
    pytest.param("jax_scan", "dubins", 4, marks=needs_jax, id="jax_scan-blocks"),
])
def test_peer_input_blocks(peer, workload, chunk):
    """Inputs in several blocks (the last one padded) give the same V as all at once."""
    reference = engine_value(workload)
    record, value = bench.run_case(workload, peer, repeats=1, smoke=True, reference=reference, chunk=chunk)
    check_agrees(record, value, reference)
    assert "block" in record["notes"]


@needs_torch
def test_torch_peer_clamped_axes():
    """Clamped axes (a wall the state slides along) as the engine does them; the Dubins scene
    has them, the same problem without them is checked too."""
    problem = bench.WORKLOADS["dubins"].problem(True)
    grid = problem.grid
    assert grid.clamped == (True, True, False)
    problem = problem.replace(grid=gbe.Grid(grid.lower, grid.upper, grid.points, grid.periodic))
    reference = gbe.solve(problem, "cpu", keep="final").value(0)
    bench.load_peers()
    from gbe_bench_peers import common, torch_eager  # registered by load_peers

    peer = torch_eager.Peer(common.PeerProblem.from_problem(problem), "cpu")
    value = peer.to_numpy(peer.sweep())
    assert np.max(np.abs(value - reference)) <= TOLERANCE


def test_peer_problem_rounds_like_the_engine():
    bench.load_peers()
    from gbe_bench_peers.common import PeerProblem

    problem = bench.WORKLOADS["dubins"].problem(True)
    p = PeerProblem.from_problem(problem)
    assert p.shape == problem.grid.points and p.input_count == problem.input_count
    assert p.inv_spacing.dtype == np.float32 and p.inv_spacing[0] == np.float32(1.0 / problem.grid.spacing[0])
    assert p.one_minus_snap == float(np.float32(1.0) - np.float32(1e-4))
    assert len(p.obstacles.sphere_axes) == 15 and set(p.obstacles.sphere_axes) == {2}
    assert p.target.box_axes == (2,)
    with pytest.raises(NotImplementedError, match="min_time"):
        PeerProblem.from_problem(problem.replace(objective=gbe.objectives.additive(), target=gbe.Region()))


def test_out_of_memory_is_reported_not_raised(monkeypatch):
    """A peer that cannot fit is skipped with 'OOM' before it allocates; the harness goes on."""
    pytest.importorskip("torch")
    bench.load_peers()
    from gbe_bench_peers import torch_eager

    monkeypatch.setattr(torch_eager, "free_bytes", lambda device: 1 << 20)
    record, value = bench.run_case("dubins", "torch_eager", repeats=1, smoke=True)
    assert value is None
    assert record["status"] == "OOM" and "needs" in record["message"], record
    assert "OOM (needs" in bench.format_markdown([record])


def test_out_of_memory_errors_are_recognised():
    assert bench.is_out_of_memory(MemoryError())
    assert bench.is_out_of_memory(RuntimeError("RESOURCE_EXHAUSTED: Out of memory while trying to allocate"))
    assert bench.is_out_of_memory(RuntimeError("CUDA out of memory. Tried to allocate 2.00 GiB"))
    assert not bench.is_out_of_memory(ValueError("shapes do not match"))
    if HAS_TORCH:
        import torch

        assert bench.is_out_of_memory(torch.cuda.OutOfMemoryError("boom"))


def test_agreement_counts_mask_mismatches_beyond_rounding():
    T = 10.0
    ref = np.array([1.0, 2.5, T, T, 9.99999, np.inf])
    same = ref + np.array([0, 1e-6, 0, -2e-6, 1e-6, 0])
    dv, mismatch = bench.agreement(same, ref, T)
    assert dv == pytest.approx(2e-6) and mismatch == 0
    worse = ref.copy()
    worse[2] = 7.0  # engine: infeasible, peer: reaches the target
    dv, mismatch = bench.agreement(worse, ref, T)
    assert dv == pytest.approx(3.0) and mismatch == 1
    # Rounding is relative: at a cap of 50 (Dubins), 1.8e-4 below it is float32's, a step is not.
    ref = np.array([50.0, 50.0, 3.0])
    dv, mismatch = bench.agreement(np.array([49.99982, 49.0, 3.0]), ref, 50.0)
    assert dv == pytest.approx(1.0) and mismatch == 1


def test_workloads_full_sizes():
    """The full sizes of issue 5 (built, not solved); the paper's are the bundled scenes."""
    sizes = {name: w.problem(False) for name, w in bench.WORKLOADS.items()}
    for name in ("dubins", "point_mass", "point_mass_moving"):
        scene = gbe.load_scene(ROOT / "scenes" / f"{name}.toml")
        assert same_problem(sizes[name], scene), name
    d = sizes["dubins"]
    assert d.grid.points == (60, 60, 60) and d.input_count == 100 and d.horizon == 50
    assert len(d.obstacles.spheres) == 15 and d.grid.periodic == (False, False, True)
    pm = sizes["point_mass"]
    assert pm.grid.points == (40,) * 3 and pm.input_count == 125 and pm.horizon == 60 and len(pm.obstacles.spheres) == 35
    assert not pm.obstacles.moving and sizes["point_mass_moving"].obstacles.moving
    large = sizes["dubins_large"]
    assert large.grid.points == (128,) * 3 and large.input_count == 100
    assert large.obstacles == d.obstacles and large.grid.clamped == d.grid.clamped
    six = sizes["double_integrator_6d"]
    assert six.grid.size == 32**6 >= 10**9 and six.input_count == 27 and 10 <= six.horizon <= 20
    assert bench.parse_list("paper", tuple(bench.WORKLOADS), bench.WORKLOAD_GROUPS) == \
        ["dubins", "point_mass", "point_mass_moving"]
    with pytest.raises(ValueError, match="unknown solver"):
        bench.parse_list("engine,numba", bench.SOLVERS, what="solver")


def same_problem(a, b) -> bool:
    return (a.grid == b.grid and np.array_equal(a.inputs, b.inputs) and a.dynamics == b.dynamics
            and a.objective == b.objective and a.horizon == b.horizon and a.obstacles == b.obstacles
            and a.target == b.target and a.keep_in == b.keep_in)


@pytest.mark.parametrize("name", list(bench.WORKLOADS))
def test_smoke_sizes_shrink_only_grid_inputs_and_horizon(name):
    full, smoke = bench.WORKLOADS[name].problem(False), bench.WORKLOADS[name].problem(True)
    assert smoke.grid.size < full.grid.size and smoke.horizon < full.horizon
    assert smoke.input_count <= full.input_count
    assert smoke.name == full.name and smoke.dynamics.name == full.dynamics.name
    assert (smoke.grid.lower, smoke.grid.upper) == (full.grid.lower, full.grid.upper)
    assert (smoke.grid.periodic, smoke.grid.clamped) == (full.grid.periodic, full.grid.clamped)
    assert smoke.objective == full.objective and smoke.target == full.target
    if name != "double_integrator_6d":  # the 6-D smoke size has a longer dt: another model
        assert smoke.dynamics == full.dynamics and smoke.obstacles == full.obstacles


def test_markdown_and_json_output():
    problem = bench.WORKLOADS["dubins"].problem(True)
    engine = bench.new_record("dubins", "engine", problem, "cpu")
    engine.update(sweep_s=0.01, runs=5, step_ms=1.25, pairs_per_s=1e9, peak_bytes=1 << 30,
                  notes="obstacles hoisted, input runs")
    peer = bench.new_record("dubins", "torch_eager", problem, "cpu")
    peer.update(sweep_s=0.1, runs=5, max_abs_dv=1e-6, mask_mismatch=0)
    oom = bench.new_record("dubins", "torch_sparse", problem, "cpu")
    oom.update(status="OOM", message="needs ≈99.0 GiB (estimate), 79.0 GiB free")
    records = [engine, peer, oom]
    bench.fill_speedups(records)
    assert peer["speedup"] == pytest.approx(10.0)
    text = bench.format_markdown(records, bench.environment("cpu"))
    assert "| dubins (14×12×16 × 9, T=8) | engine |" in text and "10.0×" in text and "OOM (needs" in text
    assert "Engine plans: dubins: obstacles hoisted, input runs." in text
    data = json.loads(bench.format_json(records, {"device": "cpu"}))
    assert [r["solver"] for r in data["results"]] == ["engine", "torch_eager", "torch_sparse"]
    assert bench.failures(records) == []
    peer["max_abs_dv"] = 0.5
    assert bench.failures(records)


BLOCKER = textwrap.dedent("""
    import sys
    class _Absent:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("trimesh", "meshcat", "tqdm"):
                raise ImportError(f"{name} is absent on the GPU machine")
            return None
    sys.meta_path.insert(0, _Absent())
""")


@needs_torch
def test_tools_bench_smoke_isolated_without_optional_packages(tmp_path):
    """tools/bench.py from the checkout, trimesh/meshcat/tqdm absent, each case in its own process."""
    (tmp_path / "sitecustomize.py").write_text(BLOCKER)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), env.get("PYTHONPATH", "")])
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "bench.py"), "--smoke", "--isolate", "--workloads", "point_mass",
         "--solvers", "engine,torch_eager,torch_sparse", "--repeats", "2", "--format", "json", "-o", str(out),
         "--quiet"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads(out.read_text())
    rows = {r["solver"]: r for r in data["results"]}
    assert set(rows) == {"engine", "torch_eager", "torch_sparse"}
    assert all(r["status"] == "ok" for r in rows.values()), rows
    assert rows["engine"]["runs"] == 2 and rows["engine"]["peak_bytes"] > 0
    for name in ("torch_eager", "torch_sparse"):
        assert rows[name]["max_abs_dv"] <= TOLERANCE and rows[name]["mask_mismatch"] == 0
        assert rows[name]["speedup"] is not None


def test_cli_smoke_in_process(capsys):
    """`run(args)` as `gbe-warp bench --smoke` calls it: markdown table, exit code 0."""
    import argparse

    parser = argparse.ArgumentParser()
    bench.add_arguments(parser)
    solvers = "engine,torch_eager" if HAS_TORCH else "engine"
    args = parser.parse_args(["--smoke", "--workloads", "dubins", "--solvers", solvers, "--repeats", "1", "--quiet"])
    assert bench.run(args) == 0
    out = capsys.readouterr().out
    assert out.count("| dubins (14×12×16 × 9, T=8) |") == len(solvers.split(","))
    bad = parser.parse_args(["--workloads", "nope", "--quiet"])
    assert bench.run(bad) == 2


def test_engine_record_names_its_plan():
    record, value = bench.run_case("dubins", "engine", repeats=1, smoke=True)
    plan = gbe.plan_step(bench.WORKLOADS["dubins"].problem(True), "cpu")
    assert record["status"] == "ok" and record["notes"] == plan.describe() and record["plan"] == plan.as_dict()
    assert record["peak_bytes"] > 0 and record["peak_source"] == "engine memory plan"
    json.dumps(record)


def test_gbe_warp_bench_runs_the_checkout_harness(capfd, monkeypatch, tmp_path):
    """`gbe-warp bench` loads tools/bench.py of the checkout; without one it says so in one line."""
    from gbe_warp import cli

    code = cli.main(["bench", "--smoke", "--workloads", "dubins", "--solvers", "engine", "--repeats", "1",
                     "--format", "json", "--quiet"])
    out, err = capfd.readouterr()
    assert code == 0, err
    assert [r["solver"] for r in json.loads(out)["results"]] == ["engine"]
    assert cli.main(["bench", "--help"]) == 0 and "--workloads" in capfd.readouterr().out
    for argv in (["bench", "--repeats", "many"], ["bench", "--workloads", "nope", "--quiet"]):
        code = cli.main(argv)
        err = capfd.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1, err
    monkeypatch.setattr(cli, "REPO_ROOT", tmp_path)
    code = cli.main(["bench", "--smoke"])
    err = capfd.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "source checkout" in err, err


def load_tool(name: str):
    spec = importlib.util.spec_from_file_location(f"_tool_{name}", ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("name", list(bench.WORKLOADS))
def test_gpu_check_ablation_plans_fit(name):
    """tools/gpu_check.py --ablation: the plain plan and each optimisation switched off alone are
    plans plan_step takes, each differing from the engine's in what its name says."""
    gpu_check = load_tool("gpu_check")
    problem = bench.WORKLOADS[name].problem(True)
    plan = gbe.plan_step(problem, "cpu")
    plain = gpu_check.plain_plan(problem, "cpu").as_dict()
    assert plain["interpolation"] == "blend" and plain["obstacles"] in ("each", "none") and not plain["table_axes"]
    variants = gpu_check.ablations(plan)
    assert ("no_tables" in variants) is bool(plan.table_axes) and "obstacles_each" in variants
    assert bool(plan.table_axes) or plan.interpolation.value == "passes"  # the passes read tables of their own
    for overrides in variants.values():
        changed = gbe.plan_step(problem, "cpu", **overrides)
        assert changed != plan


def test_kernel_report_reads_registers_from_the_cubin(tmp_path):
    """tools/kernel_report.py: the Dubins step compiled for sm_90 by Warp's NVRTC (no GPU needed)
    reports a register count in the range a GPU allows, and a frame size."""
    import warp as wp

    spec = importlib.util.spec_from_file_location("kernel_report", ROOT / "tools" / "kernel_report.py")
    report = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(report)
    plan, kernels = report.workload_kernels(bench.WORKLOADS["dubins"].problem(smoke=True))
    assert plan.as_dict()["obstacles"] == "hoist" and plan.as_dict()["input_blocks"] > 1
    try:
        wp.compile_aot_module(kernels[0].module, arch=90, module_dir=tmp_path, use_ptx=False)
    except Exception as exc:  # a Warp build without NVRTC
        pytest.skip(f"no CUDA compiler in this Warp: {exc}")
    rows = [row for cubin in tmp_path.glob("*.cubin") for row in report.cubin_report(cubin)]
    assert rows and all(16 <= row["registers"] <= 255 and row["frame_bytes"] >= 0 for row in rows)
    assert rows[0]["kernel"].startswith("gbe_step")  # the smoke grid is small: the split kernels
    assert len(kernels) == 2


@pytest.mark.parametrize("blocks", [1, 2])
def test_the_runs_step_compiles_within_its_launch_bounds(tmp_path, blocks):
    """kernels/step.py RUNS_BOUNDS reaches the compiled step over input runs (Dubins, unsplit and
    the split's partial kernel, sm_90 by Warp's NVRTC): its registers fit 5 blocks of 256 an SM
    (92 without)."""
    import warp as wp

    import gbe_warp as gbe
    from gbe_warp.kernels.step import RUNS_BOUNDS, build_step_kernels

    spec = importlib.util.spec_from_file_location("kernel_report", ROOT / "tools" / "kernel_report.py")
    report = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(report)
    problem = bench.WORKLOADS["dubins"].problem(smoke=True)
    plan = gbe.plan_step(problem, "cuda:0", input_blocks=blocks)
    assert plan.interpolation.value == "runs" and plan.input_blocks == blocks
    stage, _, empty = problem.objective.funcs(3, 1)
    kernel = build_step_kernels(3, 1, problem.dynamics.func, stage, empty, plan)[0]
    try:
        wp.compile_aot_module(kernel.module, arch=90, module_dir=tmp_path, use_ptx=False)
    except Exception as exc:  # a Warp build without NVRTC
        pytest.skip(f"no CUDA compiler in this Warp: {exc}")
    (row,) = [row for cubin in tmp_path.glob("*.cubin") for row in report.cubin_report(cubin)]
    threads, per_sm = RUNS_BOUNDS
    assert row["kernel"] == ("gbe_step" if blocks == 1 else "gbe_step_partial")
    assert 16 <= row["registers"] <= 65536 // (threads * per_sm)


def test_kernel_report_names_each_kernel_of_a_module_by_its_symbol(tmp_path):
    """tools/kernel_report.py on a module of two kernels (the labs' modules hold several): each
    row is named after its own kernel — the one with the long unrolled loop has the more code."""
    import warp as wp

    spec = importlib.util.spec_from_file_location("kernel_report", ROOT / "tools" / "kernel_report.py")
    report = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(report)
    source = tmp_path / "two_kernels.py"
    source.write_text(
        "import warp as wp\n"
        "wp.set_module_options({'enable_backward': False})\n"
        "@wp.kernel\n"
        "def lab_long(a: wp.array(dtype=float)):\n"
        "    i = wp.tid()\n"
        "    s = float(0.0)\n"
        "    for k in range(16):\n"
        "        s = s + wp.sin(a[i] * float(k + 1))\n"
        "    a[i] = s\n"
        "@wp.kernel\n"
        "def lab_short(a: wp.array(dtype=float)):\n"
        "    a[wp.tid()] = 1.0\n")
    module_spec = importlib.util.spec_from_file_location("two_kernels", source)
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    try:
        wp.compile_aot_module(module.lab_long.module, arch=90, module_dir=tmp_path / "out", use_ptx=False)
    except Exception as exc:  # a Warp build without NVRTC
        pytest.skip(f"no CUDA compiler in this Warp: {exc}")
    rows = {row["kernel"]: row for cubin in (tmp_path / "out").glob("*.cubin") for row in report.cubin_report(cubin)}
    assert sorted(rows) == ["lab_long", "lab_short"]
    assert rows["lab_long"]["code_bytes"] > 2 * rows["lab_short"]["code_bytes"] > 0


def test_the_smoke_check_cannot_pass_having_compared_nothing():
    """A peer that could not run fails the smoke check (one line naming it) unless missing peers
    are allowed; a peer with nothing to compare against fails it too."""
    from benchmarks.suite import failures

    def record(solver, status, dv=None, message=""):
        return {"workload": "dubins", "solver": solver, "status": status, "message": message, "max_abs_dv": dv,
                "mask_mismatch": 0}

    engine = record("engine", "ok", 0.0)
    missing = record("jax_scan", "unavailable", message="jax is not installed")
    assert failures([engine, record("torch_eager", "ok", 1e-6)]) == []
    (line,) = failures([engine, missing])
    assert "jax_scan" in line and "jax is not installed" in line and "--allow-missing" in line
    assert failures([engine, missing], allow_missing=True) == []
    assert failures([engine, record("torch_eager", "ok", None)]) != []
    assert failures([engine, record("torch_eager", "ok", 3e-3)], tolerance=1e-4) != []


@needs_jax
def test_cpu_versus_times_both_in_turns_and_compares_their_values():
    """tools/cpu_versus.py: one sweep of each per round, the ratios from the same rounds, and V
    of the two compared (a timing tool that compared nothing would say nothing)."""
    import cpu_versus

    row = cpu_versus.versus("point_mass_moving", "jax_scan", "cpu", rounds=2, smoke=True)
    assert len(row["engine_s"]) == len(row["peer_s"]) == row["rounds"] == 2
    assert row["max_abs_dv"] is not None and row["max_abs_dv"] <= TOLERANCE and row["mask_mismatches"] == 0
    assert all(s > 0 for s in row["engine_s"] + row["peer_s"])
    assert row["ratio_range"][0] <= row["ratio_median"] <= row["ratio_range"][1]
    with pytest.raises(SystemExit, match="rounds"):
        cpu_versus.versus("dubins", "jax_scan", "cpu", rounds=0, smoke=True)


def _tree(root: Path, into: Path) -> Path:
    """A checkout's package, kernels and scenes (what tools/cpu_ab.py's processes import)."""
    for part in ("gbe_warp", "kernels", "scenes"):
        shutil.copytree(root / part, into / part, ignore=shutil.ignore_patterns("__pycache__"))
    return into


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="tools/cpu_ab.py pins two cores")
def test_cpu_ab_times_two_trees_at_once_and_tells_whether_their_values_agree(tmp_path):
    """The same tree twice: every round's V digests agree; a tree whose interpolation rounds
    differently: they differ (a comparison that compared nothing would say 'same' here too)."""
    base = _tree(ROOT, tmp_path / "base")
    changed = _tree(ROOT, tmp_path / "changed")
    stencil = changed / "kernels" / "stencil.py"
    source = stencil.read_text()
    assert source.count("return s_low + f * (s_high - s_low)") == 1
    stencil.write_text(source.replace("return s_low + f * (s_high - s_low)",
                                      "return s_high + (1.0 - f) * (s_low - s_high)"))

    def ab(new: Path) -> list[dict]:
        out = subprocess.run([sys.executable, str(ROOT / "tools" / "cpu_ab.py"), "--base", str(base), "--new",
                              str(new), "--scene", "point_mass_moving", "--horizon", "3", "--rounds", "2"],
                             capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr[-2000:]
        return [json.loads(line) for line in out.stdout.splitlines()]

    same = ab(base)
    assert [r["round"] for r in same[:-1]] == [1, 2] and all(r["same_values"] for r in same[:-1])
    assert {r["cores"]["base"] for r in same[:-1]} == {r["cores"]["new"] for r in same[:-1]}  # swapped
    assert same[-1]["same_values_every_round"] and same[-1]["ratio_median"] > 0
    differs = ab(changed)
    assert not differs[-1]["same_values_every_round"] and not any(r["same_values"] for r in differs[:-1])


def test_cpu_threads_traces_the_launches_a_pool_replays():
    """tools/cpu_threads.py on 2 threads: V bit-identical to one thread, and --trace's busy time
    counts the pieces the launch pool replays (recorded launches), not only wp.launch calls."""
    env = dict(os.environ, GBE_THREADS="2")
    out = subprocess.run([sys.executable, str(ROOT / "tools" / "cpu_threads.py"), "--trace", "--horizon", "2",
                          "--repeats", "1", "--only", "point_mass_moving", "--counts", "2"],
                         capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = [json.loads(line) for line in out.stdout.splitlines() if line.startswith('{"workload"')]
    assert [r["threads"] for r in rows] == [1, 2] and all(r["identical"] for r in rows)
    assert all(r["utilisation"] > 0.3 for r in rows), rows
