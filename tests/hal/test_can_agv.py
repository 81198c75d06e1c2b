"""Host side of the AGV on CAN without a bus: URL settings, tick unwrapping, frame -> record."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rtloop.agv.heads import HeadSample
from rtloop.hal.can_agv_receive import (
    SPEED_MAX_M_S,
    AgvOdometry,
    agv_measurement,
    decode_state,
    wheel_command_m_s,
)
from rtloop.hal.records import AgvCommand, AgvMeasurement
from rtloop.hal.wire import (
    encode_range_sensor,
    encode_reading_heads,
    encode_wheel_odometry,
    wrap_ticks,
)

TICK = math.tau / 4096


@given(start=st.integers(-200_000, 200_000),
       steps=st.lists(st.integers(-32767, 32767), min_size=1, max_size=40))
def test_odometry_unwraps_the_16_bit_counters(start: int, steps: list[int]) -> None:
    odo = AgvOdometry(4096)
    true = start
    odo.update(wrap_ticks(true), wrap_ticks(-true), 0.0)
    first_left, first_right = wrap_ticks(start), wrap_ticks(-start)
    for k, d in enumerate(steps, 1):
        true += d
        (left, right), (wl, wr) = odo.update(wrap_ticks(true), wrap_ticks(-true), k * 0.01)
        assert round(left / TICK) - first_left == true - start
        assert round(right / TICK) - first_right == start - true
        assert wl == pytest.approx(d * TICK / 0.01) and wr == pytest.approx(-d * TICK / 0.01)


def test_first_odometry_reading_has_zero_speed_and_a_repeated_stamp_keeps_it() -> None:
    odo = AgvOdometry(4096)
    assert odo.update(100, 200, 1.0) == ((100 * TICK, 200 * TICK), (0.0, 0.0))
    odo.update(110, 200, 1.01)
    _, speeds = odo.update(120, 200, 1.01)   # no time passed: last speed kept, not inf
    assert speeds[0] == pytest.approx(10 * TICK / 0.01)


def test_frames_become_one_measurement() -> None:
    heads = [HeadSample(1, 0, 1, 1, 255), HeadSample(1, 1, 0, 0, 0),
             HeadSample(0, 1, 0, 1, 7), HeadSample(0, 0, 1, 0, 9)]
    samples = [decode_state(0, encode_reading_heads(heads, 1)),
               decode_state(1, encode_wheel_odometry(4096, 65535, 1)),
               decode_state(2, encode_range_sensor(1.25, 1))]
    m = agv_measurement(samples, AgvOdometry(4096), 2.5, 7)
    assert isinstance(m, AgvMeasurement) and m.heads == tuple(heads)   # one type, ints
    assert all(type(v) is int for h in m.heads for v in h)
    assert m.wheel_angle_rad == pytest.approx((math.tau, 65535 * TICK))
    assert (m.range_m, m.stamp_s, m.sequence, m.fresh) == (1.25, 2.5, 7, True)
    samples[2] = decode_state(2, encode_range_sensor(None, 2))
    assert agv_measurement(samples, AgvOdometry(4096), 2.5, 8).range_m is None


def test_wheel_command_is_surface_speed_saturated_to_the_wire() -> None:
    speeds, clipped = wheel_command_m_s(AgvCommand((6.0, -4.0)), 0.05)
    assert speeds == pytest.approx((0.3, -0.2)) and not clipped
    speeds, clipped = wheel_command_m_s(AgvCommand((1e4, 0.0)), 0.05)
    assert speeds == (SPEED_MAX_M_S, 0.0) and clipped
