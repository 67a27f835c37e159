"""Float tests the kernels inline. Warp's `wp.isinf` is, on the CPU backend, a call out of the JIT
code into Warp's runtime (`_wp_isinf`, through the GOT, on a double): in a node's input loop that
call and the register spills around it cost more than the compare it stands for."""

import warp as wp


@wp.func
def infinite(v: float) -> bool:
    """wp.isinf(v), bit for bit: +inf or -inf (NaN is neither)."""
    return v == wp.inf or v == -wp.inf


@wp.func
def not_a_number(v: float) -> bool:
    """wp.isnan(v), bit for bit (out of line on the CPU backend too): only NaN differs from itself."""
    return v != v
