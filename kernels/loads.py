"""V read at its address. Warp's `array[i]` wraps a negative index (`if i < 0: i += shape`) and
multiplies by the array's run-time stride at every read: in the step's innermost loops (a layer's
corners, the stencil's rows) that is several instructions a load on the card and a few percent of
the CPU step. V is always one contiguous float32 array read at indices in range, so its reads can
be the address itself (Sweep.step refuses a V that is not contiguous)."""

import warp as wp


@wp.func_native("return ((const float*)value.data)[i];")
def load_contiguous(value: wp.array(dtype=wp.float32), i: int) -> float:
    """value[i] for a contiguous array and 0 <= i < its size, as Warp's indexing reads it there."""
    ...
