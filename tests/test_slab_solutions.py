"""Distributed solves that keep their result on the slabs (gbe_warp/slab_solution.py), on
in-process ranks (tests/_thread_comm.py): each rank's layers of V and of the policy, rollouts
handed from slab to slab (re-optimising on V, following the policy, a game's worst, random and
given disturbances, a fixed point on a periodic axis 0), and the result written as part files
plus an index — all bit-identical to one process — and a tampered or incomplete set of part
files refused in one line."""

import shutil

import numpy as np
import pytest
from _distributed_cases import CASES
from _thread_comm import run_ranks
from gbe_warp.kernels.status import RAN_HORIZON

import gbe_warp as gbe


def _starts(problem: gbe.Problem, count: int = 12) -> np.ndarray:
    """The problem's starts and states spread over the grid (several slabs, their borders)."""
    g = problem.grid
    rng = np.random.default_rng(7)
    spread = np.asarray(g.lower) + rng.uniform(0.02, 0.98, (count, g.ndim)) * (np.asarray(g.upper) - g.lower)
    return np.concatenate([np.asarray(problem.starts, dtype=np.float64).reshape(-1, g.ndim), spread])


def _same_trajectories(a: list, b: list) -> list[str]:
    diffs = []
    if len(a) != len(b):
        return [f"{len(a)} vs {len(b)} trajectories"]
    for k, (p, q) in enumerate(zip(a, b)):
        if not (np.array_equal(p.states, q.states) and np.array_equal(p.input_indices, q.input_indices)
                and p.status == q.status and np.array_equal(p.disturbance_indices, q.disturbance_indices)):
            diffs.append(f"trajectory {k}")
    return diffs


def _slabs(problem, ranks: int, rollouts: list, **kwargs):
    """Each rank's (layers, V(·, 0), policy(0), [V(·, t) for t], rollouts of each of `rollouts`)."""
    def body(comm):
        s = gbe.solve(problem, device="cpu", comm=comm, gather="slabs", threads=1, **kwargs)
        assert isinstance(s, gbe.SlabSolution)
        history = [s.value(t) for t in range(problem.horizon + 1)] if s.memory.keep_values else []
        return s.layers, s.value(0), s.policy(0), history, [s.rollout(starts, **how) for starts, how in rollouts]

    return run_ranks(ranks, body)


@pytest.mark.parametrize("name,ranks,keep,hows", [
    ("dubins", 3, "values", [{}]),                                       # periodic heading, walls, discs
    ("point_mass_moving", 2, "policy", [{}]),                            # the nearest node's stored input
    ("air3d", 2, "values", [{}, {"disturbance": "random", "seed": 3}, {"disturbance": "given"}]),  # a game
    ("pendulum_converge", 2, "auto", [{}]),                              # a fixed point, periodic axis 0
])
def test_slabs_and_rollouts_bit_identical_to_one_process(name, ranks, keep, hows):
    problem = CASES[name]()
    one = gbe.solve(problem, device="cpu", keep=keep, threads=1)
    starts = _starts(problem)
    rollouts = []
    for how in hows:
        if how.get("disturbance") == "given":  # the same indices into D, per start and step
            how = {"disturbance": np.random.default_rng(1).integers(0, problem.disturbance.count,
                                                                  (len(starts), one.problem.horizon))}
        rollouts.append((starts, how))
    results = _slabs(problem, ranks, rollouts, keep=keep if keep != "auto" else "auto")
    covered = []
    for layers, value, policy, history, trajectories in results:
        begin, end = layers
        covered.append(layers)
        np.testing.assert_array_equal(value, one.value(0)[begin:end])
        np.testing.assert_array_equal(policy, one.policy(0)[begin:end])
        for t, v in enumerate(history):
            np.testing.assert_array_equal(v, one.value(t)[begin:end])
        for (s, how), got in zip(rollouts, trajectories):
            want = one.rollout(s, **how)
            assert _same_trajectories(want, got) == []
    assert covered == [tuple(b) for b in _slab_bounds(problem.grid.points[0], ranks)]
    # the rollouts did cross slabs, and some ran on
    want = one.rollout(starts)
    assert any(t.status == RAN_HORIZON or t.steps > 1 for t in want)
    crossing = [t for t in want if len({_owner(problem, x, ranks) for x in t.states}) > 1]
    assert crossing, "no rollout crossed a slab: the handoff went untested"


def _slab_bounds(points: int, ranks: int):
    from gbe_warp.slabs import slab_layers

    return slab_layers(points, ranks)


def _owner(problem, x, ranks: int) -> int:
    g = problem.grid
    s = (x[0] - g.lower[0]) / g.spacing[0]
    layer = int(np.floor(s + 0.5)) % g.points[0] if g.periodic[0] else int(np.clip(np.floor(s + 0.5), 0,
                                                                                    g.points[0] - 1))
    return next(r for r, (b, e) in enumerate(_slab_bounds(g.points[0], ranks)) if b <= layer < e)


def _save_slabs(problem, ranks: int, path, **kwargs):
    def body(comm):
        s = gbe.solve(problem, device="cpu", comm=comm, gather="slabs", threads=1, **kwargs)
        s.save(path)
        return s.layers

    return run_ranks(ranks, body)


def test_part_files_and_index_read_as_one_result(tmp_path):
    problem = CASES["dubins"]()
    one = gbe.solve(problem, device="cpu", threads=1)
    one.save(tmp_path / "one.npz")
    _save_slabs(problem, 3, tmp_path / "d.npz")
    parts = sorted(p.name for p in tmp_path.glob("d.part*.npz"))
    assert len(parts) == 3 and [p.split(".")[1] for p in parts] == ["part0of3", "part1of3", "part2of3"]
    want, got = gbe.read_result(tmp_path / "one.npz"), gbe.read_result(tmp_path / "d.npz")
    np.testing.assert_array_equal(got["value"], want["value"])
    assert len(got["rollouts"]) == len(want["rollouts"]) == len(problem.starts) > 0
    for p, q in zip(want["rollouts"], got["rollouts"]):
        np.testing.assert_array_equal(p["states"], q["states"])
        np.testing.assert_array_equal(p["inputs"], q["inputs"])
        assert p["status"] == q["status"]
    assert got["meta"]["ranks"] == 3
    assert got["meta"]["plan"] == {**want["meta"]["plan"], "input_blocks": 1, "block_size": 0}  # unsplit
    from gbe_warp.viewer._data import (
        load,  # the viewer reads the parts through the index
    )

    view = load(tmp_path / "d.npz")
    np.testing.assert_array_equal(view.value, want["value"].astype(np.float64))
    assert len(view.rollouts) == len(problem.starts) and view.heading_axis == 2
    # a second save on 2 ranks replaces the first: its parts are gone once the new index is in place
    _save_slabs(problem, 2, tmp_path / "d.npz")
    assert len(list(tmp_path.glob("d.part*.npz"))) == 2
    np.testing.assert_array_equal(gbe.read_result(tmp_path / "d.npz")["value"], want["value"])


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A 2-rank save of the drift (small): the index and its parts, copied fresh for each test."""
    folder = tmp_path_factory.mktemp("parts")
    _save_slabs(CASES["drift_line"](), 2, folder / "r.npz")
    return folder


def _copy(saved, tmp_path):
    for p in saved.iterdir():
        shutil.copy(p, tmp_path / p.name)
    return tmp_path / "r.npz", sorted(tmp_path.glob("r.part*.npz"))


def _rewrite(path, **changes):
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    arrays.update(changes)
    for key in [k for k, v in changes.items() if v is None]:
        del arrays[key]
    np.savez(path, **arrays)


def test_a_missing_part_is_refused(saved, tmp_path):
    index, parts = _copy(saved, tmp_path)
    parts[1].unlink()
    with pytest.raises(gbe.ResultError, match=r"r\.part1of2\.[0-9a-f]+\.npz: missing \(a part of .*r\.npz\)"):
        gbe.read_result(index)


def test_a_part_of_another_save_is_refused(saved, tmp_path):
    index, parts = _copy(saved, tmp_path)
    _rewrite(parts[0], value_token=np.asarray("0" * 16))
    with pytest.raises(gbe.ResultError, match="value_token belongs to another save"):
        gbe.read_result(index)


@pytest.mark.parametrize("change,message", [
    ({"value_parts": np.asarray(["../r.npz", "x.npz"])}, "is not a file name beside the index"),
    ({"value_part_layers": np.asarray([[0, 5], [4, 11]])}, "must cover axis 0's 11 layers in order"),
    ({"value_part_layers": np.asarray([[0, 6]])}, "do not describe the part files"),
    ({"value_token": None}, "do not describe the part files"),
    ({"points": np.asarray([12])}, r"must cover axis 0's 12 layers|points or layers do not match"),
])
def test_a_tampered_index_is_refused(saved, tmp_path, change, message):
    index, _ = _copy(saved, tmp_path)
    _rewrite(index, **change)
    with pytest.raises(gbe.ResultError, match=message):
        gbe.read_result(index)


def test_a_tampered_part_is_refused(saved, tmp_path):
    index, parts = _copy(saved, tmp_path)
    with np.load(parts[1]) as f:
        value = f["value"]
    _rewrite(parts[1], value=value[:-1])
    with pytest.raises(gbe.ResultError, match=r"part1of2.*: value has shape \(4,\), expected \(5,\)"):
        gbe.read_result(index)
    _rewrite(parts[1], value=value, layers=np.asarray([5, 11]))
    with pytest.raises(gbe.ResultError, match="points or layers do not match"):
        gbe.read_result(index)


def test_the_assembled_value_is_held_to_the_budget(saved, tmp_path):
    index, _ = _copy(saved, tmp_path)
    with np.load(index) as f:
        used = sum(f[k].nbytes for k in f.files)
    with pytest.raises(gbe.ResultError, match=r"value takes 44 bytes from 2 part files, more than the 40 bytes"):
        gbe.read_result(index, budget_bytes=used + 40)
    assert gbe.read_result(index, budget_bytes=used + 44)["value"].shape == (11,)


def test_gather_is_checked_and_root_refuses_what_it_cannot_hold(monkeypatch):
    problem = CASES["drift_line"]()
    with pytest.raises(gbe.ProblemError, match="gather: must be 'auto', 'root' or 'slabs'"):
        run_ranks(2, lambda comm: gbe.solve(problem, device="cpu", comm=comm, gather="all"))
    # a result too large for the root's memory: 'auto' leaves it on the slabs, 'root' refuses
    import gbe_warp.distributed as distributed

    monkeypatch.setattr(distributed, "_result_bytes", lambda problem, keep: 10**18)
    kinds = run_ranks(2, lambda comm: type(gbe.solve(problem, device="cpu", comm=comm, threads=1)).__name__)
    assert kinds == ["SlabSolution", "SlabSolution"]
    with pytest.raises(gbe.GbeError, match="rank 0 cannot hold the gathered result"):
        run_ranks(2, lambda comm: gbe.solve(problem, device="cpu", comm=comm, gather="root", threads=1))


def test_a_grid_beyond_int32_indices_is_planned_on_the_slabs():
    """3.6e9 nodes (more than Warp's int32 indices): planned per rank on a window of 5 layers,
    its result left on the slabs by 'auto', refused by 'root' (nothing is allocated here; the
    kernels' window indices are tested in test_grid_geometry.py)."""
    import dataclasses

    from gbe_warp.distributed import _plan_memory
    from gbe_warp.memory import available_bytes
    from gbe_warp.ranks import Ranks
    from gbe_warp.slabs import window_of

    p = CASES["point_mass_moving"]()
    problem = dataclasses.replace(p, grid=dataclasses.replace(p.grid, points=(40000, 300, 300)))
    assert problem.grid.size > 2**31
    plan = gbe.plan_step(problem, "cpu", obstacles="cull")
    window = window_of(problem.grid, 39995, 40000, 2, 0)
    free = available_bytes("cpu")

    def planned(gather):
        return run_ranks(2, lambda comm: _plan_memory(problem, window, plan, "auto", None, free, "cpu",
                                                      Ranks(comm), gather))

    (memory, gathered), _ = planned("auto")
    assert not gathered and memory.keep_values  # (T + 1) slices of a 7-layer window fit easily
    with pytest.raises(gbe.ProblemError, match="rank 0 cannot hold the gathered result"):
        planned("root")


def test_a_rollout_that_cannot_run_is_the_same_error_on_every_rank():
    """keep='final' holds neither V(·, t) nor the policy for every t: every rank raises the
    ProblemError one process raises (checked before anything is built or exchanged)."""
    problem = CASES["drift_line"]()
    errors = {}

    def body(comm):
        s = gbe.solve(problem, device="cpu", comm=comm, gather="slabs", keep="final", threads=1)
        try:
            s.rollout([[0.1]])
        except gbe.GbeError as exc:
            errors[comm.Get_rank()] = exc

    run_ranks(2, body)
    assert sorted(errors) == [0, 1] and all(type(e) is gbe.ProblemError for e in errors.values())
    assert {str(e) for e in errors.values()} == {"rollouts: rollouts need V(·, t) or the policy for every t, and "
                                                 "this solve kept neither (keep='final', or keep='auto' where neither "
                                                 "fitted the memory budget)"}


def test_a_full_disk_on_one_rank_fails_the_save_everywhere_and_keeps_the_old_result(saved, tmp_path, monkeypatch):
    """Rank 1 cannot write its part: every rank raises (rank 1 its OSError, rank 0 naming rank 1),
    no index is written over the previous result, which still reads."""
    import threading

    import gbe_warp.results as results

    index, _ = _copy(saved, tmp_path)
    before, files = gbe.read_result(index)["value"], sorted(tmp_path.iterdir())
    real = results.write_npz_atomic
    local = threading.local()

    def flaky(path, arrays, compressed=True):
        if getattr(local, "rank", None) == 1:
            raise OSError(28, "No space left on device")
        return real(path, arrays, compressed)

    monkeypatch.setattr(results, "write_npz_atomic", flaky)
    problem = CASES["drift_line"]()
    errors = {}

    def body(comm):
        local.rank = comm.Get_rank()
        s = gbe.solve(problem.replace(horizon=3), device="cpu", comm=comm, gather="slabs", threads=1)
        try:
            s.save(index)
        except (OSError, gbe.GbeError) as exc:
            errors[comm.Get_rank()] = exc

    run_ranks(2, body)
    assert isinstance(errors[1], OSError) and "No space left on device" in str(errors[1])
    assert isinstance(errors[0], gbe.GbeError) and str(errors[0]).startswith("rank 1: ")
    np.testing.assert_array_equal(gbe.read_result(index)["value"], before)  # the previous save, intact
    assert sorted(tmp_path.iterdir()) == files  # and rank 0's new part removed


def test_the_safety_filter_on_the_slabs_is_one_process_s():
    """input_values and safe_inputs of a SlabSolution (collective; each state on the slab nearest
    it) equal one process's, bit for bit, at states spread over every slab."""
    problem = CASES["air3d"]()
    one = gbe.solve(problem, device="cpu", keep="values", threads=1)
    states = _starts(problem, 20)
    want_q = [one.input_values(states, t) for t in (0, problem.horizon - 1)]
    want_safe = [one.safe_inputs(x) for x in states[:4]]

    def body(comm):
        s = gbe.solve(problem, device="cpu", comm=comm, gather="slabs", keep="values", threads=1)
        return [s.input_values(states, t) for t in (0, problem.horizon - 1)], [s.safe_inputs(x) for x in states[:4]]

    for q, safe in run_ranks(3, body):
        for a, b in zip(want_q, q):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(want_safe, safe):
            np.testing.assert_array_equal(a, b)
    assert any(len(s) for s in want_safe) and np.isfinite(want_q[0]).any()
