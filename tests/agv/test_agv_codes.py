"""GF(2) arithmetic, the primitive table, m-sequences and polynomial ranking."""

from __future__ import annotations

import numpy as np
import pytest
from agv_strategies import lfsrs
from hypothesis import given, settings
from hypothesis import strategies as st

from rtloop.agv.design import (
    candidate_polynomials,
    min_distance,
    rank_polynomials,
    smallest_degree,
)
from rtloop.agv.gf2 import (
    NotPrimitiveError,
    degree,
    is_primitive,
    mulmod,
    prime_factors,
    reciprocal,
)
from rtloop.agv.lfsr import (
    PRIMITIVE_TAPS,
    Lfsr,
    parse_taps,
    poly_from_taps,
    taps_from_poly,
    windows,
)


def stepped_period(lfsr: Lfsr) -> int:
    w, count = lfsr.step_forward(lfsr.seed), 1
    while w != lfsr.seed:
        w, count = lfsr.step_forward(w), count + 1
    return count


def test_table_covers_2_to_32_and_every_entry_is_primitive() -> None:
    assert sorted(PRIMITIVE_TAPS) == list(range(2, 33))
    for n, taps in PRIMITIVE_TAPS.items():
        f = poly_from_taps(taps)
        assert degree(f) == n and is_primitive(f) and is_primitive(reciprocal(f))


@pytest.mark.parametrize("n", range(2, 21))
def test_period_is_exactly_2n_minus_1_by_stepping(n: int) -> None:
    lfsr = Lfsr.from_table(n)
    period = lfsr.period
    w = windows(lfsr.sequence(period + n), n)  # the vectorised generator
    assert w[period] == w[0] and len(np.unique(w[:period])) == period
    if n <= 14:
        assert stepped_period(lfsr) == period  # and the scalar register


@settings(max_examples=150, deadline=None)
@given(st.integers(2, 11).flatmap(lambda n: st.integers(0, (1 << (n - 1)) - 1).map(
    lambda m, n=n: (1 << n) | m << 1 | 1)))
def test_primitive_exactly_when_stepped_period_is_maximal(f: int) -> None:
    n = degree(f)
    w, count, seed = 1, 0, 1
    while True:  # step the Fibonacci register until the seed comes back (or gives up)
        new = (w & f & ((1 << n) - 1)).bit_count() & 1
        w, count = w >> 1 | new << (n - 1), count + 1
        if w == seed or count > 1 << n:
            break
    assert is_primitive(f) == (w == seed and count == (1 << n) - 1)


def test_non_primitive_polynomial_is_rejected_with_a_clear_error() -> None:
    with pytest.raises(NotPrimitiveError, match=r"taps \(4, 2\)\) is not primitive.*\(4, 3\)"):
        Lfsr.from_taps((4, 2))  # x^4 + x^2 + 1 = (x^2 + x + 1)^2
    with pytest.raises(NotPrimitiveError):
        Lfsr.from_taps((6, 3))  # x^6 + x^3 + 1: irreducible but order 9, not 63
    assert isinstance(NotPrimitiveError("x"), ValueError)


@pytest.mark.parametrize("text", ["20;17", "a,b", "5", "3,3", "0,5", "40,3"])
def test_bad_tap_text_is_rejected(text: str) -> None:
    with pytest.raises(ValueError, match="taps"):
        parse_taps(text)


def test_tap_convention_matches_the_notes() -> None:
    assert poly_from_taps((10, 7)) == (1 << 10) | (1 << 3) | 1  # x^10 + x^3 + 1
    assert taps_from_poly(poly_from_taps((16, 15, 13, 4))) == (16, 15, 13, 4)
    assert prime_factors((1 << 32) - 1) == (3, 5, 17, 257, 65537)
    assert mulmod(0b10, 0b10, 0b111) == 0b11  # x * x = x + 1 mod x^2 + x + 1


@settings(max_examples=60, deadline=None)
@given(lfsrs(max_n=16), st.integers(0, 5000))
def test_steps_follow_the_sequence_and_reverse_each_other(lfsr: Lfsr, p: int) -> None:
    n = lfsr.n
    p %= lfsr.period
    s = lfsr.sequence(p + n + 2)
    w = windows(s, n)
    assert lfsr.step_forward(int(w[p])) == w[p + 1]
    assert lfsr.step_backward(int(w[p + 1])) == w[p]
    assert lfsr.step_backward(lfsr.step_forward(int(w[p]))) == w[p]
    assert w[0] == lfsr.seed


@settings(max_examples=40, deadline=None)
@given(lfsrs(max_n=12), st.integers(0, 10))
def test_min_distance_equals_brute_force_pairwise_distance(lfsr: Lfsr, extra: int) -> None:
    wb = lfsr.n + extra
    s = lfsr.sequence(lfsr.period + wb)
    words = [int(x) for x in windows(s, wb)[:lfsr.period]]
    sample = words[:: max(1, len(words) // 40)]
    brute = min((a ^ b).bit_count() for a in sample for b in words if a != b)
    assert min_distance(lfsr, wb) <= brute
    assert min_distance(lfsr, wb) == min(x.bit_count() for x in words)


def test_ranking_prefers_distance_and_finds_the_dense_n10_polynomial() -> None:
    ranked = rank_polynomials(10, 4, count=120)
    assert [r.distance for r in ranked] == sorted((r.distance for r in ranked), reverse=True)
    assert ranked[0].distance == 3  # as the notes' enumeration found at 14 bits
    sparse = Lfsr.from_taps((10, 7))
    assert min_distance(sparse, 16) == 1 and min_distance(sparse, 20) == 3
    assert all(is_primitive(f) for f in candidate_polynomials(14, 8))


def test_smallest_degree_fits_and_refuses_beyond_the_table() -> None:
    assert smallest_degree(16_000) == 14  # Petriu's 160 m at 1 cm
    assert smallest_degree(15) == 4 and smallest_degree(16) == 5
    with pytest.raises(ValueError, match="larger q_m"):
        smallest_degree(1 << 25)
