"""Arm drive state machine, latching watchdog, E2E rules, torque clamp, e-stop (no bus)."""

from __future__ import annotations

import math

import pytest
from fw_helpers import Host, reseal
from hypothesis import given, settings
from hypothesis import strategies as st

from rtloop.firmware_sim.drive import ArmDrive, DriveSettings
from rtloop.hal.wire import (
    ARM_FAULT_ID,
    ARM_HEARTBEAT_ID,
    HOST_HEARTBEAT_ID,
    ControlRequest,
    ControlTarget,
    FaultCode,
    NodeState,
    decode_fault,
    decode_heartbeat,
    encode_heartbeat,
)

WD = 0.005
R = ControlRequest


def active_drive(**kw: object) -> tuple[ArmDrive, Host]:
    """A drive taken INIT -> IDLE -> ARMED -> ACTIVE at t = 0, with its host."""
    kw.setdefault("watchdog_s", WD)
    drive = ArmDrive(DriveSettings(**kw), start_s=0.0)  # type: ignore[arg-type]
    host = Host()
    drive.tick(0.0)
    for req in (R.ARM, R.ENABLE):
        drive.on_frame(*host.control(req), 0.0)
    assert drive.state is NodeState.ACTIVE
    return drive, host


def faults(frames: list[tuple[int, bytes]]) -> list[tuple[FaultCode, bool]]:
    return [(f.code, f.active) for f in (decode_fault(d, "ARM_DRIVE")
                                        for i, d in frames if i == ARM_FAULT_ID)]


def test_boot_then_heartbeats_at_dbc_rate_and_offset() -> None:
    drive = ArmDrive(DriveSettings(boot_s=0.02), start_s=10.0)
    assert drive.tick(10.0) == [] and drive.state is NodeState.INIT
    drive.tick(10.0201)
    assert drive.state is NodeState.IDLE
    beats = []
    for k in range(0, 400):
        t = 10.0 + k * 0.001
        beats += [(t, decode_heartbeat(d, "ARM_DRIVE")) for i, d in drive.tick(t)
                  if i == ARM_HEARTBEAT_ID]
    assert [round(t - 10.0, 3) for t, _ in beats] == [0.05, 0.15, 0.25, 0.35]
    assert [hb.counter for _, hb in beats] == [0, 1, 2, 3]
    assert all(hb.state is NodeState.IDLE for _, hb in beats)


def test_sequence_and_torque_applied_only_when_active() -> None:
    drive = ArmDrive(DriveSettings(), start_s=0.0)
    host = Host()
    drive.tick(0.0)
    assert drive.on_frame(*host.torque((5.0, 6.0, 7.0)), 0.0) is True   # fresh, not applied
    assert drive.torque_nm(0.0) == (0.0, 0.0, 0.0)
    assert not drive.request(R.ENABLE, 0.0) and drive.state is NodeState.IDLE
    assert drive.events[-1].what == "ENABLE rejected in IDLE"
    drive.on_frame(*host.control(R.ARM), 0.0)
    assert drive.state is NodeState.ARMED
    drive.on_frame(*host.torque((5.0, 6.0, 7.0)), 0.0)
    assert drive.torque_nm(0.0) == (0.0, 0.0, 0.0)
    drive.on_frame(*host.control(R.ENABLE), 0.0)
    drive.on_frame(*host.torque((5.0, 6.0, 7.0)), 0.001)
    assert drive.torque_nm(0.001) == pytest.approx((5.0, 6.0, 7.0))
    drive.on_frame(*host.control(R.DISABLE), 0.002)
    assert drive.state is NodeState.IDLE and drive.torque_nm(0.002) == (0.0, 0.0, 0.0)


def test_watchdog_zero_torque_within_timeout_latches_until_rearm() -> None:
    drive, host = active_drive()
    t = 0.0
    for _ in range(20):                       # fed every ms: stays active
        t += 0.001
        drive.on_frame(*host.torque((1.0, 2.0, 3.0)), t)
        assert faults(drive.tick(t)) == []
    last = t
    assert drive.torque_nm(last + WD) == pytest.approx((1.0, 2.0, 3.0))
    assert drive.torque_nm(last + WD + 1e-6) == (0.0, 0.0, 0.0)   # before any tick
    assert faults(drive.tick(last + WD + 1e-6)) == [(FaultCode.WATCHDOG_TIMEOUT, True)]
    assert drive.state is NodeState.FAULT and drive.counts.watchdog_trips == 1
    # commands resume: still latched, still zero; the fault frame repeats every 10 ms
    repeats = []
    for k in range(1, 36):
        t = last + WD + k * 0.001
        drive.on_frame(*host.torque((1.0, 2.0, 3.0)), t)
        repeats += faults(drive.tick(t))
        assert drive.torque_nm(t) == (0.0, 0.0, 0.0) and drive.state is NodeState.FAULT
    assert repeats == [(FaultCode.WATCHDOG_TIMEOUT, True)] * 3
    assert not drive.request(R.ENABLE, t) and not drive.request(R.ARM, t)
    assert not drive.request(R.DISABLE, t)
    drive.on_frame(*host.control(R.CLEAR_FAULT), t)
    assert drive.state is NodeState.IDLE
    assert faults(drive.tick(t)) == [(FaultCode.WATCHDOG_TIMEOUT, False)]
    for req in (R.ARM, R.ENABLE):
        drive.on_frame(*host.control(req), t)
    drive.on_frame(*host.torque((1.0, 2.0, 3.0)), t)
    assert drive.torque_nm(t) == pytest.approx((1.0, 2.0, 3.0))


def _repeated(host: Host) -> tuple[int, bytes]:
    host.cmd_counter = (host.cmd_counter - 1) % 16          # same counter as the last one
    return host.torque((1.0, 1.0, 1.0))


def _bad_crc(host: Host) -> tuple[int, bytes]:
    i, d = host.torque((1.0, 1.0, 1.0))
    return i, bytes([d[0] ^ 0x01]) + d[1:]


def _wrong_data_id(host: Host) -> tuple[int, bytes]:
    i, d = host.torque((1.0, 1.0, 1.0))   # sealed with READING_HEADS' IDs (also 8 bytes)
    return i, reseal(d, "READING_HEADS")


def _jump(host: Host) -> tuple[int, bytes]:
    host.cmd_counter = (host.cmd_counter + 5) % 16
    return host.torque((1.0, 1.0, 1.0))


def _short(host: Host) -> tuple[int, bytes]:
    i, d = host.torque((1.0, 1.0, 1.0))
    return i, d[:7]


def _host_heartbeat(host: Host) -> tuple[int, bytes]:
    host.ctl_counter += 1
    return HOST_HEARTBEAT_ID, encode_heartbeat("HOST", NodeState.ACTIVE, host.ctl_counter % 16)


def _control_for_agv(host: Host) -> tuple[int, bytes]:
    return host.control(R.ENABLE, ControlTarget.AGV_DRIVE)


@pytest.mark.parametrize("make", [_repeated, _bad_crc, _wrong_data_id, _jump, _short,
                                  _host_heartbeat, _control_for_agv])
def test_only_fresh_advancing_commands_feed_the_watchdog(make) -> None:  # type: ignore[no-untyped-def]
    drive, host = active_drive(error_limit=1000)
    drive.on_frame(*host.torque((1.0, 1.0, 1.0)), 0.0)
    tripped_at = None
    for k in range(1, 20):
        t = k * 0.001
        assert drive.on_frame(*make(host), t) is False
        if faults(drive.tick(t)) == [(FaultCode.WATCHDOG_TIMEOUT, True)]:
            tripped_at = t
            break
        assert drive.torque_nm(t) != (0.0, 0.0, 0.0)
    assert tripped_at == pytest.approx(0.006)
    assert drive.state is NodeState.FAULT


def test_counter_jump_within_max_delta_is_fresh() -> None:
    drive, host = active_drive(max_delta_counter=3)
    drive.on_frame(*host.torque(), 0.0)
    host.cmd_counter += 2                      # two lost frames: OK_SOME_LOST
    assert drive.on_frame(*host.torque(), 0.001) is True
    assert drive.counts.statuses["ok_some_lost"] == 1


@pytest.mark.parametrize("make, code", [(_bad_crc, FaultCode.CRC_ERROR),
                                        (_repeated, FaultCode.COUNTER_ERROR)])
def test_e2e_error_score_latches_fault(make, code) -> None:  # type: ignore[no-untyped-def]
    drive, host = active_drive(error_limit=4)
    drive.on_frame(*host.torque(), 0.0)
    for k in range(4):
        drive.on_frame(*make(host), k * 1e-4)
    assert drive.state is NodeState.FAULT and drive.fault == (code, 0)
    assert faults(drive.tick(0.0005)) == [(code, True)]


def test_torque_clamp_sets_limited_flags() -> None:
    drive, host = active_drive(torque_limit_nm=(10.0, 10.0, math.inf))
    drive.on_frame(*host.torque((50.0, -5.0, -3000.0)), 0.0)
    assert drive.torque_nm(0.0) == pytest.approx((10.0, -5.0, -3000.0))
    assert drive.torque_limited == (True, False, False)
    drive.on_frame(*host.torque((1.0, 1.0, 1.0)), 0.001)
    assert drive.torque_limited == (False, False, False)
    assert drive.profile.limit_name == "torque_limit_nm" and drive.profile.unit == "N m"
    assert drive.counts.outputs_limited == drive.counts.torque_limited == 1


def test_a_limit_of_the_wrong_length_names_the_profiles_limit() -> None:
    with pytest.raises(ValueError, match=r"torque_limit_nm = \(1.0, 1.0\): expected 3 limits "
                                         r"> 0 N m for ARM_DRIVE"):
        ArmDrive(DriveSettings(), 0.0, limits=(1.0, 1.0))


def test_estop_from_any_state_latches_until_clear() -> None:
    drive, host = active_drive()
    drive.on_frame(*host.torque((1.0, 1.0, 1.0)), 0.0)
    drive.on_frame(*host.control(R.ESTOP, ControlTarget.ALL), 0.001)
    assert drive.state is NodeState.ESTOP and drive.torque_nm(0.001) == (0.0, 0.0, 0.0)
    assert faults(drive.tick(0.001)) == [(FaultCode.ESTOP, True)]
    drive.tick(0.1)                              # no watchdog fault on top of the e-stop
    assert drive.fault == (FaultCode.ESTOP, 0)
    assert not drive.request(R.ARM, 0.1)
    assert drive.request(R.CLEAR_FAULT, 0.1) and drive.state is NodeState.IDLE


def test_control_with_bad_crc_or_repeated_counter_is_ignored() -> None:
    # nonces as a real drive draws them (a new one after DISABLE), not the pinned TEST_SESSION
    nonces = iter([0x0A0A, 0x0B0B, 0x0C0C, 0x0D0D])
    drive = ArmDrive(DriveSettings(), start_s=0.0, nonce=lambda: next(nonces))
    drive.tick(0.0)
    host = Host(session=drive.session)
    i, d = host.control(R.ARM)
    drive.on_frame(i, bytes([d[0] ^ 0x80]) + d[1:], 0.0)
    assert drive.state is NodeState.IDLE and drive.counts.controls_bad_e2e == 1
    drive.on_frame(i, d, 0.0)
    drive.on_frame(i, d, 0.0)                     # a repeated ARM: counter did not advance
    assert drive.counts.controls_bad_e2e == 2
    drive.on_frame(*host.control(R.DISABLE), 0.0)
    drive.on_frame(i, d, 0.0)                     # a replayed ARM: its session has ended
    assert drive.state is NodeState.IDLE


def test_host_heartbeat_loss_when_monitored() -> None:
    drive, host = active_drive(host_heartbeat_s=0.05, watchdog_s=1.0)
    for k in range(1, 60):
        t = k * 0.001
        drive.on_frame(*host.torque(), t)
        if k % 10 == 0 and k <= 20:
            drive.on_frame(HOST_HEARTBEAT_ID,
                           encode_heartbeat("HOST", NodeState.ACTIVE, k // 10, host.session), t)
        drive.tick(t)
    assert drive.state is NodeState.ACTIVE          # last heartbeat at 20 ms
    drive.on_frame(*host.torque(), 0.071)
    assert faults(drive.tick(0.071)) == [(FaultCode.HOST_HEARTBEAT_LOST, True)]


def test_bad_settings_name_the_value() -> None:
    with pytest.raises(ValueError, match=r"watchdog_s = 0.0: expected a finite value > 0 s"):
        DriveSettings(watchdog_s=0.0)
    with pytest.raises(ValueError, match=r"max_delta_counter = 15"):
        DriveSettings(max_delta_counter=15)
    with pytest.raises(ValueError, match=r"torque_limit_nm"):
        DriveSettings(torque_limit_nm=(1.0, -1.0, 1.0))


OPS = st.lists(st.one_of(
    st.tuples(st.just("fresh"), st.floats(-100, 100)),
    st.tuples(st.sampled_from(["repeat", "crc", "wrong_id", "heartbeat", "jump"]),
              st.just(0.0)),
    st.tuples(st.just("wait"), st.floats(0.0, 0.004)),
), max_size=80)


@settings(max_examples=150, deadline=None)
@given(OPS)
def test_torque_is_nonzero_only_within_timeout_of_a_fresh_command(ops) -> None:  # type: ignore[no-untyped-def]
    """Oracle: a valid frame is fresh iff it is the first or its counter advanced by 1..2."""
    drive, host = active_drive(error_limit=1000)
    invalid = {"crc": _bad_crc, "wrong_id": _wrong_data_id, "heartbeat": _host_heartbeat}
    t, last_fresh, rx_last, was_fault = 0.0, None, None, False
    last_frame: tuple[int, bytes] | None = None
    for kind, value in ops:
        if kind == "wait":
            t += value
        elif kind in invalid:
            assert drive.on_frame(*invalid[kind](host), t) is False
        else:
            frame = {"fresh": lambda: host.torque((value, 0.0, 0.0)), "jump": lambda: _jump(host),
                     "repeat": lambda: last_frame}[kind]()
            if frame is not None:
                counter = frame[1][1] & 0x0F
                expected = rx_last is None or 1 <= (counter - rx_last) % 16 <= 2
                rx_last, last_frame = counter, frame
                assert drive.on_frame(*frame, t) is expected
                if expected:
                    last_fresh = t
        drive.tick(t)
        if was_fault:
            assert drive.state is NodeState.FAULT
        was_fault = drive.state is NodeState.FAULT
        if drive.torque_nm(t) != (0.0, 0.0, 0.0):
            assert drive.state is NodeState.ACTIVE
            assert last_fresh is not None and t - last_fresh <= WD
