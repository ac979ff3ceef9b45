"""The linear saturation sigma of Definition 1 (corrected lower branch)."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from fw_offboard.law import sigma

L, M = 0.9, 1.0
reals = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@given(reals)
def test_odd(s):
    assert sigma(-s, L, M) == -sigma(s, L, M)


@given(st.floats(min_value=-L, max_value=L))
def test_identity_inside(s):
    assert sigma(s, L, M) == s


@given(reals)
def test_bounded_by_M_and_sign(s):
    v = sigma(s, L, M)
    assert abs(v) < M
    if s != 0:  # s sigma(s) > 0, written without underflow
        assert (v > 0) == (s > 0) and v != 0


@settings(max_examples=300)
@given(reals, reals)
def test_non_decreasing(a, b):
    lo, hi = min(a, b), max(a, b)
    assert sigma(lo, L, M) <= sigma(hi, L, M)


def test_continuous_at_the_corners():
    eps = 1e-9
    for corner in (L, -L):
        left, right = sigma(corner - eps, L, M), sigma(corner + eps, L, M)
        assert abs(left - right) < 3 * eps
        assert abs(sigma(corner, L, M) - corner) < 1e-15


def test_slope_one_at_the_corners():
    # atan(n x)/n has slope 1 at 0, so sigma is C1 at +-L
    h = 1e-6
    assert math.isclose((sigma(L + h, L, M) - sigma(L, L, M)) / h, 1.0, rel_tol=1e-4)


def test_tends_to_M():
    assert math.isclose(sigma(1e9, L, M), M, abs_tol=1e-6)
    assert math.isclose(sigma(-1e9, L, M), -M, abs_tol=1e-6)


def test_printed_branch_is_a_counter_example():
    """The paper's s < -L branch ends in +L: it jumps at -L and is not odd."""

    def printed(s):
        n = math.pi / (2 * (M - L))
        if s > L:
            return math.atan(n * (s - L)) / n + L
        if s < -L:
            return math.atan(n * (s + L)) / n + L
        return s

    assert abs(printed(-L - 1e-9) - printed(-L)) > 1.0  # a jump of 2L
    assert printed(-2.0) != -printed(2.0)
