"""A CPU step split over threads (gbe_warp/sweep.py): the same V and policy bit for bit, for any
number of threads and slabs that do not divide the grid evenly, and clear errors for bad counts."""

import numpy as np
import pytest

import gbe_warp as gbe
from gbe_warp.sweep import cpu_threads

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
    for bad in (0, -1, 1.5, True):
        with pytest.raises(gbe.ProblemError) as err:
            cpu_threads(bad)
        assert err.value.key == "threads"
