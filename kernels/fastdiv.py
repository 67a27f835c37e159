"""Division by a divisor fixed for a launch — a grid's point counts, a block's strides — as one
multiply and one shift instead of the GPU's ~22-instruction integer division (run 11 of
BENCHMARKS.md: the 6-D's passes spent a third of their instructions on six such divisions a node).

For 0 ≤ n < 2³¹ and 1 ≤ d < 2³¹, with p = ⌈log₂ d⌉, s = 31 + p and M = ⌈2ˢ / d⌉ (which fits
32 bits): n // d = (n · M) >> s, exactly (Granlund & Montgomery 1994; the proof is in
docs/kernels.md). The host computes (M, s) once per divisor (`divisor_magic`); a kernel takes them
as arguments or struct fields and calls `fast_div`."""

import warp as wp

#: Dividends and divisors `fast_div` is exact for: below 2³¹ (the kernels' int32 indices).
LIMIT = 1 << 31


def divisor_magic(d: int) -> tuple[int, int]:
    """(M, s) with n // d == (n * M) >> s for every 0 <= n < 2**31."""
    d = int(d)
    if not 1 <= d < LIMIT:
        raise ValueError(f"a fast divisor must be in [1, 2**31), got {d}")
    shift = 31 + (d - 1).bit_length()
    multiplier = -(-(1 << shift) // d)
    assert multiplier < 1 << 32, (d, multiplier)
    return multiplier, shift


@wp.func
def fast_div(n: int, multiplier: wp.uint32, shift: int) -> int:
    """n // d for 0 <= n < 2³¹, (multiplier, shift) = divisor_magic(d): a 32 × 32 → 64-bit product
    and a shift."""
    return int((wp.uint64(wp.uint32(n)) * wp.uint64(multiplier)) >> wp.uint64(shift))


@wp.struct
class Divisor:
    """A divisor `d` with its (multiplier, shift) for `fast_div`, as one kernel argument."""

    d: int
    multiplier: wp.uint32
    shift: int


def divisor(d: int) -> Divisor:
    """The `Divisor` struct of d (host side)."""
    multiplier, shift = divisor_magic(d)
    out = Divisor()
    out.d = int(d)
    out.multiplier = multiplier
    out.shift = shift
    return out


@wp.func
def divide(n: int, by: Divisor) -> int:
    """n // by.d for 0 <= n < 2³¹."""
    return fast_div(n, by.multiplier, by.shift)
