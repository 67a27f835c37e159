"""kernels/fastdiv.py: division by a launch's fixed divisor as a multiply and a shift, exact for
every int32 dividend and divisor — the host's (multiplier, shift) against Python's //, and the
kernel function against NumPy's // on the dividends nearest each edge."""

import random

import numpy as np
import pytest
import warp as wp

from gbe_warp.kernels.fastdiv import LIMIT, Divisor, divide, divisor, divisor_magic, fast_div


def divisors() -> list[int]:
    rng = random.Random(7)
    near_powers = [(1 << k) + e for k in range(32) for e in (-1, 0, 1) if 1 <= (1 << k) + e < LIMIT]
    return sorted(set(range(1, 2000)) | set(near_powers) | {rng.randrange(1, LIMIT) for _ in range(3000)}
                  | {46340, 32 ** 6 // 32, 1_073_741_823})


def dividends(d: int) -> list[int]:
    """0, the top of int32 and the dividends either side of the quotient's steps there."""
    top = (LIMIT - 1) // d * d
    return [n for n in (0, 1, d - 1, d, d + 1, 2 * d - 1, top - 1, top, top + d - 1, LIMIT - 2, LIMIT - 1)
            if 0 <= n < LIMIT]


def test_the_multiplier_and_shift_divide_exactly():
    rng = random.Random(11)
    checked = 0
    for d in divisors():
        multiplier, shift = divisor_magic(d)
        assert 0 < multiplier < 1 << 32
        for n in dividends(d) + [rng.randrange(LIMIT) for _ in range(20)]:
            assert (n * multiplier) >> shift == n // d, (n, d)
            checked += 1
    assert checked > 100_000


@pytest.mark.parametrize("d", [0, -3, LIMIT])
def test_a_divisor_outside_int32_is_refused(d):
    with pytest.raises(ValueError, match="fast divisor"):
        divisor_magic(d)


@wp.kernel
def _divide_kernel(n_in: wp.array(dtype=wp.int32), multiplier_in: wp.array(dtype=wp.uint32),
                   shift_in: wp.array(dtype=wp.int32), d_in: wp.array(dtype=wp.int32),
                   fast_out: wp.array(dtype=wp.int32), struct_out: wp.array(dtype=wp.int32), by: Divisor):
    i = wp.tid()
    fast_out[i] = fast_div(n_in[i], multiplier_in[i], shift_in[i])
    struct_out[i] = divide(n_in[i], by)


def test_the_kernel_function_divides_as_numpy(device):
    rng = random.Random(3)
    pairs = [(n, d) for d in rng.sample(divisors(), 600) for n in dividends(d)]
    n = np.array([p[0] for p in pairs], np.int32)
    d = np.array([p[1] for p in pairs], np.int32)
    magic = [divisor_magic(int(x)) for x in d]
    args = [wp.array(n, dtype=wp.int32, device=device),
            wp.array(np.array([m for m, _ in magic], np.uint32), dtype=wp.uint32, device=device),
            wp.array(np.array([s for _, s in magic], np.int32), dtype=wp.int32, device=device),
            wp.array(d, dtype=wp.int32, device=device)]
    fast = wp.zeros(len(pairs), dtype=wp.int32, device=device)
    by_seven = wp.zeros(len(pairs), dtype=wp.int32, device=device)
    wp.launch(_divide_kernel, dim=len(pairs), inputs=[*args, fast, by_seven, divisor(7)], device=device)
    np.testing.assert_array_equal(fast.numpy(), n // d)
    np.testing.assert_array_equal(by_seven.numpy(), n // 7)
    assert len(pairs) > 3000
