"""Compile options every kernel factory shares."""

#: Kernels are built inside factories (closures over `wp.func`s); each gets a module of its own.
KERNEL_OPTIONS = {"enable_backward": False, "module": "unique"}


#: The largest corner loop unrolled: 2^6. Up to 6-D the 2^n-corner loops unroll (GUIDE §5: without
#: it, 6-D ran 4× slower); at 7-D and 8-D they stay loops (the axis loops inside still unroll), or
#: one kernel would be 128-256 copies of the blend and compile for minutes.
MAX_UNROLLED_CORNERS = 64


def module_options(n: int) -> dict:
    """Warp unrolls every loop of a constant trip count up to `max_unroll`."""
    return {"max_unroll": MAX_UNROLLED_CORNERS}
