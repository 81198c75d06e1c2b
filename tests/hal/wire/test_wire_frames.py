"""Typed frame API: SI round trips, strict encoding errors, saturating and counter helpers."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rtloop.hal.wire import (
    TORQUE_MAX_NM,
    TORQUE_MIN_NM,
    ControlRequest,
    ControlTarget,
    FaultCode,
    HeadReading,
    NodeState,
    decode_control,
    decode_fault,
    decode_heartbeat,
    decode_joint_state,
    decode_range_sensor,
    decode_reading_heads,
    decode_wheel_command,
    decode_wheel_odometry,
    edge_delta,
    encode_control,
    encode_fault,
    encode_heartbeat,
    encode_joint_state,
    encode_range_sensor,
    encode_reading_heads,
    encode_torque_command,
    encode_wheel_command,
    encode_wheel_odometry,
    joint_of_frame_id,
    saturate_torques_nm,
    tick_delta,
    wrap_ticks,
)
from rtloop.hal.wire.codec import CODECS

counters = st.integers(0, 15)
head_readings = st.builds(HeadReading, st.booleans(), st.booleans(), st.booleans(),
                          st.booleans(), st.integers(0, 255))


@given(heads=st.lists(head_readings, min_size=4, max_size=4), counter=counters)
def test_reading_heads_round_trip(heads: list[HeadReading], counter: int) -> None:
    got = decode_reading_heads(encode_reading_heads(heads, counter))
    assert got.heads == tuple(heads) and got.counter == counter


@given(left=st.integers(0, 65535), right=st.integers(0, 65535), counter=counters)
def test_wheel_odometry_round_trip(left: int, right: int, counter: int) -> None:
    got = decode_wheel_odometry(encode_wheel_odometry(left, right, counter))
    assert (got.left_ticks, got.right_ticks, got.counter) == (left, right, counter)


@given(raw=st.one_of(st.none(), st.integers(0, 65535)), counter=counters)
def test_range_sensor_round_trip_on_the_grid(raw: int | None, counter: int) -> None:
    distance = None if raw is None else raw * 0.001
    got = decode_range_sensor(encode_range_sensor(distance, counter))
    assert got.counter == counter
    if raw is None:
        assert got.distance_m is None
    else:
        assert got.distance_m == pytest.approx(raw * 0.001, abs=1e-9)
        assert round(got.distance_m / 0.001) == raw


def test_range_sensor_no_reading_is_valid_zero() -> None:
    assert CODECS["RANGE_SENSOR"].unpack(encode_range_sensor(None, 3))[1:] == [3, 0, 0]
    assert CODECS["RANGE_SENSOR"].unpack(encode_range_sensor(0.0, 3))[1:] == [3, 1, 0]


@given(left=st.integers(-32768, 32767), right=st.integers(-32768, 32767), counter=counters)
def test_wheel_command_round_trip_on_the_grid(left: int, right: int, counter: int) -> None:
    got = decode_wheel_command(encode_wheel_command(left * 0.001, right * 0.001, counter, 7))
    assert round(got.left_speed_m_s / 0.001) == left
    assert round(got.right_speed_m_s / 0.001) == right


@given(node=st.sampled_from(["HOST", "ARM_DRIVE", "AGV_DRIVE"]),
       state=st.sampled_from(NodeState), counter=counters)
def test_heartbeat_round_trip(node: str, state: NodeState, counter: int) -> None:
    got = decode_heartbeat(encode_heartbeat(node, state, counter), node)
    assert (got.node, got.state, got.counter) == (node, state, counter)
    assert isinstance(got.state, NodeState)


@given(request=st.sampled_from(ControlRequest), target=st.sampled_from(ControlTarget),
       counter=counters)
def test_control_round_trip(request: ControlRequest, target: ControlTarget,
                            counter: int) -> None:
    got = decode_control(encode_control(request, target, counter))
    assert (got.request, got.target, got.counter) == (request, target, counter)


@given(node=st.sampled_from(["ARM_DRIVE", "AGV_DRIVE"]), code=st.sampled_from(FaultCode),
       active=st.booleans(), channel=st.integers(0, 7), counter=counters)
def test_fault_round_trip(node: str, code: FaultCode, active: bool, channel: int,
                          counter: int) -> None:
    got = decode_fault(encode_fault(node, code, active, channel, counter), node)
    assert (got.node, got.code, got.active, got.channel, got.counter) == \
        (node, code, active, channel, counter)


@pytest.mark.parametrize(("call", "match"), [
    (lambda: encode_torque_command((0.0, 3276.8, 0.0), 0, 1),
     r"TORQUE_CMD\.Torque2 = 3276\.8 N\.m is outside \[-3276\.8, 3276\.7\] N\.m"),
    (lambda: encode_torque_command((math.nan, 0.0, 0.0), 0, 1),
     r"TORQUE_CMD\.Torque1 = nan: must be a finite number"),
    (lambda: encode_torque_command((0.0, 0.0), 0, 1), "has 2 values, expected 3"),
    (lambda: encode_torque_command((0.0, 0.0, 0.0), 16, 1),
     r"TORQUE_CMD\.Counter = 16: must be an int in 0\.\.15"),
    (lambda: encode_torque_command((0.0, 0.0, 0.0), 1.0, 1), r"Counter = 1\.0"),
    (lambda: encode_joint_state(3, 60.0, 0.0, 0),
     r"JOINT3_STATE\.Position = 60\.0 rad is outside \[-50\.2655, 50\.2655\] rad"),
    (lambda: encode_joint_state(1, 0.0, 40.0, 0),
     r"JOINT1_STATE\.Velocity = 40\.0 rad/s is outside \[-32\.768, 32\.767\] rad/s"),
    (lambda: encode_joint_state(4, 0.0, 0.0, 0), "joint = 4: must be 1, 2 or 3"),
    (lambda: encode_joint_state(1, 0.0, 0.0, 0, counts_per_rev=0), "counts_per_rev = 0"),
    (lambda: encode_wheel_command(0.0, -33.0, 0, 1),
     r"WHEEL_CMD\.RightSpeed = -33\.0 m/s is outside"),
    (lambda: encode_wheel_odometry(65536, 0, 0),
     r"WHEEL_ODOMETRY\.LeftTicks = 65536 ticks is outside \[0, 65535\]"),
    (lambda: encode_wheel_odometry(1.5, 0, 0), r"LeftTicks = 1\.5: must be an int"),
    (lambda: encode_range_sensor(70.0, 0),
     r"RANGE_SENSOR\.Distance = 70\.0 m is outside \[0, 65\.535\] m"),
    (lambda: encode_range_sensor(-0.01, 0), r"RANGE_SENSOR\.Distance = -0\.01 m is outside"),
    (lambda: encode_range_sensor(math.nan, 0), r"RANGE_SENSOR\.Distance = nan"),
    (lambda: encode_reading_heads([HeadReading(False, False, False, False, 256)] * 4, 0),
     r"READING_HEADS\.Head1SyncEdges = 256 edges is outside \[0, 255\]"),
    (lambda: encode_heartbeat("PLC", NodeState.IDLE, 0), r"node = 'PLC'"),
    (lambda: encode_heartbeat("HOST", 9, 0),  # type: ignore[arg-type]
     r"HOST_HEARTBEAT\.State = 9: not a NodeState; valid: INIT=0"),
    (lambda: encode_fault("ARM_DRIVE", FaultCode.ESTOP, True, 8, 0),
     r"ARM_FAULT\.Channel = 8: must be an int in 0\.\.7"),
    (lambda: decode_joint_state(b"\x00" * 7, 1), "JOINT1_STATE: payload is 7 bytes, expected 8"),
])
def test_bad_input_gives_one_clear_error(call, match: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=match):
        call()


def test_torque_bounds_are_accepted_exactly() -> None:
    data = encode_torque_command((TORQUE_MIN_NM, TORQUE_MAX_NM, 0.0), 0, 1)
    assert CODECS["TORQUE_CMD"].unpack(data)[3:] == [-32768, 32767, 0]


def test_saturating_helper_clamps_into_the_wire_range() -> None:
    assert saturate_torques_nm((5000.0, -5000.0, 12.5)) == (3276.7, -3276.8, 12.5)
    encode_torque_command(saturate_torques_nm((1e9, -1e9, 0.0)), 0, 1)


def test_undefined_enum_on_the_wire_is_named_on_decode() -> None:
    bad = CODECS["HOST_HEARTBEAT"].pack([0, 0, 200, 0])
    with pytest.raises(ValueError, match=r"HOST_HEARTBEAT\.State = 200: not a NodeState"):
        decode_heartbeat(bad, "HOST")


def test_counter_helpers_wrap() -> None:
    assert wrap_ticks(70000) == 4464 and wrap_ticks(-1) == 65535
    assert tick_delta(65530, 4) == 10 and tick_delta(4, 65530) == -10
    assert edge_delta(250, 3) == 9 and edge_delta(3, 3) == 0


def test_joint_of_frame_id() -> None:
    assert [joint_of_frame_id(i) for i in (0x111, 0x112, 0x113)] == [1, 2, 3]
    with pytest.raises(ValueError, match="0x110 is not a joint state frame"):
        joint_of_frame_id(0x110)


def test_other_encoder_resolution_changes_only_the_scale() -> None:
    data = encode_joint_state(1, math.pi, 0.0, 0, counts_per_rev=4096)
    assert CODECS["JOINT1_STATE"].unpack(data)[5] == 2048
    assert decode_joint_state(data, 1, counts_per_rev=4096).position_rad == math.pi
