"""``jit.OneSignature``: a kernel typed on its first call, then called at its entry point."""

import gc

import numba
import numpy as np
import pytest

from fw_offboard.jit import OneSignature

#: NUMBA_DISABLE_JIT=1: the kernels are Python functions, with no dispatcher to go around.
_COMPILED = not numba.config.DISABLE_JIT  # type: ignore[attr-defined]


@numba.njit
def _fill(rng, scale, out):
    for i in range(out.shape[0]):
        out[i] = scale[0] * rng.standard_normal() + scale[1]
    return out.shape[0]


@numba.njit
def _star(*args):
    return _fill(*args)


def _live_generators() -> int:
    gc.collect()
    return sum(isinstance(o, np.random.Generator) for o in gc.get_objects())


@pytest.mark.parametrize("kernel", [_fill, _star], ids=["named", "star-args"])
def test_calls_after_the_first_give_the_kernel_s_numbers(kernel):
    call = OneSignature(kernel)
    for seed in (1, 2, 3):
        out = np.zeros(5)
        assert call(np.random.default_rng(seed), (2.0, 1.0), out) == 5
        want = 2.0 * np.random.default_rng(seed).standard_normal(5) + 1.0
        assert out.tolist() == want.tolist()  # numba's generator draws numpy's numbers
    if _COMPILED:
        assert len(kernel.signatures) == 1


@pytest.mark.skipif(not _COMPILED, reason="numba's dispatch only")
def test_later_calls_are_not_typed_again():
    # through the dispatcher a 3-tuple would compile a second signature; the entry point of
    # the first one refuses it
    call = OneSignature(_fill)
    call(np.random.default_rng(0), (1.0, 0.0), np.zeros(2))
    with pytest.raises((TypeError, ValueError)):
        call(np.random.default_rng(0), (1.0, 0.0, 0.0), np.zeros(2))
    assert len(_fill.signatures) == 1


def test_no_generator_is_kept_alive():
    call = OneSignature(_star)
    call(np.random.default_rng(0), (1.0, 0.0), np.zeros(1))
    before = _live_generators()
    for seed in range(50):
        call(np.random.default_rng(seed), (1.0, 0.0), np.zeros(1))
    assert _live_generators() == before
