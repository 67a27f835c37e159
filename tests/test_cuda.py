"""CUDA-only paths: graph capture and replay, and the automatic input split of small grids.

Skipped without a GPU (CI); run on the device machine with `python3 -m pytest -n0 tests/test_cuda.py`
(tools/gpu_arch.sh). Each case is checked against the CPU backend's solve of the same plan, which
tests/test_plans.py checks against the float64 reference."""

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp import _warp
from gbe_warp.plan import Interpolation

from test_plans import PROBLEMS

_warp.init()
pytestmark = pytest.mark.skipif(not __import__("warp").is_cuda_available(), reason="needs a CUDA device")


def _close(a, b):
    assert np.array_equal(np.isinf(a), np.isinf(b))
    fin = np.isfinite(a)
    assert np.all(np.abs(a[fin] - b[fin]) <= 2e-5 * np.maximum(1.0, np.abs(b[fin])))


@pytest.mark.parametrize("name", list(PROBLEMS))
def test_graphs_and_the_automatic_split_match_the_cpu(name):
    problem = PROBLEMS[name]()[0]
    automatic = gbe.plan_step(problem, "cuda:0")
    # These grids are small: the GPU plan splits the inputs — by levels, the block passes split their
    # minimising pass (over blocks of the earlier blocks' combinations); only their tree of launches
    # serves a node's inputs unsplit (graphs capture the step's launches either way).
    assert automatic.split is (automatic.interpolation is not Interpolation.PASSES or automatic.pass_levels)
    cpu = gbe.solve(problem, device="cpu", keep="values", plan=gbe.plan_step(problem, "cpu",
                                                                             input_blocks=automatic.input_blocks))
    for graph in (True, False):
        gpu = gbe.solve(problem, device="cuda:0", keep="values", plan=gbe.plan_step(problem, "cuda:0", graph=graph))
        assert gpu.plan == automatic if graph else gpu.plan.graph is False
        for t in range(problem.horizon + 1):
            _close(gpu.value(t), cpu.value(t))


def test_graph_replay_with_progress_chunks():
    """Progress reporting captures the sweep in chunks of graphs: the same values."""
    problem = PROBLEMS["dubins"]()[0]
    done = []
    chunked = gbe.solve(problem, device="cuda:0", progress=done.append)
    whole = gbe.solve(problem, device="cuda:0")
    assert sum(done) == problem.horizon
    assert np.array_equal(chunked.value(0), whole.value(0))


def test_every_plan_on_cuda_matches_the_cpu():
    """A sample of plans (one per obstacle test × interpolation) on the GPU against the CPU."""
    seen = set()
    for name, build in PROBLEMS.items():
        problem = build()[0]
        for plan in gbe.all_plans(problem):
            key = (plan.obstacles, plan.interpolation)
            if key in seen:
                continue
            seen.add(key)
            options = dict(obstacles=plan.obstacles, interpolation=plan.interpolation, tables=bool(plan.table_axes),
                           input_blocks=2 if plan.split else 1)
            gpu = gbe.solve(problem, device="cuda:0", keep="values", plan=gbe.plan_step(problem, "cuda:0", **options))
            cpu = gbe.solve(problem, device="cpu", keep="values", plan=gbe.plan_step(problem, "cpu", **options))
            for t in range(problem.horizon + 1):
                _close(gpu.value(t), cpu.value(t))
    assert len(seen) >= 8


def test_a_solve_left_on_the_null_stream_launches_its_steps_without_graphs():
    """What ranks copying at once on one GPU can leave behind (docs/kernels.md, `graph`): the
    device's current stream is the null stream, which cannot be captured. The plan keeps its
    graphs; the solve launches step by step, to the same values."""
    import warp as wp

    device = wp.get_device("cuda:0")
    problem = PROBLEMS["dubins"]()[0]
    want = gbe.solve(problem, device="cuda:0", keep="values")
    own = device.stream
    device.set_stream(device.null_stream)
    try:
        got = gbe.solve(problem, device="cuda:0", keep="values")
    finally:
        device.set_stream(own)
    assert got.plan.graph and want.plan == got.plan
    for t in range(problem.horizon + 1):
        assert np.array_equal(got.value(t), want.value(t)), t


@pytest.mark.parametrize("name", ["dubins", "point_mass_moving", "ring"])
@pytest.mark.parametrize("cuda_aware", [False, True])
def test_a_distributed_solve_on_the_gpu_is_bit_identical_to_one_gpu_process(name, cuda_aware):
    """Ranks on one GPU (in-process, tests/_thread_comm.py): the halo through host buffers, or
    (a communicator that says it is CUDA-aware) straight from and into the device arrays; and
    the result left on the slabs, its rollouts handed between them on the GPU."""
    from _distributed_cases import CASES, same_solution
    from _thread_comm import run_ranks

    problem = CASES[name]()
    plan = gbe.plan_step(problem, "cuda:0", input_blocks=1)
    one = gbe.solve(problem, device="cuda:0", plan=plan, keep="values")
    many = run_ranks(2, lambda comm: gbe.solve(problem, device="cuda:0", comm=comm, plan=plan, keep="values"),
                     cuda_aware=cuda_aware)[0]
    assert many.timings["ranks"] == 2 and same_solution(one, many) == []
    starts = problem.starts or [[0.5 * (lo + hi) for lo, hi in zip(problem.grid.lower, problem.grid.upper)]]

    def slabs(comm):
        s = gbe.solve(problem, device="cuda:0", comm=comm, plan=plan, keep="values", gather="slabs")
        return s.layers, s.value(0), s.rollout(starts)

    want = one.rollout(starts)
    for (begin, end), value, got in run_ranks(2, slabs, cuda_aware=cuda_aware):
        np.testing.assert_array_equal(value, one.value(0)[begin:end])
        assert all(np.array_equal(p.states, q.states) and np.array_equal(p.input_indices, q.input_indices)
                   for p, q in zip(want, got))


def test_layer_lists_on_the_gpu_give_the_full_scan_bit_for_bit(monkeypatch):
    """Every step's sphere lists, copied with the sweep and read inside the captured graphs: the
    GPU's V and policy are those of its full scan, bit for bit, and within float32 rounding of
    the CPU's."""
    import gbe_warp.layer_lists as layer_lists
    import gbe_warp.sweep as sweep_module
    from test_layer_lists import _moving_spheres, _nudged_spheres

    problem = _moving_spheres()
    plan = gbe.plan_step(problem, "cuda:0", interpolation="layers")  # the default there is the passes (run 15)
    assert layer_lists.layer_lists_apply(problem, plan, "cuda:0", None)
    filled = []
    real_fill = layer_lists.LayerLists.fill_held
    monkeypatch.setattr(layer_lists.LayerLists, "fill_held", lambda self: (filled.append(self.steps), real_fill(self)))
    listed = gbe.solve(problem, device="cuda:0", keep="values", plan=plan)
    assert filled == [problem.horizon]
    monkeypatch.setattr(sweep_module, "layer_lists_apply", lambda *args: False)
    scanned = gbe.solve(problem, device="cuda:0", keep="values", plan=plan)
    for t in range(problem.horizon + 1):
        assert np.array_equal(listed.value(t), scanned.value(t)), t
    assert np.array_equal(listed.policy(0), scanned.policy(0))
    # Against the CPU on spheres nudged off the lattice (test_layer_lists.py: ties there decide
    # inside or out by float32 rounding; run 8 saw 142 nodes differ at t = 3).
    nudged = _nudged_spheres(problem)
    monkeypatch.undo()
    gpu = gbe.solve(nudged, device="cuda:0", keep="values", plan=plan)
    cpu = gbe.solve(nudged, device="cpu", keep="values", plan=gbe.plan_step(nudged, "cpu",
                                                                            input_blocks=plan.input_blocks))
    for t in range(problem.horizon + 1):
        _close(gpu.value(t), cpu.value(t))


def test_memory_a_solve_freed_counts_as_free_for_the_next():
    """Warp's stream-ordered pool keeps freed memory until a synchronize: the memory plan of a
    second solve in one process must see it as free (a second 32⁶ solve was refused on an H100)."""
    import gc

    import warp as wp

    from gbe_warp.memory import available_bytes

    device = wp.get_device("cuda:0")
    before = available_bytes("cuda:0")
    block = wp.empty((max(1, before // 4 >> 30), 1 << 28), dtype=wp.float32, device=device)  # a quarter, in GiB rows
    held = available_bytes("cuda:0")
    assert held < before - (1 << 30)
    del block
    gc.collect()
    assert available_bytes("cuda:0") > before - (256 << 20)
