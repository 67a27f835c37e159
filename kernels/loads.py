"""V and the input runs' tables read at their addresses. Warp's `array[i]` wraps a negative index
(`if i < 0: i += shape`) and multiplies by the array's run-time stride at every read: in the
step's innermost loops (a layer's corners, the stencil's rows, a node's runs) that is several
instructions a load on the card and a few percent of the CPU step (BENCHMARKS.md, "V read at its
address"). V is always one contiguous float32 array read at indices in range (Sweep.step refuses
one that is not contiguous), and the axis tables and runs are arrays the sweep allocates itself
(gbe_warp/args.py), so their reads can be the address itself."""

import warp as wp


@wp.func_native("return ((const float*)value.data)[i];")
def load_contiguous(value: wp.array(dtype=wp.float32), i: int) -> float:
    """value[i] for a contiguous array and 0 <= i < its size, as Warp's indexing reads it there."""
    ...


@wp.func_native("return ((const wp::vec_t<4,wp::int32>*)table.data)[i];")
def load_vec4i(table: wp.array(dtype=wp.vec4i), i: int) -> wp.vec4i:
    """`load_contiguous` of a table of vec4i."""
    ...


@wp.func_native("return ((const wp::vec_t<2,wp::float32>*)table.data)[i];")
def load_vec2(table: wp.array(dtype=wp.vec2), i: int) -> wp.vec2:
    """`load_contiguous` of a table of vec2."""
    ...


@wp.func_native("return ((const wp::vec_t<4,wp::float32>*)table.data)[i];")
def load_vec4(table: wp.array(dtype=wp.vec4), i: int) -> wp.vec4:
    """`load_contiguous` of a table of vec4."""
    ...


@wp.func_native("""
#if defined(__CUDA_ARCH__)
return 0;
#else
return 1;
#endif
""")
def on_cpu() -> int:
    """1 in a kernel compiled for the CPU, 0 on the card: a constant the compiler folds, for a
    path measured on one and not yet on the other (the card's code then stays as it was)."""
    ...
