"""The Q-format toolkit: one rounding rule, saturation that is detected and counted."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rtloop.control.fixed.qformat import (INT32_MAX, INT32_MIN, INT64_MAX, INT64_MIN, QFormat,
                                   Saturations, add64, div_round, frac_bits_for, mul64, rshift,
                                   sat32)

int64s = st.integers(INT64_MIN // 2, INT64_MAX // 2)
shifts = st.integers(1, 62)


def _c_round_half_up(x: int, s: int) -> int:
    """C's ``(x + (1LL << (s - 1))) >> s`` with an arithmetic shift: floor((x + 2^(s-1)) / 2^s)."""
    return math.floor(Fraction(x + (1 << (s - 1)), 1 << s))


@given(int64s, shifts)
def test_rshift_is_round_half_up_as_the_c_expression(x, s):
    sat = Saturations()
    assert rshift(x, s, sat) == _c_round_half_up(x, s)
    assert sat.count == 0


def test_rshift_rounds_exact_halves_up_for_both_signs():
    sat = Saturations()
    assert [rshift(x, 1, sat) for x in (-3, -1, 1, 3)] == [-1, 0, 1, 2]  # -1.5 -> -1, -0.5 -> 0
    assert rshift(-5, 2, sat) == -1 and rshift(-6, 2, sat) == -1 and rshift(-7, 2, sat) == -2


@given(int64s, shifts)
def test_rshift_error_is_within_half_an_lsb(x, s):
    err = Fraction(rshift(x, s, Saturations())) - Fraction(x, 1 << s)
    assert Fraction(-1, 2) < err <= Fraction(1, 2)


def test_saturation_is_detected_and_counted():
    sat = Saturations()
    assert sat32(INT32_MAX + 1, sat) == INT32_MAX
    assert sat32(INT32_MIN - 5, sat) == INT32_MIN
    assert add64(INT64_MAX, 1, sat) == INT64_MAX
    assert mul64(INT64_MAX, 2, sat) == INT64_MAX
    assert mul64(INT64_MIN, 3, sat) == INT64_MIN
    assert rshift(INT64_MAX, 4, sat) == INT64_MAX >> 4  # the rounding add saturates too
    assert rshift(1 << 62, -2, sat) == INT64_MAX        # a left shift out of the word
    assert sat.count == 7
    assert mul64(INT32_MIN, INT32_MIN, sat) == 1 << 62 and sat.count == 7  # int32^2 fits


@given(st.integers(0, INT64_MAX // 2), st.integers(1, INT64_MAX // 2))
def test_div_round_is_nearest_with_halves_up(num, den):
    q = div_round(num, den, Saturations())
    assert q == math.floor(Fraction(num, den) + Fraction(1, 2))


def test_div_round_rejects_the_cases_where_c_truncation_differs_from_floor():
    with pytest.raises(ValueError, match="num >= 0 and den > 0"):
        div_round(-1, 3, Saturations())


@given(st.floats(-1000.0, 1000.0), st.integers(0, 20))
def test_from_float_to_float_round_trip_is_within_half_an_lsb(x, f):
    fmt = QFormat(32, f)
    assert abs(fmt.to_float(fmt.from_float(x)) - x) <= fmt.lsb / 2


def test_from_float_overflow_raises_or_saturates_with_a_counter():
    q = QFormat(32, 24)
    with pytest.raises(OverflowError, match="does not fit Q7.24"):
        q.from_float(200.0)
    sat = Saturations()
    assert q.from_float(200.0, sat) == INT32_MAX and sat.count == 1
    assert q.from_float(-math.inf, sat) == INT32_MIN and sat.count == 2
    with pytest.raises(ValueError, match="NaN"):
        q.from_float(math.nan)


@given(st.integers(INT32_MIN, INT32_MAX), st.integers(INT32_MIN, INT32_MAX))
def test_mul_into_a_format_is_the_rounded_exact_product(a, b):
    fa, fb, out = QFormat(32, 20), QFormat(32, 28), QFormat(32, 16)
    sat = Saturations()
    got = out.mul(a, fa, b, fb, sat)
    exact = Fraction(a * b, 1 << (20 + 28 - 16))
    if out.min_int <= exact <= out.max_int:
        assert abs(Fraction(got) - exact) <= Fraction(1, 2) and sat.count == 0
    else:
        assert got in (out.min_int, out.max_int) and sat.count >= 1


def test_names_and_ranges():
    assert QFormat(32, 24).name == "Q7.24 (int32)"
    assert QFormat(32, 34).name == "Q.34 (int32)"
    assert QFormat(32, 32, signed=False).name == "UQ0.32 (uint32)"
    assert QFormat(64, 16).max_int == INT64_MAX
    with pytest.raises(ValueError, match="word_bits"):
        QFormat(24, 0)


def test_frac_bits_for_takes_the_most_bits_that_fit():
    assert frac_bits_for(1.0) == 30
    assert frac_bits_for(59.92) == 25
    assert round(59.92 * 2**25) <= INT32_MAX < round(59.92 * 2**26)
    with pytest.raises(ValueError, match="does not fit"):
        frac_bits_for(3e9)
