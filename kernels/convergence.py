"""What the fixed-point iteration (gbe_warp/convergence.py) measures after each step: how many
nodes changed and by how much."""

import functools

import warp as wp

from .options import KERNEL_OPTIONS


@functools.cache
def build_change_kernel():
    """Kernel `gbe_change`: for V before and after a step, count the nodes that changed
    (`changed_out[0]`) and the largest change (`largest_out[0]`; +inf when a node gained or lost
    its value)."""

    @wp.kernel(**KERNEL_OPTIONS)
    def gbe_change(before: wp.array(dtype=wp.float32), after: wp.array(dtype=wp.float32),
                   changed_out: wp.array(dtype=wp.int32), largest_out: wp.array(dtype=wp.float32)):
        i = wp.tid()
        a = before[i]
        b = after[i]
        if a == b:  # +inf (no value) included
            return
        wp.atomic_add(changed_out, 0, 1)
        if wp.isfinite(a) and wp.isfinite(b):
            wp.atomic_max(largest_out, 0, wp.abs(a - b))
        else:
            wp.atomic_max(largest_out, 0, wp.inf)

    return gbe_change


@functools.cache
def build_unreachable_kernel():
    """Kernel `gbe_unreachable`: a node whose value moved when the cap moved holds a value that is
    not a step count (min_time's fixed point): it becomes +inf, unreachable. `value` and `previous`
    are the second pass's last two iterates (the same vector unless float32 rounding left V
    alternating between two: a node that equals the first pass's V at either kept its value)."""

    @wp.kernel(**KERNEL_OPTIONS)
    def gbe_unreachable(first_cap: wp.array(dtype=wp.float32), value: wp.array(dtype=wp.float32),
                        previous: wp.array(dtype=wp.float32)):
        i = wp.tid()
        if first_cap[i] != value[i] and first_cap[i] != previous[i]:
            value[i] = wp.inf

    return gbe_unreachable


@functools.cache
def build_raise_cap_kernel():
    """Kernel `gbe_raise_cap`: nodes at the cap (not reached) start the second pass at the new cap,
    so that it needs as many steps as the longest chain of reads, not the cap's distance."""

    @wp.kernel(**KERNEL_OPTIONS)
    def gbe_raise_cap(value: wp.array(dtype=wp.float32), cap: float, new_cap: float):
        i = wp.tid()
        if value[i] == cap:
            value[i] = new_cap

    return gbe_raise_cap
