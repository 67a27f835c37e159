"""A CPU step split over threads (gbe_warp/sweep.py): the same V and policy bit for bit, for any
number of threads and slabs that do not divide the grid evenly, and clear errors for bad counts."""

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp.sweep import cpu_threads, max_threads

from test_plans import PROBLEMS


@pytest.mark.parametrize("name", ["dubins", "point_mass"])
def test_threads_give_the_one_thread_answer_bit_for_bit(device, name):
    if device != "cpu":
        pytest.skip("threads split CPU steps only")
    problem = PROBLEMS[name]()[0]
    one = gbe.solve(problem, device="cpu", keep="values", threads=1)
    for threads in (2, 3, 7):
        many = gbe.solve(problem, device="cpu", keep="values", threads=threads)
        for t in range(problem.horizon + 1):
            assert np.array_equal(one.value(t), many.value(t)), (threads, t)
        assert np.array_equal(one.policy(0), many.policy(0))
    policy = gbe.solve(problem, device="cpu", keep="policy", threads=5)
    assert np.array_equal(one.policy(0), policy.policy(0))


def test_a_small_grid_runs_on_one_thread_unless_asked(monkeypatch):
    """A hand-off to a thread costs about 0.1 ms a step: not worth it for a few thousand pairs."""
    monkeypatch.setenv("GBE_THREADS", "4")
    problem = PROBLEMS["dubins"]()[0]
    assert gbe.solve(problem, device="cpu", keep="final").timings["threads"] == 1
    assert gbe.solve(problem, device="cpu", keep="final", threads=3).timings["threads"] == 3


def test_thread_counts_are_checked(monkeypatch):
    assert cpu_threads(3) == 3
    monkeypatch.setenv("GBE_THREADS", "2")
    assert cpu_threads() == 2
    monkeypatch.setenv("GBE_THREADS", "many")
    with pytest.raises(gbe.ProblemError, match="GBE_THREADS"):
        cpu_threads()
    monkeypatch.delenv("GBE_THREADS")
    assert cpu_threads() >= 1
    for bad in (0, -1, 1.5, True, max_threads() + 1, 20_000):
        with pytest.raises(gbe.ProblemError) as err:
            cpu_threads(bad)
        assert err.value.key == "threads"
    assert cpu_threads(max_threads()) == max_threads() >= 64
    monkeypatch.setenv("GBE_THREADS", "20000")  # thousands of Python threads: minutes to start, not a solve
    with pytest.raises(gbe.ProblemError, match="at most") as err:
        cpu_threads()
    assert err.value.key == "GBE_THREADS"


def test_the_balance_tool_times_every_piece_and_replays_the_pools_schedule(device):
    """tools/cpu_balance.py: each pooled launch's pieces timed one by one (as many as the pool
    would run: 4 a thread), and the counter's schedule replayed on known times."""
    if device != "cpu":
        pytest.skip("threads split CPU steps only")
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
    import cpu_balance

    assert cpu_balance.makespan([1.0] * 8, 4, hand_off=0.0) == 2.0
    assert cpu_balance.makespan([3.0, 1.0, 1.0, 1.0], 2, hand_off=0.0) == 3.0  # the long piece first
    assert cpu_balance.makespan([1.0, 1.0, 1.0, 3.0], 2, hand_off=0.0) == 4.0  # the long piece last waits
    assert cpu_balance.makespan([1.0] * 4, 2, hand_off=0.5) == 3.0
    problem = PROBLEMS["dubins"]()[0]
    calls, solution = cpu_balance.timed_pieces(problem, 3)
    steps = [seconds for key, seconds in calls if "gbe_step" in key]
    assert len(steps) == problem.horizon
    assert all(len(seconds) == 12 and min(seconds) > 0.0 for seconds in steps)
    one = gbe.solve(problem, device="cpu", keep="final", threads=1)
    assert np.array_equal(one.value(0), solution.value(0))  # the pieces, one by one, compute the same V
