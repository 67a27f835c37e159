"""Warp's start for the command line: `wp.init()` without its banner or the native "no CUDA
driver" warning, and — for `gbe-warp solve` — that start and the device's context in a thread
while the rest of the solve imports (WarpStart)."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile

from .errors import ProblemError


def init_warp() -> None:
    """Initialise Warp without its banner, and without the native 'no CUDA driver' warning on
    CPU-only machines (asking for --device cuda there still gives our own clear error)."""
    import warp as wp

    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = wp.LOG_WARNING
    wp.config.quiet = True
    with native_stderr_filtered("Could not find or load the NVIDIA CUDA driver"):
        wp.init()


class WarpStart:
    """Warp's native start — the CUDA driver and, for one process on a GPU, the device's context —
    in a thread, while the CLI imports the rest of the solve (NumPy among them) and loads the scene
    in this one: on the GPU machine about half a second that no longer comes on top (BENCHMARKS.md,
    the first solve). `join()` waits for it and raises what it raised. Warp itself is imported here first:
    an import is Python's work, which a thread would not overlap."""

    def __init__(self, device: str):
        import threading

        import warp  # noqa: F401

        self._device, self._error = device, None
        self._thread = threading.Thread(target=self._run, name="gbe-warp start", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            init_warp()
            from .ranks import launched_ranks

            if self._device != "cpu" and launched_ranks() == 1:  # ranks choose their devices later
                from . import _warp

                try:
                    name = _warp.resolve_device(self._device)
                except ProblemError:  # the solve reports a device it does not have
                    return
                import warp as wp

                device = wp.get_device(name)
                if device.is_cuda:
                    device.context  # noqa: B018 - acquired now, not by the solve's first allocation
        except BaseException as exc:  # noqa: BLE001 - handed to join(), raised in the main thread
            self._error = exc

    def join(self, report: bool = True) -> None:
        self._thread.join()
        if report and self._error is not None:
            raise self._error


@contextlib.contextmanager
def native_stderr_filtered(drop: str):
    """File descriptor 2 captured while the body runs (native code writes there, past sys.stderr),
    then written back without the lines that contain `drop`."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        fd = 2
    try:
        sys.stderr.flush()
        saved = os.dup(fd)
    except OSError:
        yield
        return
    with tempfile.TemporaryFile(mode="w+b") as capture:
        os.dup2(capture.fileno(), fd)
        try:
            yield
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            capture.seek(0)
            text = capture.read().decode("utf-8", "replace")
            kept = [line for line in text.splitlines() if drop not in line]
            if kept:
                print("\n".join(kept), file=sys.stderr)
