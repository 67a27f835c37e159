"""One small kernel per state dimension that evaluates the region `wp.func`s of
gbe_warp/kernels/regions.py (composed from every shape kind's `kernel_funcs`) at arrays of
states, times and boxes, for tests/test_shapes.py. Warp compiles kernels only from files, so it
lives here.

Every dimension's kernel is in one Warp module (`SHAPES_MODULE`), all defined before its first
launch: one C++ build for the whole test file. The region, points, times and boxes are data;
only the dimension picks a kernel."""

import functools

import numpy as np
import warp as wp

from gbe_warp.kernels.regions import candidate_type, region_funcs, regions_struct
from gbe_warp.kernels.types import state_type

SHAPES_MODULE = "gbe_unit_shapes"

#: State dimensions with a region kernel.
DIMS = (1, 2, 3)

F32 = wp.array(dtype=wp.float32)
I32 = wp.array(dtype=wp.int32)


def _region_kernel(n: int):
    vec = state_type(n)
    cvec = candidate_type()
    Regions = regions_struct()
    funcs = region_funcs(n, meshes=n >= 3)  # a mesh tests three axes
    contains = funcs.contains
    keep_in_value = funcs.keep_in_value
    signed_distance = funcs.signed_distance
    candidates = funcs.candidates
    in_candidates = funcs.in_candidates

    @wp.kernel(name=f"unit_region_{n}", module=SHAPES_MODULE)
    def region_kernel(
        region: Regions,
        y: wp.array(dtype=vec),
        t: F32,
        lo: wp.array(dtype=vec),
        hi: wp.array(dtype=vec),
        contains_out: I32,
        keep_in_out: F32,
        distance_out: F32,
        culled_out: I32,
        candidates_out: wp.array(dtype=cvec),
    ):
        """Thread i: the region's tests at (y[i], t[i]), and the cull of the box [lo[i], hi[i]]
        at t[i] asked about y[i]."""
        i = wp.tid()
        contains_out[i] = contains(region, y[i], t[i])
        keep_in_out[i] = keep_in_value(region, y[i], t[i])
        distance_out[i] = signed_distance(region, y[i], t[i])
        cand = candidates(region, lo[i], hi[i], t[i])
        candidates_out[i] = cand
        culled_out[i] = in_candidates(region, cand, y[i], t[i])

    return region_kernel


@functools.cache
def region_kernels() -> dict:
    """{n: the region kernel of dimension n for n in DIMS}."""
    wp.set_module_options({"enable_backward": False}, module=SHAPES_MODULE)
    return {n: _region_kernel(n) for n in DIMS}


def evaluate(region_struct, n: int, y, t, lo=None, hi=None, device: str = "cpu") -> dict:
    """Launch the kernel of dimension n over the rows of y (P, n) with times t (P,) and boxes
    [lo, hi] (P, n each; default: the point itself). Returns NumPy arrays `contains`, `keep_in`,
    `distance`, `culled` (P,) and `candidates` (P, CANDIDATES + 2)."""
    kernel = region_kernels()[n]
    vec = state_type(n)
    y = np.ascontiguousarray(y, dtype=np.float32).reshape(-1, n)
    count = y.shape[0]
    t = np.broadcast_to(np.asarray(t, dtype=np.float32), (count,)).copy()
    lo = y if lo is None else np.ascontiguousarray(lo, dtype=np.float32).reshape(-1, n)
    hi = y if hi is None else np.ascontiguousarray(hi, dtype=np.float32).reshape(-1, n)
    outs = {
        "contains": wp.zeros(count, dtype=wp.int32, device=device),
        "keep_in": wp.zeros(count, dtype=wp.float32, device=device),
        "distance": wp.zeros(count, dtype=wp.float32, device=device),
        "culled": wp.zeros(count, dtype=wp.int32, device=device),
        "candidates": wp.zeros(count, dtype=candidate_type(), device=device),
    }
    wp.launch(kernel, dim=count, device=device, inputs=[
        region_struct,
        wp.array(y, dtype=vec, device=device),
        wp.array(t, dtype=wp.float32, device=device),
        wp.array(lo, dtype=vec, device=device),
        wp.array(hi, dtype=vec, device=device),
    ], outputs=[outs["contains"], outs["keep_in"], outs["distance"], outs["culled"], outs["candidates"]])
    return {k: v.numpy() for k, v in outs.items()}
