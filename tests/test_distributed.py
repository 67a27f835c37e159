"""Distributed solves (gbe_warp/distributed.py) on in-process ranks (tests/_thread_comm.py):
values, policies and rollouts bit-identical to one process, for every piece of the step the
slabs touch (each obstacle test, each interpolation, the layer cache on axis 0, a game), uneven
slabs, a halo wider than a slab, a periodic axis 0, fixed points (min_time exactly, a discounted
cost to its tolerance), each keep, checkpoints, and the errors."""

import dataclasses

import pytest
from _distributed_cases import CASES, same_solution
from _thread_comm import run_ranks
from hypothesis import given, settings
from hypothesis import strategies as st

import gbe_warp as gbe
from gbe_warp.plan import Interpolation
from gbe_warp.distributed import solve_distributed
from gbe_warp.ranks import DistributedError, Ranks, host_share
from gbe_warp.slabs import slab_layers, transfers, window_of

_ONE: dict = {}


def _one(name: str, plan=None) -> gbe.Solution:
    key = (name, plan)
    if key not in _ONE:
        _ONE[key] = gbe.solve(CASES[name](), device="cpu", plan=plan, threads=1)
    return _ONE[key]


def _many(problem, ranks: int, **kwargs) -> list:
    kwargs.setdefault("threads", 1)
    return run_ranks(ranks, lambda comm: gbe.solve(problem, device="cpu", comm=comm, **kwargs))


@pytest.mark.parametrize("name,ranks", [("dubins", 2), ("dubins", 3), ("point_mass_moving", 2),
                                        ("point_mass_moving", 4), ("double_integrator_4d", 3),
                                        ("double_integrator_wrap", 3), ("drift_line", 2),
                                        ("drift_line", 5), ("drift_short", 2), ("ring", 2), ("ring", 3), ("air3d", 2),
                                        ("pendulum_converge", 2), ("drift_discounted", 3)])
def test_bit_identical_to_one_process(name, ranks):
    one = _one(name)
    results = _many(one.problem, ranks)
    assert all(r is None for r in results[1:])
    many = results[0]
    assert same_solution(one, many) == []
    assert many.timings["ranks"] == ranks and many.plan == dataclasses.replace(one.plan, input_blocks=1, block_size=0, pass_levels=False)
    assert len(many.timings["halo_bytes_per_step"]) == ranks


@pytest.mark.parametrize("name,ranks", [("dubins", 3), ("point_mass_moving", 4), ("ring", 3), ("drift_line", 5),
                                        ("double_integrator_4d", 2)])
def test_the_exchange_after_the_whole_step_is_bit_identical(name, ranks):
    """overlap=False: the whole slab stepped, then the halo exchanged (the default, tested
    everywhere else, steps the boundary layers first and exchanges them during the interior; a
    halo wider than the slabs leaves no interior, so it is this path too)."""
    one = _one(name)
    many = _many(one.problem, ranks, overlap=False)[0]
    assert same_solution(one, many) == []


def test_boundary_and_interior_split_the_owned_layers():
    from gbe_warp.distributed import _boundary_and_interior

    problem = CASES["dubins"]()  # 17 layers on axis 0, 12 × 16 nodes a layer
    slabs = slab_layers(17, 3)
    windows = [window_of(problem.grid, b, e, 2, 1) for b, e in slabs]
    moves = transfers(problem.grid, slabs, windows)
    S = 12 * 16
    # rank 1 owns grid layers 6..11 = local 2..7 of its window 4..12; rank 0 reads layer 6 (its one
    # layer ahead), rank 2 layers 10 and 11 (its two behind)
    boundary, interior = _boundary_and_interior(windows[1], moves, 1)
    assert [(f // S, c // S) for f, c in boundary] == [(2, 1), (6, 2)]
    assert [(f // S, c // S) for f, c in interior] == [(3, 3)]
    boundary, interior = _boundary_and_interior(windows[0], moves, 0)
    covered = sorted(f // S + k for f, c in boundary + interior for k in range(c // S))
    assert covered == list(range(windows[0].owned_start, windows[0].owned_start + windows[0].owned))


@pytest.mark.parametrize("ranks,overlap", [(3, True), (4, False)])
def test_each_step_exchanges_only_what_the_next_step_reads(ranks, overlap):
    """f varies with t: the window is as wide as the widest step, each step's exchange narrower
    (kernels/halo.py measured per t); bit-identical, rollouts and the kept history included."""
    one = _one("drift_varying")
    many = _many(one.problem, ranks, overlap=overlap, keep="values")[0]
    assert same_solution(one, many) == []
    slabs_of = run_ranks(ranks, lambda comm: _setup_reaches(one.problem, comm))
    reaches = slabs_of[0]
    assert len(reaches[0]) == one.problem.horizon and len({r for steps in reaches for r in steps}) > 1


def _setup_reaches(problem, comm):
    from gbe_warp.distributed import _Setup

    setup = _Setup(problem, Ranks(comm), "cpu", "final", None, None, 1)
    try:
        moves = [setup.moves_for(t) for t in range(problem.horizon)]
        sent = [sum(m.layers for m in step) for step in moves]
        assert sent[0] < sent[-1] <= sum(m.layers for m in setup.transfers)  # t = 0 reads least
        return setup.reaches
    finally:
        setup.sweep.close()


def _plan(name: str, **choices):
    return gbe.plan_step(CASES[name](), "cpu", **choices)


@pytest.mark.parametrize("name,choices", [
    ("dubins", {"obstacles": "mask"}),                             # the mask's node index in a window
    ("point_mass", {}),                                            # the stencil's mask from the axis tables
    ("dubins", {"obstacles": "each", "interpolation": "blend", "tables": False}),
    ("point_mass_moving", {"obstacles": "each", "interpolation": "layers"}),
    ("drift_line", {"interpolation": "layers"}),                  # the layer cache on the slabs' axis
    ("drift_line", {"interpolation": "blend"}),
])
def test_each_piece_the_slabs_touch(name, choices):
    plan = _plan(name, **choices)
    one = _one(name, plan)
    assert same_solution(one, _many(one.problem, 3, plan=plan)[0]) == []


def test_the_halo_is_what_the_step_reads():
    problem = CASES["drift_line"]()  # |Δx| <= 0.02 + 0.5 = 0.52 = 2.6 cells of 0.2
    many = _many(problem, 5)[0]
    assert many.timings["halo_layers"] == [4, 4]  # ⌈2.6⌉ cells, its far corner, and one margin
    slabs = slab_layers(11, 5)
    assert [e - b for b, e in slabs] == [3, 2, 2, 2, 2]
    windows = [window_of(problem.grid, b, e, 4, 4) for b, e in slabs]
    moves = transfers(problem.grid, slabs, windows)
    assert {(m.source, m.dest) for m in moves} >= {(0, 2), (2, 0), (4, 2)}  # beyond the neighbours
    for dest, w in enumerate(windows):  # each non-owned window layer comes once, from its owner
        got = sorted(w.start + m.dest_layer + i for m in moves if m.dest == dest for i in range(m.layers))
        owned = range(w.start + w.owned_start, w.start + w.owned_start + w.owned)
        assert got == [layer for layer in range(w.start, w.start + w.layers) if layer not in owned]


def test_periodic_windows_wrap_and_a_wide_halo_holds_the_axis():
    grid = CASES["ring"]().grid
    w = window_of(grid, 0, 6, 2, 2)
    assert (w.start, w.layers, w.owned_start) == (-2, 10, 2)
    assert w.local_layer(11, 12) == 1 and w.local_layer(7, 12) == 9
    whole = window_of(grid, 0, 6, 4, 3)
    assert (whole.start, whole.layers, whole.owned_start) == (0, 12, 0)


@pytest.mark.parametrize("keep", ["policy", "final"])
def test_each_keep(keep):
    problem = CASES["dubins"]()
    one = gbe.solve(problem, device="cpu", keep=keep, threads=1)
    assert same_solution(one, _many(problem, 2, keep=keep)[0]) == []


def test_the_block_passes_run_on_slabs():
    """Both cases step with the block passes on every rank: axis 0's block first (reading V's halo),
    and last, on a periodic axis 0 (reading the halo of a pass the whole window ran) — the first
    block's pass a packed level (its one launch on the owned nodes, or on the whole window)."""
    for name in ("double_integrator_4d", "double_integrator_wrap"):
        plan = gbe.plan_step(CASES[name](), "cpu")
        assert plan.interpolation is Interpolation.PASSES
        assert (0 in plan.pass_blocks[0]) is (name == "double_integrator_4d")
        many = _many(CASES[name](), 2)[0].plan
        assert many.interpolation is Interpolation.PASSES and many.pass_packed and not many.pass_levels


def test_a_slab_plans_the_block_passes_by_the_trees_arrays(monkeypatch):
    """A slab runs the passes as the tree (plan.for_slab): whether they fit a rank is asked of
    the tree's arrays, not of the larger by-levels ones the one-process plan would take."""
    import gbe_warp.distributed as distributed

    problem = CASES["double_integrator_4d"]()
    assert gbe.plan_step(problem, "cpu").pass_levels
    asked = []
    real = distributed.passes_bytes
    monkeypatch.setattr(distributed, "passes_bytes",
                        lambda problem, plan, nodes=None: (asked.append(plan), real(problem, plan, nodes))[1])
    many = _many(problem, 2, keep="final")[0]
    assert many.plan.interpolation is Interpolation.PASSES and not many.plan.pass_levels
    assert asked and not any(plan.pass_levels for plan in asked)


def test_more_ranks_than_layers_is_refused():
    problem = dataclasses.replace(CASES["drift_line"](), grid=gbe.Grid([-1], [1], [3]))
    with pytest.raises(gbe.ProblemError, match="4 ranks for 3 layers of axis 0"):
        _many(problem, 4)


def test_an_error_on_one_rank_ends_every_rank_with_its_line():
    problem = CASES["drift_line"]()
    errors = {}

    def body(comm):
        try:
            gbe.solve(problem, device="cpu", comm=comm, keep="bogus" if comm.Get_rank() == 1 else "auto")
        except gbe.GbeError as exc:
            errors[comm.Get_rank()] = exc

    run_ranks(2, body)
    assert isinstance(errors[0], DistributedError) and errors[0].agreed
    assert str(errors[0]).startswith("rank 1: keep: must be 'auto'")
    assert isinstance(errors[1], gbe.ProblemError) and errors[1].agreed


def test_a_silent_rank_times_out_with_one_line():
    problem = CASES["drift_line"]()

    def body(comm):
        if comm.Get_rank() == 1:
            return None  # never joins the solve
        return solve_distributed(problem, comm, device="cpu", timeout=0.5)

    with pytest.raises(DistributedError, match=r"rank 0: no host name from rank 1 within 0.5 s"):
        run_ranks(2, body)


def test_checkpoints_per_rank_resume_bit_identical(tmp_path):
    problem = CASES["point_mass_moving"]()
    one = _one("point_mass_moving")

    class Stop(Exception):
        pass

    done = []

    def stop_after_three(k):
        done.append(k)
        if len(done) == 3:
            raise Stop()

    def first(comm):
        progress = stop_after_three if comm.Get_rank() == 0 else None
        try:
            return solve_distributed(problem, comm, device="cpu", checkpoint=tmp_path, every=1, progress=progress,
                                     timeout=2.0, threads=1)
        except (Stop, DistributedError) as exc:
            return type(exc).__name__

    assert sorted(run_ranks(2, first)) == ["DistributedError", "Stop"]
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files[0].startswith("gbe-checkpoint.rank0of2.") and len(files) >= 3
    # A job killed while rank 1 was saving: its newest file lost, both resume from the step both saved.
    newest = max(tmp_path.glob("gbe-checkpoint.rank1of2.*.npz"), key=lambda p: p.stat().st_mtime_ns)
    newest.unlink()
    resumed = _many(problem, 2, checkpoint=tmp_path, every=1, resume=True)[0]
    assert same_solution(one, resumed) == []
    assert not list(tmp_path.iterdir())  # removed once the solve is done


def test_a_communicator_is_checked():
    with pytest.raises(gbe.ProblemError, match="expected an mpi4py communicator"):
        gbe.solve(CASES["drift_line"](), device="cpu", comm=object())


def test_the_exchange_deadline_is_checked(monkeypatch):
    from gbe_warp.ranks import timeout_s

    monkeypatch.setenv("GBE_MPI_TIMEOUT_S", "soon")
    with pytest.raises(gbe.ProblemError, match="GBE_MPI_TIMEOUT_S: expected a number of seconds, got 'soon'"):
        timeout_s()
    monkeypatch.setenv("GBE_MPI_TIMEOUT_S", "2.5")
    assert timeout_s() == 2.5 and timeout_s(7) == 7.0
    with pytest.raises(gbe.ProblemError, match="timeout_s: must be a positive number"):
        timeout_s(0)


def test_several_ranks_without_mpi4py_are_refused(monkeypatch):
    """mpiexec started 3 ranks but mpi4py is missing: each would solve the whole grid alone."""
    import sys

    from gbe_warp.ranks import world

    monkeypatch.setenv("PMI_SIZE", "3")
    monkeypatch.setitem(sys.modules, "mpi4py", None)
    with pytest.raises(gbe.ProblemError, match="started by mpiexec with 3 ranks but mpi4py is not installed"):
        world()
    monkeypatch.setenv("PMI_SIZE", "1")
    assert world() is None


@settings(max_examples=300, deadline=None)
@given(points=st.integers(2, 40), ranks=st.integers(1, 12), periodic=st.booleans(), data=st.data())
def test_every_window_layer_comes_once_from_its_owner(points, ranks, periodic, data):
    """For any axis, rank count and halos: the slabs tile the axis, each window holds its slab, and
    the transfers fill each window's other layers exactly once, from the rank owning that layer,
    into and out of the local layers window_layer maps them to."""
    ranks = min(ranks, points)
    grid = gbe.Grid([0.0, 0.0], [1.0, 1.0], [points, 3], periodic=[periodic, False])
    slabs = slab_layers(points, ranks)
    assert slabs[0][0] == 0 and slabs[-1][1] == points and all(a[1] == b[0] for a, b in zip(slabs, slabs[1:]))
    assert max(e - b for b, e in slabs) - min(e - b for b, e in slabs) <= 1
    halos = [(data.draw(st.integers(0, points)), data.draw(st.integers(0, points))) for _ in slabs]
    windows = [window_of(grid, b, e, *h) for (b, e), h in zip(slabs, halos)]
    moves = transfers(grid, slabs, windows)
    owner = {layer: r for r, (b, e) in enumerate(slabs) for layer in range(b, e)}
    for r, ((b, e), (behind, ahead), w) in enumerate(zip(slabs, halos, windows)):
        assert w.layers <= points and w.owned == e - b
        held = [(w.start + local) % points if periodic else w.start + local for local in range(w.layers)]
        assert len(set(held)) == len(held) and held[w.owned_start:w.owned_start + w.owned] == list(range(b, e))
        wanted = {(b - k) % points if periodic else b - k for k in range(1, behind + 1) if periodic or b - k >= 0}
        wanted |= {(e - 1 + k) % points if periodic else e - 1 + k for k in range(1, ahead + 1)
                   if periodic or e - 1 + k < points}
        assert wanted <= set(held)  # the halo asked for is held
        filled = []
        for m in (m for m in moves if m.dest == r):
            for i in range(m.layers):
                layer = held[m.dest_layer + i]
                assert owner[layer] == m.source != r
                assert windows[m.source].local_layer(layer, points) == m.source_layer + i
                filled.append(m.dest_layer + i)
        others = [k for k in range(w.layers) if not w.owned_start <= k < w.owned_start + w.owned]
        assert sorted(filled) == others


@settings(max_examples=200, deadline=None)
@given(points=st.integers(2, 30), ranks=st.integers(1, 8), periodic=st.booleans(), data=st.data())
def test_a_step_exchanges_exactly_the_layers_it_reads(points, ranks, periodic, data):
    """Windows sized for the widest step, a step reading (behind, ahead) <= them: step_transfers
    fill exactly the layers of each window that step reads beyond its slab, once each, from
    the transfers that fill the whole window (so from the owner, at the right local layers)."""
    from gbe_warp.slabs import step_transfers

    ranks = min(ranks, points)
    grid = gbe.Grid([0.0, 0.0], [1.0, 1.0], [points, 3], periodic=[periodic, False])
    slabs = slab_layers(points, ranks)
    halos = [(data.draw(st.integers(0, points)), data.draw(st.integers(0, points))) for _ in slabs]
    windows = [window_of(grid, b, e, *h) for (b, e), h in zip(slabs, halos)]
    moves = transfers(grid, slabs, windows)
    reads = [(data.draw(st.integers(0, h[0])), data.draw(st.integers(0, h[1]))) for h in halos]
    some = step_transfers(grid, slabs, windows, moves, reads)
    whole = {(m.dest, m.dest_layer + i): (m.source, m.source_layer + i) for m in moves for i in range(m.layers)}
    for r, ((b, e), (behind, ahead), w) in enumerate(zip(slabs, reads, windows)):
        layers = range(b - behind, e + ahead)
        wanted = {w.local_layer(k % points, points) for k in layers if periodic or 0 <= k < points}
        wanted -= set(range(w.owned_start, w.owned_start + w.owned))
        filled = [(m.dest_layer + i, m.source, m.source_layer + i) for m in some if m.dest == r for i in range(m.layers)]
        assert sorted(f[0] for f in filled) == sorted(wanted)
        assert all(whole[(r, local)] == (source, at) for local, source, at in filled)


def test_ranks_on_one_host_share_its_cores(monkeypatch):
    from gbe_warp.distributed import rank_threads
    from gbe_warp.sweep import cpu_threads

    monkeypatch.delenv("GBE_THREADS", raising=False)
    assert rank_threads(None, 1) == cpu_threads() and rank_threads(None, 64) == 1 and rank_threads(3, 64) == 3
    monkeypatch.setenv("GBE_THREADS", "2")
    assert rank_threads(None, 64) is None  # the Sweep reads $GBE_THREADS itself
    shares = run_ranks(3, lambda comm: host_share(Ranks(comm)))
    assert shares == [(0, 3), (1, 3), (2, 3)]  # one host: GPUs 0, 1, 2 and a third of the cores each


def test_cuda_awareness_is_asked_of_mpi_or_set(monkeypatch):
    """$GBE_MPI_CUDA_AWARE overrides what MPI says; a stand-in communicator says it itself; on the
    CPU the halo goes through the arrays whatever MPI can do (tests/test_cuda.py: the GPU's
    device-to-device path)."""
    from _thread_comm import ThreadComm, _Post

    from gbe_warp.ranks import cuda_aware

    comm = ThreadComm(_Post(1), 0, cuda_aware=True)
    assert cuda_aware(comm) is True
    monkeypatch.setenv("GBE_MPI_CUDA_AWARE", "0")
    assert cuda_aware(comm) is False
    monkeypatch.setenv("GBE_MPI_CUDA_AWARE", "yes")
    with pytest.raises(gbe.ProblemError, match="GBE_MPI_CUDA_AWARE: expected 1 or 0, got 'yes'"):
        cuda_aware(comm)
    monkeypatch.delenv("GBE_MPI_CUDA_AWARE")
    one = _one("ring")
    many = run_ranks(2, lambda c: gbe.solve(one.problem, device="cpu", comm=c, threads=1), cuda_aware=True)[0]
    assert same_solution(one, many) == []
