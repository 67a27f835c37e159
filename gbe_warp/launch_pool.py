"""`LaunchPool`: one CPU launch cut into pieces of its threads, run by a fixed set of threads.

Warp runs a CPU launch on the calling thread, and ctypes releases the GIL while the kernel runs,
so the pieces of one launch run in parallel from Python threads. What a piece costs besides its
work is Python's, under the GIL, so it adds up across threads instead of dividing: `wp.launch`
packs every argument (about 20 µs), and a ThreadPoolExecutor's future and its wake-up as much
again — at 16 threads × 4 pieces, milliseconds a step. Here a piece is a recorded `wp.Launch`
(packed once; an argument that changed is packed once a call and shared by the pieces), and the
threads, the calling one among them, claim pieces from one counter, woken and awaited by plain locks.
A recorded launch still builds its argument struct at every call (about 6 µs for four arguments):
the pool builds each piece's once, refreshes them once a call from one template (the pieces
differ only in their last argument, the first thread), and calls the kernel's entry point
itself (`_Direct`: 0.3 µs a piece). Every piece computes what the one launch would, so the result
does not depend on who ran what."""

from __future__ import annotations

import ctypes
import functools
import itertools
import threading
from collections import OrderedDict

import numpy as np
import warp as wp

try:
    from warp._src import context as wp_context
except ImportError:  # a Warp before its _src layout
    from warp import context as wp_context

#: Recorded launches kept per pool: a solve uses a few (the step's pieces, the terminal's, a
#: slab's boundary and interior), so the oldest beyond this are dropped rather than kept forever.
KEPT_LAUNCHES = 16


class _Shared:
    """What the workers see (not the pool itself, so that a pool nobody holds can be collected
    and its `__del__` stop them). Each worker waits on its own lock, released to start it, and
    releases its own to say it is done: plain locks, the cheapest hand-off CPython has (a
    Barrier or a Condition runs Python code under the GIL for each thread it wakes)."""

    def __init__(self, workers: int):
        self.go = [_locked() for _ in range(workers)]
        self.done = [_locked() for _ in range(workers)]
        self.stop = False
        self.launches: list = []
        self.counter = itertools.count()
        self.errors: list[BaseException] = []

    def work(self) -> None:
        """Claim and run pieces until none is left (`next` on the counter is atomic under the GIL)."""
        launches, counter = self.launches, self.counter
        try:
            while True:
                i = next(counter)
                if i >= len(launches) or self.stop:  # stop: the pool closes mid-run (a signal)
                    return
                launches[i]()
        except BaseException as exc:  # reported by the calling thread
            self.errors.append(exc)


def _locked():
    lock = threading.Lock()
    lock.acquire()
    return lock


def _worker(shared: _Shared, i: int) -> None:
    go, done = shared.go[i], shared.done[i]
    while True:
        go.acquire()
        if shared.stop:
            return
        shared.work()
        done.release()


class LaunchPool:
    """`threads` threads (the caller and threads − 1 workers) for CPU launches on `device`:
    `run(kernel, inputs, pieces)` launches `kernel` over each piece (begin, end) of its threads, with
    `inputs` and the piece's begin as its last argument, and returns when every piece is done."""

    def __init__(self, threads: int, device: str = "cpu"):
        if threads < 2:
            raise ValueError(f"a launch pool needs at least 2 threads, got {threads}")
        self.threads, self.device = threads, device
        self._shared = _Shared(threads - 1)
        self._recorded: OrderedDict = OrderedDict()  # (kernel, pieces) -> [launches, the inputs they hold]
        self._direct: dict = {}  # (kernel, pieces) -> their _Direct calls
        self._workers = [threading.Thread(target=_worker, args=(self._shared, i), name=f"gbe-step-{i}", daemon=True)
                         for i in range(threads - 1)]
        for worker in self._workers:
            worker.start()

    def run(self, kernel, inputs: list, pieces: list[tuple[int, int]]) -> None:
        if self._shared is None:
            raise RuntimeError("the launch pool is closed")
        key = (kernel, tuple(piece for piece in pieces if piece[1] > piece[0]))
        direct = self._direct.get(key)
        launches = self._launches(kernel, inputs, list(key[1]), first_only=direct is not None)
        if direct is None and launches:
            direct = _Direct.of(launches)
            if direct is not None:
                self._direct[key] = direct
        shared = self._shared
        shared.launches = direct.refresh(launches) if direct is not None else [launch.launch for launch in launches]
        shared.counter, shared.errors = itertools.count(), []
        try:
            for go in shared.go:
                go.release()
            shared.work()
            for done in shared.done:
                done.acquire()
        except BaseException:  # a signal while the workers run: their locks no longer pair up, and
            self.close()       # the caller may free what they read once this returns, so it waits for them
            raise
        if shared.errors:
            raise shared.errors[0]

    def _launches(self, kernel, inputs: list, pieces: list[tuple[int, int]], first_only: bool = False) -> list:
        """The pieces' recorded launches holding `inputs`: an argument that is not the one they
        hold (another array, another t) is packed once, by the first, and shared by the rest
        (`first_only`: by the first alone, whose params the pieces' direct calls copy)."""
        if not pieces:
            return []
        key = (kernel, tuple(pieces))
        entry = self._recorded.get(key)
        if entry is None:
            launches = [wp.launch(kernel, dim=end - begin, inputs=[*inputs, begin], device=self.device,
                                  record_cmd=True) for begin, end in pieces]
            self._recorded[key] = [launches, list(inputs)]
            while len(self._recorded) > KEPT_LAUNCHES:
                self._direct.pop(self._recorded.popitem(last=False)[0], None)
            return launches
        self._recorded.move_to_end(key)
        launches, held = entry
        first = launches[0]
        for i, value in enumerate(inputs):
            if _same(value, held[i]):
                continue
            first.set_param_at_index(i, value)
            packed = first.params[i + 1]  # params[0] is the launch bounds
            for launch in launches[1:] if not first_only else ():
                if isinstance(packed, ctypes.Structure):  # an array's or a struct's: read, never written
                    launch.set_param_at_index_from_ctype(i, packed)
                elif isinstance(packed, ctypes._SimpleCData):  # a number: each launch keeps its own
                    launch.set_param_at_index_from_ctype(i, packed.value)
                else:  # a vector, a matrix
                    launch.set_param_at_index(i, value)
            held[i] = value
        return launches

    def close(self) -> None:
        """Stop the workers and wait for them: each finishes the piece it runs and claims no other
        (a piece left running would read arrays its caller frees, or the interpreter tears down,
        once this returns: a segfault at exit after a signal). `run` is refused afterwards."""
        shared, self._shared = getattr(self, "_shared", None), None
        if shared is not None:
            shared.stop, shared.launches = True, []
            for go in shared.go:
                try:
                    go.release()
                except RuntimeError:  # released by `run` and not taken yet: the worker takes it and stops
                    pass
            current = threading.current_thread()
            for worker in getattr(self, "_workers", ()):
                if worker is not current and worker.ident is not None:  # `__del__` may run on a worker
                    worker.join()
            self._recorded.clear()
            self._direct.clear()

    def __del__(self):
        self.close()


class _Direct:
    """The pieces of one recorded launch called at the kernel's CPU entry point, as Warp's
    `invoke` calls it — `forward(&bounds, &args)` with the kernel's arguments in one ctypes struct
    — but with each piece's struct built once, side by side in one array. `refresh` copies the
    call's arguments into a template (a struct argument's fields may have changed in place, so
    every argument is copied once a call) and the template's bytes up to the last argument into
    every piece's struct at once (a NumPy view of the array: one copy, not one a piece)."""

    def __init__(self, forward, fields, bounds: list, structs, prefix: int):
        self.fields, self.prefix = fields, prefix
        self.template = structs._type_()
        self.structs = structs  # kept: the views below and the calls point into it
        size = ctypes.sizeof(structs._type_)
        self.rows = np.frombuffer(structs, dtype=np.uint8).reshape(len(structs), size)[:, :prefix]
        self.template_row = np.frombuffer(self.template, dtype=np.uint8)[:prefix]
        self.calls = [functools.partial(forward, ctypes.byref(b), ctypes.byref(a)) for b, a in zip(bounds, structs)]

    @staticmethod
    def of(launches: list) -> "_Direct | None":
        """The direct calls of `launches`, or None where a launch is not the plain CPU forward call
        this knows (another Warp, a cooperative or adjoint kernel, a capture): Warp's launch then."""
        try:
            first = launches[0]
            if (not first.device.is_cpu or first.adjoint or first.block_dim > 1
                    or getattr(wp_context.runtime, "_apic_capture", None) is not None):
                return None
            args = first.kernel.adj.args
            fields = [(arg.label, type(first.params[1 + i])) for i, arg in enumerate(args)]
            if len(first.params) != 1 + len(fields) or fields[-1][1] is not ctypes.c_int:
                return None
            Args = type("ArgsStruct", (ctypes.Structure,), {"_fields_": fields})
            structs = (Args * len(launches))()
            for struct, launch in zip(structs, launches):
                for i, (name, _) in enumerate(fields):
                    setattr(struct, name, launch.params[1 + i])
            return _Direct(first.hooks.forward, fields, [launch.params[0] for launch in launches], structs,
                           getattr(Args, fields[-1][0]).offset)
        except (AttributeError, TypeError, IndexError):
            return None

    def refresh(self, launches: list) -> list:
        """The pieces' calls with this call's arguments (held by `launches`' params)."""
        params, template = launches[0].params, self.template
        for i, (name, _) in enumerate(self.fields[:-1]):
            setattr(template, name, params[1 + i])
        self.rows[:] = self.template_row
        return self.calls


def _same(a, b) -> bool:
    """Whether a held argument stands for `a` still: the same object (a Warp struct's packed
    form is the one its field setters write, so the launches see a changed field), or the same
    number."""
    if isinstance(a, (int, float)) and not isinstance(a, bool):
        return type(a) is type(b) and a == b
    return a is b
