"""Warp types shared by all kernels, made once per dimension and cached so they are identical objects."""


import functools

import warp as wp

#: Fractional grid coordinates within this many cells of a node count as on the node. It makes
#: moves that land on nodes exact (no 1e-7 weight on a neighbour, which could be +inf).
SNAP = 1.0e-4


@functools.cache
def state_type(n: int):
    """The `wp.vec` of a state with n coordinates (wp.vec2/3/4 are the same types for n = 2..4)."""
    return wp.types.vector(length=n, dtype=wp.float32)


@functools.cache
def input_type(m: int):
    return wp.types.vector(length=m, dtype=wp.float32)


@functools.cache
def index_type(n: int):
    return wp.types.vector(length=n, dtype=wp.int32)


@functools.cache
def grid_struct(n: int):
    """Kernel view of a `Grid`: origin, spacing, node counts, row-major strides, periodic flags."""
    vec = state_type(n)
    ivec = index_type(n)

    @wp.struct
    class GridArgs:
        lower: vec
        upper: vec
        spacing: vec
        inv_spacing: vec
        points: ivec
        strides: ivec
        periodic: ivec
        clamped: ivec

    return GridArgs


@wp.struct
class Regions:
    """A union of shapes in the tables of `Region.sphere_table` / `Region.box_table`."""

    spheres: wp.array2d(dtype=wp.float32)
    boxes: wp.array2d(dtype=wp.float32)
