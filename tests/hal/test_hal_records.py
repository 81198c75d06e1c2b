"""Records crossing the HAL: frozen, validated, errors naming the field."""

from __future__ import annotations

import dataclasses
import math

import pytest

from rtloop.hal.errors import HalConfigError
from rtloop.hal.records import Command, HeadSample, Measurement, PlantShape


def test_records_are_frozen() -> None:
    m = Measurement(0.0, (0.0,), (0.0,))
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.stamp_s = 1.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        Command((1.0,)).torque_nm = (2.0,)  # type: ignore[misc]


@pytest.mark.parametrize("kwargs, match", [
    (dict(stamp_s=math.nan, position_rad=(0.0,), velocity_rad_s=(0.0,)), "stamp_s"),
    (dict(stamp_s=0.0, position_rad=(0.0, 1.0), velocity_rad_s=(0.0,)), "velocity_rad_s"),
    (dict(stamp_s=0.0, position_rad=(math.inf,), velocity_rad_s=(0.0,)), r"position_rad\[0\]"),
    (dict(stamp_s=0.0, position_rad=(), velocity_rad_s=(), heads=(HeadSample(0, 0, 0, 0, 0),) * 3),
     "four|4"),
    (dict(stamp_s=0.0, position_rad=(), velocity_rad_s=(), heads=(HeadSample(0, 0, 0, 0, 0),) * 3
          + ((0, 0, 1, 0, 0),)), r"heads\[3\]"),
])
def test_measurement_validation_names_the_field(kwargs: dict, match: str) -> None:
    with pytest.raises(HalConfigError, match=match):
        Measurement(**kwargs)


def test_agv_measurement_has_room_for_four_heads() -> None:
    heads = tuple(HeadSample(1, i % 2, 0, 1, 250 + i) for i in range(4))
    m = Measurement(1.0, (), (), heads=heads)
    assert m.heads[2].sync_edges == 252 and m.stale_copy().fresh is False
    assert m.stale_copy().heads == m.heads
    with pytest.raises(ValueError, match=r"HeadSample.code = 2: expected 0 or 1"):
        HeadSample(1, 2, 0, 0, 0)
    with pytest.raises(ValueError, match=r"sync_edges = 256"):
        HeadSample(1, 0, 0, 0, 256)


def test_range_reading_is_carried_and_validated() -> None:
    m = Measurement(1.0, (), (), range_m=0.75)
    assert m.stale_copy().range_m == 0.75 and Measurement(1.0, (), ()).range_m is None
    assert Measurement(1.0, (), (), range_m=math.inf).range_m == math.inf
    for bad in (-0.1, math.nan, "1", True):
        with pytest.raises(HalConfigError, match=r"range_m = .*: expected a distance >= 0 m"):
            Measurement(1.0, (), (), range_m=bad)  # type: ignore[arg-type]


def test_command_validation_and_shapes() -> None:
    with pytest.raises(ValueError, match=r"torque_nm\[1\]"):
        Command((0.0, math.nan))
    with pytest.raises(HalConfigError, match=r"wheel_velocity_rad_s\[0\]"):
        Command((), (math.inf, 0.0))
    agv = PlantShape(n_joints=0, n_heads=4, n_wheels=2)
    assert agv.zero_command() == Command((), (0.0, 0.0)) and agv.zero_command().is_zero
    agv.check_command(Command((), (1.0, -1.0)))
    with pytest.raises(HalConfigError, match="2 wheels"):
        agv.check_command(Command((), (1.0,)))
    assert not Command((0.0, 1.0)).is_zero
