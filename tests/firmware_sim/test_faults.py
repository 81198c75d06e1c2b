"""Fault injection: the grammar, its errors, and each kind on a frame stream."""

from __future__ import annotations

import pytest

from rtloop.firmware_sim.faults import FaultInjector, FaultSpec, parse_fault
from rtloop.hal.wire import (
    JOINT_STATE_IDS,
    E2EReceiver,
    E2EStatus,
    FaultCode,
    encode_joint_state,
    encode_torque_command,
)

J1 = JOINT_STATE_IDS[0]


def stream(n: int, frame_id: int = J1) -> list[tuple[int, bytes]]:
    return [(frame_id, encode_joint_state(1, 0.001 * k, 0.0, k % 16)) for k in range(n)]


def run(spec: str, frames: list[tuple[int, bytes]], dt: float = 0.001,
        direction: str = "tx") -> list[tuple[int, bytes]]:
    inj = FaultInjector([parse_fault(spec)], start_s=100.0, session=lambda: 1)
    out = []
    for k, f in enumerate(frames):
        out += inj.apply(direction, [f], 100.0 + k * dt)
    return out + inj.apply(direction, [], 1e9)


def test_grammar_parses_every_key() -> None:
    s = parse_fault("drop:p=0.25,seed=7,id=JOINT2_STATE,dir=rx,after=1.5")
    assert s == FaultSpec("drop", p=0.25, seed=7, frame_id=JOINT_STATE_IDS[1], direction="rx",
                          after_s=1.5)
    assert parse_fault("corrupt-crc:every=50").every == 50
    assert parse_fault("repeat-counter:every=3,id=0x111").frame_id == J1
    assert parse_fault("delay:ms=2.5").delay_ms == 2.5
    assert parse_fault("silent:after=2").after_s == 2.0
    d = parse_fault("drive-fault:after=1,code=over_temperature,channel=3")
    assert (d.code, d.channel) == (FaultCode.OVER_TEMPERATURE, 3)


@pytest.mark.parametrize("text, match", [
    ("explode", r"unknown kind 'explode' \(valid: drop, corrupt-crc"),
    ("drop", r"give exactly one of every=N or p=P"),
    ("drop:every=2,p=0.1", r"give exactly one of every=N or p=P"),
    ("drop:every=0", r"every=0 must be >= 1"),
    ("drop:p=1.5", r"p=1.5 must be a probability"),
    ("drop:every=x", r"every='x' is not an integer"),
    ("drop:every", r"'every' is not KEY=VALUE"),
    ("drop:every=1,every=2", r"key 'every' is given twice"),
    ("delay:every=2", r"delay takes no key 'every' \(valid: after, dir, id, ms\)"),
    ("delay", r"delay needs ms=M"),
    ("silent", r"silent needs after=S"),
    ("drive-fault:after=1,code=MELTDOWN", r"code='MELTDOWN' is not a FaultCode"),
    ("drive-fault:after=1,channel=5", r"channel=5 must be 0 \(unit\) or a joint 1..3"),
    ("drop:every=1,id=JOINT9_STATE", r"id='JOINT9_STATE' is not a DBC frame"),
    ("drop:every=1,dir=up", r"dir=up must be tx or rx"),
    ("drop:every=1,after=-1", r"after=-1.0 must be a time >= 0"),
])
def test_bad_specs_name_the_value(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_fault(text)


def test_drop_every_nth_and_probability_is_seeded() -> None:
    frames = stream(100)
    out = run("drop:every=10", frames)
    assert len(out) == 90 and frames[9] not in out and frames[10] in out
    a, b = run("drop:p=0.3,seed=5", frames), run("drop:p=0.3,seed=5", frames)
    assert a == b and 55 <= len(a) <= 85
    assert run("drop:p=0.3,seed=6", frames) != a


def test_filters_id_direction_and_start_time() -> None:
    frames = stream(20) + stream(20, JOINT_STATE_IDS[1])
    assert len(run("drop:every=1,id=JOINT2_STATE", frames)) == 20
    assert len(run("drop:every=1", frames, direction="rx")) == 40     # a tx fault
    assert len(run("drop:every=1,dir=rx", frames, direction="rx")) == 0
    assert len(run("drop:every=1,after=0.010", stream(20))) == 10


def test_corrupt_crc_is_an_e2e_error_at_the_receiver() -> None:
    rx = E2EReceiver.for_frame(J1, 3)
    statuses = [rx.check(d) for _, d in run("corrupt-crc:every=4", stream(40))]
    assert statuses.count(E2EStatus.ERROR) == 10
    assert statuses.count(E2EStatus.OK_SOME_LOST) == 9      # the frame after each one


def test_repeat_counter_is_repeated_at_the_receiver() -> None:
    rx = E2EReceiver.for_frame(J1, 3)
    statuses = [rx.check(d) for _, d in run("repeat-counter:every=5", stream(40))]
    assert statuses.count(E2EStatus.REPEATED) == 8 and E2EStatus.ERROR not in statuses
    cmd = [(0x110, encode_torque_command([1.0, 2.0, 3.0], k % 16, 1)) for k in range(10)]
    rx = E2EReceiver.for_frame("TORQUE_CMD", 3, session=1)
    statuses = [rx.check(d) for _, d in run("repeat-counter:every=1,dir=rx", cmd, direction="rx")]
    assert statuses == [E2EStatus.INITIAL] + [E2EStatus.REPEATED] * 9   # a stuck sender


def test_delay_holds_frames_in_order() -> None:
    inj = FaultInjector([parse_fault("delay:ms=3")], start_s=0.0)
    frames = stream(6)
    got = []
    for k, f in enumerate(frames):
        got.append(inj.apply("tx", [f], k * 0.001))
    assert got[:3] == [[], [], []] and got[3] == [frames[0]] and got[5] == [frames[2]]
    assert inj.next_release_s() == pytest.approx(0.006)
    assert inj.apply("tx", [], 1.0) == frames[3:]


def test_silent_and_drive_fault_timing() -> None:
    inj = FaultInjector([parse_fault("silent:after=0.5"),
                         parse_fault("drive-fault:after=0.2,code=5")], start_s=10.0)
    assert inj.apply("tx", stream(3), 10.49) == stream(3)
    assert inj.apply("tx", stream(3), 10.5001) == [] and inj.counts()["silent"] == 3
    assert inj.apply("rx", stream(3), 10.6) == stream(3)          # still listening
    assert inj.device_faults(10.1) == []
    assert [s.code for s in inj.device_faults(10.2001)] == [FaultCode.DRIVE_FAULT]
    assert inj.device_faults(10.3) == []                          # once
