"""An in-process stand-in for an mpi4py communicator: R "ranks" as threads of one process, with
the point-to-point calls gbe_warp/ranks.py makes (isend/irecv of objects, Isend/Irecv of
arrays). It runs the distributed solve's own code — slabs, halo exchange, gather — in the
ordinary test suite; tests/test_mpi.py runs the same through real MPI ranks."""

from __future__ import annotations

import threading
from collections import defaultdict, deque

import numpy as np


class _Post:
    """The shared mailboxes: messages per (source, dest, tag), in the order they were sent."""

    def __init__(self, size: int):
        self.size = size
        self.lock = threading.Lock()
        self.boxes: dict = defaultdict(deque)


class _Done:
    def __init__(self, value=None):
        self.value = value

    def test(self):
        return True, self.value


class _Receive:
    def __init__(self, post: _Post, key, buffer=None):
        self.post, self.key, self.buffer, self.done, self.value = post, key, buffer, False, None

    def test(self):
        if not self.done:
            with self.post.lock:
                box = self.post.boxes[self.key]
                if box:
                    message = box.popleft()
                    if self.buffer is not None and hasattr(self.buffer, "assign"):  # a device array (CUDA-aware)
                        self.buffer.assign(message.reshape(self.buffer.shape))
                    elif self.buffer is not None:
                        np.copyto(self.buffer, message.reshape(self.buffer.shape))
                    else:
                        self.value = message
                    self.done = True
        return self.done, self.value


class ThreadComm:
    """Rank `rank` of `post`'s ranks; `cuda_aware`: it takes Warp device arrays as buffers, as a
    CUDA-aware MPI takes device memory (gbe_warp/ranks.py asks `cuda_aware` of a communicator
    that is not mpi4py's)."""

    def __init__(self, post: _Post, rank: int, cuda_aware: bool = False):
        self.post, self.rank, self.cuda_aware = post, rank, cuda_aware

    def Get_rank(self) -> int:
        return self.rank

    def Get_size(self) -> int:
        return self.post.size

    def _put(self, dest: int, tag: int, message) -> _Done:
        with self.post.lock:
            self.post.boxes[(self.rank, dest, tag)].append(message)
        return _Done()

    def isend(self, obj, dest: int, tag: int = 0):
        return self._put(dest, tag, obj)

    def irecv(self, source: int, tag: int = 0):
        return _Receive(self.post, (source, self.rank, tag))

    def Isend(self, buffer, dest: int, tag: int = 0):
        host = buffer.numpy() if hasattr(buffer, "assign") else buffer  # a device array: copied now
        return self._put(dest, tag, np.array(host, copy=True))

    def Irecv(self, buffer, source: int, tag: int = 0):
        return _Receive(self.post, (source, self.rank, tag), buffer)


def run_ranks(size: int, body, cuda_aware: bool = False):
    """body(comm) on `size` threads, one ThreadComm each; their results in rank order (the first
    exception any raised is raised again)."""
    post = _Post(size)
    results, errors = [None] * size, [None] * size

    def run(rank: int):
        try:
            results[rank] = body(ThreadComm(post, rank, cuda_aware))
        except BaseException as exc:  # noqa: BLE001 — handed to the caller below
            errors[rank] = exc

    streams = _device_streams()
    threads = [threading.Thread(target=run, args=(r,)) for r in range(size)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for device, stream in streams:  # see _device_streams
        device.set_stream(stream, sync=False)
    for error in errors:
        if error is not None:
            raise error
    return results


def _device_streams() -> list:
    """Each CUDA device's current stream. Warp's `array.numpy()` swaps in the null stream for its
    copy and restores the one it found, so ranks copying at once on one GPU can leave the null
    stream current; put back what was there, so later tests capture their CUDA graphs as before."""
    import warp as wp

    return [(device, device.stream) for device in wp.get_cuda_devices()]
