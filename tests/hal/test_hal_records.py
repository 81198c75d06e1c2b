"""Records crossing the HAL: frozen, validated, errors naming the field."""

from __future__ import annotations

import dataclasses
import math

import pytest

from rtloop.hal.errors import HalConfigError
from rtloop.agv.heads import HeadSample
from rtloop.hal.records import (
    AgvCommand,
    AgvMeasurement,
    AgvShape,
    Command,
    Measurement,
    PlantShape,
)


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
])
def test_measurement_validation_names_the_field(kwargs: dict, match: str) -> None:
    with pytest.raises(HalConfigError, match=match):
        Measurement(**kwargs)


HEADS = tuple(HeadSample(1, i % 2, 0, 1, 250 + i) for i in range(4))
ZERO_HEAD = HeadSample(0, 0, 0, 0, 0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(heads=(ZERO_HEAD,) * 3), "heads has 3 entries: expected 4"),
    (dict(heads=(ZERO_HEAD,) * 3 + ((0, 0, 1, 0, 0),)), r"heads\[3\] = .*expected a HeadSample"),
    (dict(heads=(ZERO_HEAD,) * 3 + (HeadSample(1, 2, 0, 0, 0),)),
     r"heads\[3\]\.code = 2: expected 0 or 1"),
    (dict(heads=(ZERO_HEAD,) * 3 + (HeadSample(1, True, 0, 0, 0),)),
     r"heads\[3\]\.code = True: expected 0 or 1"),
    (dict(heads=(HeadSample(1, 0, 0, 0, 256),) + (ZERO_HEAD,) * 3),
     r"heads\[0\]\.sync_edges = 256: expected an edge count modulo 256"),
    (dict(wheel_angle_rad=(0.0,)), r"wheel_angle_rad has 1 entries: expected 2"),
    (dict(wheel_speed_rad_s=(0.0, math.nan)), r"wheel_speed_rad_s\[1\]"),
    (dict(stamp_s=math.inf), "stamp_s"),
])
def test_agv_measurement_validation_names_the_field(kwargs: dict, match: str) -> None:
    fields = dict(stamp_s=1.0, wheel_angle_rad=(0.0, 0.0), wheel_speed_rad_s=(0.0, 0.0),
                  heads=HEADS) | kwargs
    with pytest.raises(HalConfigError, match=match):
        AgvMeasurement(**fields)


def test_agv_measurement_carries_the_one_head_sample_type() -> None:
    m = AgvMeasurement(1.0, (0.5, -0.5), (2.0, 1.0), HEADS, 0.75, True, 3)
    assert m.heads is HEADS and m.heads[2].sync_edges == 252
    stale = m.stale_copy()
    assert stale.fresh is False and (stale.heads, stale.range_m, stale.sequence) == (HEADS, 0.75, 3)
    assert stale.wheel_angle_rad == (0.5, -0.5) and stale.wheel_speed_rad_s == (2.0, 1.0)


def test_range_reading_is_carried_and_validated() -> None:
    def agv(range_m: object) -> AgvMeasurement:
        return AgvMeasurement(1.0, (0.0, 0.0), (0.0, 0.0), HEADS, range_m)  # type: ignore[arg-type]

    assert agv(None).range_m is None and agv(math.inf).range_m == math.inf
    for bad in (-0.1, math.nan, "1", True):
        with pytest.raises(HalConfigError, match=r"range_m = .*: expected a distance >= 0 m"):
            agv(bad)


def test_command_validation_and_shapes() -> None:
    with pytest.raises(ValueError, match=r"torque_nm\[1\]"):
        Command((0.0, math.nan))
    with pytest.raises(HalConfigError, match=r"wheel_speed_rad_s\[0\]"):
        AgvCommand((math.inf, 0.0))
    with pytest.raises(HalConfigError, match=r"wheel_speed_rad_s has 1 entries: expected 2"):
        AgvCommand((1.0,))  # type: ignore[arg-type]
    agv = AgvShape()
    assert agv.zero_command() == AgvCommand((0.0, 0.0)) and agv.zero_command().is_zero
    agv.check_command(AgvCommand((1.0, -1.0)))
    with pytest.raises(HalConfigError, match="takes an AgvCommand"):
        agv.check_command(Command((1.0, -1.0)))
    arm = PlantShape(n_joints=3)
    assert arm.zero_command() == Command((0.0, 0.0, 0.0)) and arm.zero_command().is_zero
    with pytest.raises(HalConfigError, match="has 3 joints"):
        arm.check_command(Command((1.0,)))
    with pytest.raises(HalConfigError, match="takes a Command"):
        arm.check_command(AgvCommand((0.0, 0.0)))
    assert not Command((0.0, 1.0)).is_zero and not AgvCommand((0.0, 1.0)).is_zero
