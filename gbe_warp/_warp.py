"""Warp set-up shared by every layer that launches: quiet initialisation, device names, small arrays."""

from __future__ import annotations

import functools

import numpy as np
import warp as wp

from .errors import ProblemError


_NO_DRIVER = "Could not find or load the NVIDIA CUDA driver"


@functools.cache
def init() -> None:
    """Initialise Warp quietly. On machines without a GPU, Warp's native code prints a CUDA-driver
    warning on stderr; we drop that one line (a CPU run is expected) and pass on anything else."""
    import os
    import sys
    import tempfile

    wp.config.quiet = True
    wp.config.log_level = wp.LOG_WARNING
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as captured:
        os.dup2(captured.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        captured.seek(0)
        text = captured.read().decode(errors="replace")
    rest = "".join(line for line in text.splitlines(keepends=True) if _NO_DRIVER not in line)
    if rest:
        sys.stderr.write(rest)
    _fix_cpu_object_names()


def _fix_cpu_object_names() -> None:
    """Settle the name Warp gives CPU objects in its kernel cache before any parallel load.

    Warp 1.20.1 names a CPU object `<module>.cpu<target hash>.o`, the hash over the LLVM version
    and the host's ISA, both read from its native library on first use and cached. When the
    first use is in `load_kernels`' worker threads at once, one of them can cache an empty
    version (a quarter to a third of the processes here; the native `wp_llvm_version` rewrites
    one static buffer with snprintf on every call, and ctypes lets the threads call it at once).
    That process then names every object `<module>.o`, misses what other processes compiled and
    compiles it all again (a warm `gbe-warp solve dubins` took 7 s instead of 3). Asking for the
    key once, here, on one thread, fills the caches."""
    try:
        wp.get_cpu_kernel_cache_key()
    except RuntimeError:  # no CPU compiler in this Warp build: no CPU objects to name
        pass


def resolve_device(device: str) -> str:
    """'auto' (the first CUDA device if there is one, else the CPU), 'cpu', 'cuda' or 'cuda:N',
    checked against what this machine has."""
    init()
    name = str(device)
    if name == "auto":
        return str(wp.get_cuda_device()) if wp.is_cuda_available() else "cpu"
    if name == "cpu":
        return name
    if name == "cuda" or name.startswith("cuda:"):
        if not wp.is_cuda_available():
            raise ProblemError("device", f"{name!r} asked for but no CUDA device is available here; "
                                         "'cpu' (or 'auto') runs on this machine's CPU")
        if name == "cuda":
            return str(wp.get_cuda_device())
        try:
            index = int(name.split(":", 1)[1])
        except ValueError:
            raise ProblemError("device", f"expected cuda:N with N a number, got {name!r}") from None
        if not 0 <= index < wp.get_cuda_device_count():
            raise ProblemError("device", f"{name!r} does not exist; this machine has {wp.get_cuda_device_count()} CUDA devices")
        return name
    raise ProblemError("device", f"expected 'auto', 'cpu', 'cuda' or 'cuda:N', got {name!r}")


def float_array(values, device: str):
    values = np.asarray(values, dtype=np.float32).reshape(-1)
    if values.size == 0:
        values = np.zeros(1, dtype=np.float32)
    return wp.array(values, dtype=wp.float32, device=device)


def load_kernels(kernels, device: str) -> None:
    """Compile (or read from Warp's cache) and load the modules of `kernels` on `device`, several
    at once: each kernel has a module of its own, and the native compile of one overlaps the
    others' (Warp's code generation, in Python, takes turns). Put the largest first."""
    import os

    init()  # the CPU objects' names settled before the worker threads ask for them
    modules = list({kernel.module.name: kernel.module for kernel in kernels if kernel is not None}.values())
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    wp.force_load(device=device, modules=modules, max_workers=min(len(modules), cores, 4) if len(modules) > 1 else 0)
