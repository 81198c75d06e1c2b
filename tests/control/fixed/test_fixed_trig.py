"""Integer cosine: the table error is within its documented bound; counts map to phases."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtloop.control.fixed.qformat import Saturations
from rtloop.control.fixed.trig import CosTable, PhaseConverter
from tests.control.fixed.fixed_strategies import phases

TABLE = CosTable(12, 30)


@settings(max_examples=2000)
@given(phases)
def test_cos_error_is_within_the_documented_bound(phase):
    got = TABLE.cos(phase, Saturations()) / 2**30
    assert abs(got - math.cos(2 * math.pi * phase / 2**32)) <= TABLE.error_bound()


@pytest.mark.parametrize("bits", [6, 8, 10, 12])
def test_the_bound_is_tight_to_a_factor_of_two_at_the_worst_cell(bits):
    # The interpolation error h^2/8 peaks mid-cell where |cos''| = 1 (theta = 0): the
    # measured error there must reach at least half the bound, or the bound is vacuous.
    table = CosTable(bits, 30)
    mid = 1 << (32 - bits - 1)
    err = abs(table.cos(mid, Saturations()) / 2**30 - math.cos(2 * math.pi * mid / 2**32))
    assert table.error_bound() / 2 <= err <= table.error_bound()


def test_documented_figures():
    assert len(TABLE.values) == 4097 and TABLE.values[0] == TABLE.values[-1] == 1 << 30
    assert TABLE.error_bound() == pytest.approx(2.95e-7, rel=1e-2)


@given(phases)
def test_sin_is_cos_shifted(phase):
    got = TABLE.sin(phase, Saturations()) / 2**30
    assert abs(got - math.sin(2 * math.pi * phase / 2**32)) <= TABLE.error_bound()


@given(st.integers(-(1 << 31), (1 << 31) - 1))
def test_power_of_two_counts_map_exactly_to_phase(q):
    conv = PhaseConverter(1 << 20)
    assert conv.exact and conv.error_bound_rad == 0.0
    assert conv.phase(q, Saturations()) == (q % (1 << 20)) << 12


@pytest.mark.parametrize("cpr", [10000, 4000, 1 << 20, 3 * (1 << 18), 999_983])
def test_phase_error_is_within_its_bound_for_any_counts_per_rev(cpr):
    conv = PhaseConverter(cpr)
    for q in list(range(-3, 4)) + [cpr // 3, cpr - 1, cpr, 5 * cpr + 7, -(1 << 31)]:
        phase = conv.phase(q, Saturations())
        exact = (q % cpr) / cpr * 2**32
        diff = (phase - exact + 2**31) % 2**32 - 2**31  # wrap-around distance
        assert abs(diff) * 2 * math.pi / 2**32 <= conv.error_bound_rad + 1e-15


def test_bad_table_arguments_are_rejected():
    with pytest.raises(ValueError, match="table_bits = 2"):
        CosTable(2, 30)
    with pytest.raises(ValueError, match="cos = 1 must fit an int32"):
        CosTable(12, 31)
    with pytest.raises(ValueError, match="counts_per_rev = 1"):
        PhaseConverter(1)
