"""The firmware node over python-can's virtual bus, in a thread; a raw python-can host."""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from importlib import resources

import can
import cantools
import pytest
from fw_helpers import Client

from rtloop.control.config import load_config
from rtloop.firmware_sim.app import arm_node
from rtloop.firmware_sim.arm_device import ArmSettings
from rtloop.firmware_sim.bus import CanPort, parse_bus_url
from rtloop.firmware_sim.drive import DriveSettings
from rtloop.firmware_sim.faults import parse_fault
from rtloop.firmware_sim.node import NodeSettings, NodeThread
from rtloop.hal.wire import (
    ARM_FAULT_ID,
    ARM_HEARTBEAT_ID,
    JOINT_STATE_IDS,
    ControlRequest,
    E2EReceiver,
    E2EStatus,
    FaultCode,
    NodeState,
    decode_fault,
    decode_heartbeat,
    decode_joint_state,
)

R = ControlRequest
_names = itertools.count()
Q0 = load_config().controller.setpoint_rad
MODEL = load_config().robot.plant(0.0)


@pytest.fixture
def buses() -> Iterator[tuple[CanPort, Client]]:
    """A node port and a host client on a fresh virtual channel; both shut down after."""
    channel = f"fw-test-{next(_names)}"
    port = CanPort(can.Bus(interface="virtual", channel=channel))
    client = Client(can.Bus(interface="virtual", channel=channel))
    yield port, client
    port.close()
    client.bus.shutdown()


def dbc() -> cantools.database.can.Database:
    path = resources.files("rtloop.hal.wire") / "rtloop.dbc"
    return cantools.database.load_string(path.read_text(), strict=True)


def test_paced_states_and_heartbeats_decode_with_hal_wire_and_cantools(buses) -> None:  # type: ignore[no-untyped-def]
    port, client = buses
    node = arm_node(port, arm=ArmSettings(q_init_rad=(0.1, 0.2, -0.3)),
                    node=NodeSettings(duration_s=None))
    with NodeThread(node):
        frames = client.collect(0.4)
    db = dbc()
    rx = {i: E2EReceiver.for_frame(i, 14) for i in (*JOINT_STATE_IDS, ARM_HEARTBEAT_ID)}
    beats = []
    for _, frame_id, data in frames:
        assert rx[frame_id].check(data) in (E2EStatus.INITIAL, E2EStatus.OK)
        decoded = db.decode_message(frame_id, data)
        if frame_id == ARM_HEARTBEAT_ID:
            beats.append(decode_heartbeat(data, "ARM_DRIVE"))
            assert str(decoded["State"]) == beats[-1].state.name
            continue
        joint = JOINT_STATE_IDS.index(frame_id) + 1
        js = decode_joint_state(data, joint)
        want = (0.1, 0.2, -0.3)[joint - 1]          # brake on: the arm is held at q_init
        assert js.position_rad == pytest.approx(want, abs=math.tau / 2**20)
        assert decoded["Position"] == round(want * 2**20 / math.tau)
        assert not js.torque_enabled and not js.fault and js.velocity_rad_s == 0.0
    assert 2 <= len(beats) <= 5 and all(b.state is NodeState.IDLE for b in beats)
    assert sum(f[1] == JOINT_STATE_IDS[0] for f in frames) > 50


def test_paced_watchdog_trips_on_the_bus_and_latches(buses) -> None:  # type: ignore[no-untyped-def]
    port, client = buses
    node = arm_node(port, drive=DriveSettings(watchdog_s=0.02),
                    node=NodeSettings(duration_s=None))
    with NodeThread(node) as t:
        client.collect(0.01)
        client.send(client.host.control(R.ARM))
        client.send(client.host.control(R.ENABLE))
        for _ in range(5):
            client.send(client.host.torque((10.0, 20.0, 30.0)))
            client.collect(0.002)
        report = decode_fault(client.wait_for(ARM_FAULT_ID, 2.0), "ARM_DRIVE")
        assert (report.code, report.active) == (FaultCode.WATCHDOG_TIMEOUT, True)
        client.send(client.host.torque((10.0, 20.0, 30.0)))   # too late: stays latched
        data = client.wait_for(ARM_HEARTBEAT_ID, 1.0)
        assert decode_heartbeat(data, "ARM_DRIVE").state is NodeState.FAULT
        js = decode_joint_state(client.states()[JOINT_STATE_IDS[0]], 1)
        assert js.fault and not js.torque_enabled
        assert t.node.device is not None and t.node.device.state is NodeState.FAULT
        stats = t.stop()
    assert stats.ticks > 0 and stats.frames_rx == 8


def pd_lockstep_run(buses, steps: int, faults: tuple[str, ...] = ()) -> list[bytes]:  # type: ignore[no-untyped-def]
    """A PD host in lockstep: read states, send torques; returns all state frames seen."""
    port, client = buses
    node = arm_node(port, arm=ArmSettings(initial_error_mm=24.0, payload_kg=0.0),
                    node=NodeSettings(lockstep=True),
                    faults=[parse_fault(f) for f in faults])
    seen = []
    with NodeThread(node):
        client.states()                               # sent at start
        client.send(client.host.control(R.ARM))
        client.states()                               # snapshot after each state change
        client.send(client.host.control(R.ENABLE))
        states = client.states()
        for _ in range(steps):
            seen += [states[i] for i in JOINT_STATE_IDS]
            js = [decode_joint_state(states[i], j + 1) for j, i in enumerate(JOINT_STATE_IDS)]
            g = MODEL.gravity(tuple(s.position_rad for s in js))   # PD + gravity
            tau = [10000.0 * (q0 - s.position_rad) - 300.0 * s.velocity_rad_s + gj
                   for q0, s, gj in zip(Q0, js, g)]
            client.send(client.host.torque([max(-3000.0, min(3000.0, x)) for x in tau]))
            states = client.states()
    return seen


def test_lockstep_closed_loop_moves_and_is_deterministic(buses) -> None:  # type: ignore[no-untyped-def]
    first = pd_lockstep_run(buses, 150)
    err0 = abs(decode_joint_state(first[1], 2).position_rad - Q0[1])
    err1 = abs(decode_joint_state(first[-2], 2).position_rad - Q0[1])
    assert err1 < 0.3 * err0                      # the PD pulls joint 2 toward q0
    port, client = buses
    channel = f"fw-test-{next(_names)}"
    again = (CanPort(can.Bus(interface="virtual", channel=channel)),
             Client(can.Bus(interface="virtual", channel=channel)))
    try:
        assert pd_lockstep_run(again, 150) == first  # bit for bit, counters included
    finally:
        again[0].close()
        again[1].bus.shutdown()


def test_injected_crc_corruption_seen_by_host_receiver(buses) -> None:  # type: ignore[no-untyped-def]
    seen = pd_lockstep_run(buses, 40, ("corrupt-crc:every=10,id=JOINT1_STATE",))
    rx = E2EReceiver.for_frame("JOINT1_STATE", 3)
    statuses = [rx.check(d) for d in seen[0::3]]
    assert statuses.count(E2EStatus.ERROR) == 4     # frames 10, 20, ... incl. the 3 snapshots


def test_injected_drive_fault_and_silence(buses) -> None:  # type: ignore[no-untyped-def]
    port, client = buses
    node = arm_node(port, node=NodeSettings(duration_s=None),
                    faults=[parse_fault("drive-fault:after=0.05,channel=2"),
                            parse_fault("silent:after=0.3")])
    with NodeThread(node) as t:
        report = decode_fault(client.wait_for(ARM_FAULT_ID, 2.0), "ARM_DRIVE")
        assert (report.code, report.active, report.channel) == (FaultCode.DRIVE_FAULT, True, 2)
        client.collect(0.35)
        assert client.collect(0.1) == []
        stats = t.stop()
    assert stats.faults["silent"] > 0


def test_bus_url_errors_restate_the_grammar() -> None:
    assert parse_bus_url("socketcan://vcan0").channel == "vcan0"
    assert parse_bus_url("virtual://x").interface == "virtual"
    for bad in ("vcan0", "udp_multicast://x", "socketcan://", "socketcan://vcan0?x=1"):
        with pytest.raises(ValueError, match=r"expected socketcan://CHANNEL"):
            parse_bus_url(bad)
