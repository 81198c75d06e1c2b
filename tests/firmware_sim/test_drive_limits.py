"""The arm drive's own limits: torque ramp after ENABLE, travel and speed faults, ESTOP
from any sender (no bus: the device and the drive are driven by hand)."""

from __future__ import annotations

import math

import pytest
from fw_helpers import Host

from rtloop.control.config import load_config
from rtloop.firmware_sim.arm_device import ArmDevice, ArmSettings, arm_drive_settings
from rtloop.firmware_sim.drive import (
    VELOCITY_LIMIT_CODE,
    ArmDrive,
    DriveSettings,
    ramp_scale,
)
from rtloop.hal.wire import (
    ARM_FAULT_ID,
    JOINT_STATE_IDS,
    ControlRequest,
    ControlTarget,
    FaultCode,
    NodeState,
    decode_fault,
    decode_joint_state,
    encode_control,
)

R = ControlRequest
H = 0.001


def test_ramp_scale_is_linear_from_zero_to_one() -> None:
    assert ramp_scale(0.0, 0.05) == 0.0
    assert ramp_scale(0.025, 0.05) == pytest.approx(0.5)
    assert ramp_scale(0.05, 0.05) == ramp_scale(1.0, 0.05) == 1.0
    assert ramp_scale(0.0, 0.0) == 1.0                  # no ramp


def _device(**drive: object) -> tuple[ArmDevice, Host]:
    config = load_config()
    settings = arm_drive_settings(config, watchdog_s=1.0, **drive)
    dev = ArmDevice(config, ArmSettings(initial_error_mm=412.0, payload_kg=0.0), settings,
                    H, 0.0)
    host = Host()
    dev.housekeeping(0.0)
    for req in (R.ARM, R.ENABLE):
        dev.on_frame(*host.control(req), 0.0)
    assert dev.state is NodeState.ACTIVE
    return dev, host


def test_shipped_config_limits_reach_the_drive() -> None:
    s = arm_drive_settings(load_config(), watchdog_s=0.005)
    assert s.torque_limit_nm == (4000.0, 4000.0, 4000.0) and s.torque_ramp_s == 0.05
    assert s.position_max_rad == (3.14159,) * 3 and s.velocity_limit_rad_s == (5.0,) * 3


def test_torque_ramps_from_zero_over_the_ramp_time_after_enable() -> None:
    dev, host = _device()
    applied = []
    for k in range(60):
        t = k * H
        dev.on_frame(*host.torque((3000.0, -3000.0, 100.0)), t)
        dev.step(H, t)
        applied.append(dev.plant.torque_nm)
        states = [decode_joint_state(d, j + 1) for j, (i, d) in
                  enumerate(f for f in dev.cyclic_frames() if f[0] in JOINT_STATE_IDS)]
        if k == 0:
            assert states[0].torque_limited and states[1].torque_limited
    # step k holds the clamp at (k + 1) ms of a 50 ms ramp: 3276.7 N m (the wire) * (k+1)/50
    assert applied[0][0] == pytest.approx(3276.7 / 50, rel=1e-9)
    assert applied[24][1] == pytest.approx(-3276.7 / 2, rel=1e-9)
    assert applied[0][2] == pytest.approx(3276.7 / 50)     # 65.5 < 100: cut too
    assert applied[1][2] == 100.0                           # 131 > 100: as commanded
    assert applied[49] == applied[59] == (3000.0, -3000.0, 100.0)


def test_a_new_enable_restarts_the_ramp() -> None:
    dev, host = _device()
    for k in range(60):
        dev.on_frame(*host.torque((1000.0, 0.0, 0.0)), k * H)
        dev.step(H, k * H)
    assert dev.plant.torque_nm[0] == 1000.0
    t = 0.1
    for req in (R.DISABLE, R.ARM, R.ENABLE):
        dev.on_frame(*host.control(req), t)
    dev.on_frame(*host.torque((1000.0, 0.0, 0.0)), t)
    dev.step(H, t)
    assert dev.plant.torque_nm[0] == pytest.approx(3276.7 / 50)


def _faults(frames: list[tuple[int, bytes]]) -> list[tuple[FaultCode, int, bool]]:
    return [(f.code, f.channel, f.active)
            for f in (decode_fault(d, "ARM_DRIVE") for i, d in frames if i == ARM_FAULT_ID)]


@pytest.mark.parametrize("kind", ["position", "velocity"])
def test_leaving_a_limit_latches_the_fault_on_its_joint_before_the_states(kind: str) -> None:
    # fig4 starts at q2 = pi/4 - 0.350 = 0.435 rad and joint 2 moves up at about 1 rad/s
    limits = ({"position_max_rad": (math.inf, 0.45, math.inf)} if kind == "position"
              else {"velocity_limit_rad_s": (math.inf, 0.2, math.inf)})
    dev, host = _device(**limits)
    for k in range(2000):
        t = k * H
        dev.on_frame(*host.torque((3000.0, 3000.0, 0.0)), t)
        dev.housekeeping(t)
        out = dev.cyclic_frames()
        if dev.state is NodeState.FAULT:
            break
        dev.step(H, t)
    else:
        pytest.fail("no limit fault within 2 s")
    code = FaultCode.POSITION_LIMIT if kind == "position" else VELOCITY_LIMIT_CODE
    assert dev.drive.fault == (code, 2)
    ids = [i for i, _ in out]
    assert ids[0] == ARM_FAULT_ID and ids[1:] == list(JOINT_STATE_IDS)
    assert _faults(out) == [(code, 2, True)]
    assert all(decode_joint_state(d, j + 1).fault for j, (_, d) in enumerate(out[1:]))
    assert dev.drive.torque_nm(t) == (0.0, 0.0, 0.0)
    dev.step(H, t)
    assert dev.plant.brake_engaged
    name = "POSITION_LIMIT" if kind == "position" else "VELOCITY_LIMIT"
    assert any(f"{name} on joint 2" in e.what for e in dev.drive.events)
    # latched: a fresh command does not bring the torque back; CLEAR_FAULT, ARM, ENABLE do
    dev.on_frame(*host.torque((1.0, 1.0, 1.0)), t + H)
    assert dev.drive.torque_nm(t + H) == (0.0, 0.0, 0.0)
    dev.on_frame(*host.control(R.CLEAR_FAULT), t + H)
    assert dev.state is NodeState.IDLE


def test_no_limit_fault_while_idle_outside_the_travel() -> None:
    config = load_config()
    dev = ArmDevice(config, ArmSettings(q_init_rad=(0.0, 0.0, 3.5)),
                    arm_drive_settings(config), H, 0.0)
    dev.housekeeping(0.0)
    dev.cyclic_frames()
    assert dev.state is NodeState.IDLE
    dev.on_frame(*Host().control(R.ARM), 0.0)
    dev.cyclic_frames()            # ARMED outside the travel: it may not be enabled there
    assert dev.drive.fault == (FaultCode.POSITION_LIMIT, 3)


def test_estop_from_a_second_sender_is_taken_whatever_its_counter() -> None:
    drive = ArmDrive(DriveSettings(), 0.0)
    drive.tick(0.0)
    host = Host()
    for req in (R.ARM, R.ENABLE):          # counters 0, 1
        drive.on_frame(*host.control(req), 0.0)
    # a second sender starts at counter 1: a repeat of the last counter the drive saw
    repeated = encode_control(R.ESTOP, ControlTarget.ALL, 1)   # and no session: any
    drive.on_frame(0x010, repeated, 0.001)
    assert drive.state is NodeState.ESTOP
    # ... but a repeated CLEAR_FAULT (a replay) is not taken: only a fresh counter is
    drive.on_frame(0x010, encode_control(R.CLEAR_FAULT, ControlTarget.ALL, 1, drive.session),
                   0.002)
    assert drive.state is NodeState.ESTOP and drive.counts.controls_bad_e2e == 1
    drive.on_frame(0x010, encode_control(R.CLEAR_FAULT, ControlTarget.ALL, 2, drive.session),
                   0.003)
    assert drive.state is NodeState.IDLE


def test_estop_with_a_bad_crc_is_not_taken() -> None:
    drive = ArmDrive(DriveSettings(), 0.0)
    drive.tick(0.0)
    data = bytearray(encode_control(R.ESTOP, ControlTarget.ALL, 0))
    data[0] ^= 0xFF
    drive.on_frame(0x010, bytes(data), 0.0)
    assert drive.state is NodeState.IDLE and drive.counts.controls_bad_e2e == 1


@pytest.mark.parametrize(("kw", "message"), [
    ({"position_min_rad": (0.0, 1.0, 0.0), "position_max_rad": (1.0, 1.0, 1.0)},
     "position_min_rad[1] = 1.0 is not below position_max_rad[1] = 1.0"),
    ({"velocity_limit_rad_s": (1.0, 0.0, 1.0)}, "velocity_limit_rad_s[1] = 0.0"),
    ({"velocity_limit_rad_s": (1.0, math.nan, 1.0)}, "velocity_limit_rad_s = "),
    ({"torque_ramp_s": -0.1}, "torque_ramp_s = -0.1"),
])
def test_bad_drive_limits_are_refused_naming_the_field(kw: dict[str, object],
                                                       message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        DriveSettings(**kw)  # type: ignore[arg-type]


def test_after_an_operator_clear_fault_a_new_host_arms_with_counter_zero() -> None:
    # rtloop clear-fault sends CLEAR_FAULT with counter 0; the next rtloop run starts its own
    # CONTROL counter at 0 too: the new session restarts the sequence, so its ARM is taken
    nonces = iter([0x1111, 0x2222, 0x3333, 0x4444])
    drive = ArmDrive(DriveSettings(), 0.0, nonce=lambda: next(nonces))
    drive.tick(0.0)
    drive.on_frame(0x010, encode_control(R.ESTOP, ControlTarget.ALL, 7), 0.001)
    assert drive.state is NodeState.ESTOP
    drive.on_frame(0x010, encode_control(R.CLEAR_FAULT, ControlTarget.ARM_DRIVE, 0,
                                         drive.session), 0.002)
    assert drive.state is NodeState.IDLE
    host = Host(session=drive.session)      # the nonce of the new heartbeat
    drive.on_frame(*host.control(R.ARM), 0.003)
    drive.on_frame(*host.control(R.ENABLE), 0.004)
    assert drive.state is NodeState.ACTIVE and drive.counts.controls_bad_e2e == 0
