"""The CPU step's pool of threads (gbe_warp/launch_pool.py): every piece runs once with the
arguments of this call — a new array, a new number, a struct's changed field — a worker's error
reaches the caller, a closed pool stops its threads and refuses work, and a signal mid-run returns
only once no worker runs a piece."""

import signal
import threading
import time

import numpy as np
import pytest
import warp as wp

from gbe_warp.launch_pool import LaunchPool


@wp.struct
class Offset:
    shift: float
    times: wp.array(dtype=wp.float32)


@wp.kernel
def add_kernel(out: wp.array(dtype=wp.float32), t: int, scale: float, offset: Offset, first: int):
    i = wp.tid() + first
    out[i] = out[i] + float(t) * scale + offset.shift + offset.times[0] + 1000.0


def _offset(shift: float, times: float) -> Offset:
    offset = Offset()
    offset.shift = shift
    offset.times = wp.array([times], dtype=wp.float32, device="cpu")
    return offset


@pytest.mark.parametrize("threads", [2, 3, 5])
def test_every_piece_runs_once_with_this_calls_arguments(threads):
    pool = LaunchPool(threads)
    try:
        pieces = [(0, 3), (3, 3), (3, 10), (10, 11), (11, 40)]  # one empty, unequal sizes
        out = wp.zeros(40, dtype=wp.float32, device="cpu")
        offset = _offset(0.5, 0.0)
        pool.run(add_kernel, [out, 2, 1.0, offset], pieces)
        assert np.array_equal(out.numpy(), np.full(40, 1002.5, np.float32))
        pool.run(add_kernel, [out, 3, 1.0, offset], pieces)  # a new t
        assert np.array_equal(out.numpy(), np.full(40, 2006.0, np.float32))
        other = wp.zeros(40, dtype=wp.float32, device="cpu")
        offset.shift = 0.25  # the same struct, a changed field
        offset.times = wp.array([8.0], dtype=wp.float32, device="cpu")
        pool.run(add_kernel, [other, 3, 2.0, offset], pieces)  # a new array and a new float
        assert np.array_equal(other.numpy(), np.full(40, 1014.25, np.float32))
        assert np.array_equal(out.numpy(), np.full(40, 2006.0, np.float32))
        pool.run(add_kernel, [out, 0, 2.0, _offset(0.0, 0.0)], [(0, 20)])  # other pieces, a new struct
        assert np.array_equal(out.numpy(), np.r_[np.full(20, 3006.0), np.full(20, 2006.0)].astype(np.float32))
    finally:
        pool.close()


class _Failing:
    def launch(self):
        raise RuntimeError("piece failed")


def test_a_pieces_error_reaches_the_caller_and_the_pool_goes_on():
    pool = LaunchPool(3)
    try:
        pool._launches = lambda kernel, inputs, pieces, **_: [_Failing() for _ in pieces]
        with pytest.raises(RuntimeError, match="piece failed"):
            pool.run(add_kernel, [], [(0, 1), (1, 2), (2, 3), (3, 4)])
        del pool._launches
        out = wp.zeros(4, dtype=wp.float32, device="cpu")
        pool.run(add_kernel, [out, 0, 0.0, _offset(0.0, 0.0)], [(0, 2), (2, 4)])
        assert np.array_equal(out.numpy(), np.full(4, 1000.0, np.float32))
    finally:
        pool.close()


def test_a_closed_pool_stops_its_threads_and_refuses_work():
    before = {t for t in threading.enumerate() if t.name.startswith("gbe-step")}
    pool = LaunchPool(4)
    workers = [t for t in threading.enumerate() if t.name.startswith("gbe-step") and t not in before]
    assert len(workers) == 3
    pool.close()
    for worker in workers:
        worker.join(timeout=10)
        assert not worker.is_alive()
    with pytest.raises(RuntimeError, match="closed"):
        pool.run(add_kernel, [], [(0, 1)])
    with pytest.raises(ValueError, match="at least 2"):
        LaunchPool(1)


def test_the_pieces_are_called_at_the_kernels_entry_point_with_this_calls_arguments(monkeypatch):
    """The pool calls each piece's kernel itself, its argument struct built once and refreshed a
    call (a recorded launch would build it again at every piece): Warp's own launch is never
    called, and a new array, number or struct field still reaches every piece."""
    def refused(self, stream=None):
        raise AssertionError("the pool called Warp's launch")

    pool = LaunchPool(3)
    try:
        pieces = [(0, 7), (7, 8), (8, 30)]
        out = wp.zeros(30, dtype=wp.float32, device="cpu")
        offset = _offset(0.5, 0.0)
        monkeypatch.setattr(wp.Launch, "launch", refused)
        pool.run(add_kernel, [out, 2, 1.0, offset], pieces)
        assert np.array_equal(out.numpy(), np.full(30, 1002.5, np.float32))
        offset.shift = 0.25  # the same struct, a changed field: copied at the next call
        other = wp.zeros(30, dtype=wp.float32, device="cpu")
        pool.run(add_kernel, [other, 5, 2.0, offset], pieces)
        assert np.array_equal(other.numpy(), np.full(30, 1010.25, np.float32))
        assert np.array_equal(out.numpy(), np.full(30, 1002.5, np.float32))
        assert len(pool._direct) == 1
    finally:
        pool.close()


class _Piece:
    """A piece that, on a worker, runs for a while and records its start and its end; on the
    calling thread, it waits until a worker has begun (so that the caller then waits for them)."""

    def __init__(self, begun: threading.Event, started: list, finished: list):
        self.begun, self.started, self.finished = begun, started, finished

    def launch(self):
        if threading.current_thread() is threading.main_thread():
            self.begun.wait(10)
            return
        self.started.append(True)
        self.begun.set()
        time.sleep(0.5)
        self.finished.append(True)


class _Signalled(BaseException):
    pass


def _raise_signalled(signum, frame):
    raise _Signalled()


def test_a_signal_mid_run_returns_once_no_worker_runs_a_piece():
    """The CLI's SIGTERM/SIGHUP raise in the calling thread while the workers run pieces: the
    caller then frees the arrays they read and the interpreter exits, so `run` must not raise
    before every worker is out of its piece (a segfault at exit, 1 run in 12, before)."""
    assert threading.current_thread() is threading.main_thread()
    pool = LaunchPool(3)
    workers = pool._workers
    begun, started, finished = threading.Event(), [], []
    pool._launches = lambda kernel, inputs, pieces, **_: [_Piece(begun, started, finished) for _ in pieces]
    saved = signal.signal(signal.SIGALRM, _raise_signalled)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.15)  # while the workers sleep in their pieces
        with pytest.raises(_Signalled):
            pool.run(add_kernel, [], [(0, 1), (1, 2), (2, 3), (3, 4)])
        assert started and len(finished) == len(started)
        assert not any(worker.is_alive() for worker in workers)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, saved)
        pool.close()
