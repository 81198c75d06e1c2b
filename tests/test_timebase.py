"""The shared time base: the wait to an absolute deadline and the timing percentiles."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtloop.firmware_sim.node import Percentiles
from rtloop.hal.timing import _us
from rtloop.timebase import Distribution, percentiles, wait_until


class FakeTime:
    """A clock that advances 1 us per reading and a sleep that wakes ``early_s`` too soon."""

    def __init__(self, start_s: float, early_s: float) -> None:
        self.t = start_s
        self.early_s = early_s
        self.sleeps: list[float] = []

    def clock(self) -> float:
        self.t += 1e-6
        return self.t

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.t += max(0.0, seconds - self.early_s)


@pytest.mark.parametrize("spin_s", [0.0, 200e-6])
def test_the_real_wait_never_returns_before_the_deadline(spin_s: float) -> None:
    for ahead_s in (0.0, 50e-6, 300e-6, 2e-3):
        deadline = time.monotonic() + ahead_s
        woke = wait_until(deadline, spin_s)
        assert woke >= deadline
        assert time.monotonic() >= deadline


@settings(max_examples=200, deadline=None)
@given(start_s=st.floats(0.0, 1e6), ahead_s=st.floats(-1.0, 0.05),
       spin_s=st.floats(0.0, 0.01), early_s=st.floats(0.0, 0.05))
def test_an_early_wake_up_is_absorbed_by_the_spin(start_s: float, ahead_s: float, spin_s: float,
                                                  early_s: float) -> None:
    fake = FakeTime(start_s, early_s)
    deadline = start_s + ahead_s
    woke = wait_until(deadline, spin_s, fake.clock, fake.sleep)
    assert woke >= deadline
    assert woke == fake.t  # the time returned is the reading that ended the wait


def test_it_sleeps_to_the_spin_tail_and_not_for_a_past_deadline() -> None:
    fake = FakeTime(10.0, 0.0)
    wait_until(10.0 + 5e-3, 1e-3, fake.clock, fake.sleep)
    assert fake.sleeps == [pytest.approx(4e-3 - 1e-6, abs=1e-9)]
    fake = FakeTime(10.0, 0.0)
    assert wait_until(9.0, 1e-3, fake.clock, fake.sleep) == pytest.approx(10.0 + 2e-6)
    assert fake.sleeps == []


@pytest.mark.parametrize("spin_s", [-1e-6, math.nan])
def test_a_bad_spin_is_refused_by_name(spin_s: float) -> None:
    with pytest.raises(ValueError, match=r"spin_s = .*>= 0 s"):
        wait_until(time.monotonic(), spin_s)


def test_percentiles_of_known_data() -> None:
    d = percentiles(np.arange(1.0, 101.0))  # 1..100: linear interpolation between ranks
    assert d is not None
    assert d.n == 100
    assert d.p50 == pytest.approx(50.5)
    assert d.p99 == pytest.approx(99.01)
    assert d.p999 == pytest.approx(99.901)
    assert d.mean == pytest.approx(50.5) and d.max == 100.0
    assert percentiles([7.0]) == Distribution(1, 7.0, 7.0, 7.0, 7.0, 7.0)
    assert percentiles(np.zeros((2, 3))) == Distribution(6, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert percentiles([]) is None


def test_a_non_finite_sample_is_refused() -> None:
    with pytest.raises(ValueError, match="samples: nan is not a finite time"):
        percentiles([1.0, math.nan])


def test_host_and_firmware_report_the_same_figures() -> None:
    samples_s = np.arange(1.0, 101.0) * 1e-6
    host = _us(samples_s)
    node = Percentiles.of(samples_s)
    assert node is not None
    assert host["p50"] == pytest.approx(node.p50_us) == pytest.approx(50.5)
    assert host["p99"] == pytest.approx(node.p99_us) == pytest.approx(99.01)
    assert host["p99.9"] == pytest.approx(node.p999_us) == pytest.approx(99.901)
    assert host["max"] == pytest.approx(node.max_us) == pytest.approx(100.0)
    assert host["mean"] == pytest.approx(50.5) and node.n == 100
    assert _us(np.zeros(0)) == dict.fromkeys(("p50", "p99", "p99.9", "mean", "max"))
    assert Percentiles.of(np.zeros(0)) is None
