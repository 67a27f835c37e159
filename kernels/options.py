"""Compile options every kernel factory shares."""

#: Kernels are built inside factories (closures over `wp.func`s); each gets a module of its own.
KERNEL_OPTIONS = {"enable_backward": False, "module": "unique"}


def module_options(n: int) -> dict:
    """Unroll the 2^n-corner loops (GUIDE §5: without it, 6-D ran 4× slower)."""
    return {"max_unroll": max(2**n, 64)}
