"""The SLCAN pty adapter: raw protocol over pyserial, python-can's slcan interface in a thread
and against a separate `rtloop firmware --slcan-pty` process."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import can
import pytest
import serial
from fw_helpers import Client

from rtloop.control.casestudy import initial_offset_rad
from rtloop.control.config import load_config
from rtloop.firmware_sim.app import arm_node
from rtloop.firmware_sim.node import NodeSettings, NodeThread
from rtloop.firmware_sim.slcan_pty import SlcanPty
from rtloop.hal.wire import (
    ARM_HEARTBEAT_ID,
    JOINT_STATE_IDS,
    ControlRequest,
    E2EReceiver,
    NodeState,
    decode_heartbeat,
    decode_joint_state,
    encode_torque_command,
)

R = ControlRequest


@pytest.fixture
def pty() -> Iterator[tuple[SlcanPty, serial.Serial]]:
    adapter = SlcanPty()
    port = serial.Serial(adapter.path, timeout=0.5)
    yield adapter, port
    port.close()
    adapter.close()


def ask(adapter: SlcanPty, port: serial.Serial, line: str) -> tuple[bytes, list]:  # type: ignore[type-arg]
    """Send one command line; returns the reply and the frames the adapter passed on."""
    port.write(line.encode() + b"\r")
    frames = []
    deadline = time.monotonic() + 2.0
    while adapter.commands == 0 or not port.in_waiting:
        frame = adapter.recv(0.01)
        if frame is not None:
            frames.append(frame)
        assert time.monotonic() < deadline, f"no reply to {line!r}"
    time.sleep(0.01)
    adapter.recv(0.0)
    adapter.commands = 0
    return port.read(port.in_waiting), frames


def test_protocol_commands_and_errors(pty) -> None:  # type: ignore[no-untyped-def]
    adapter, port = pty
    cmd = encode_torque_command([1.0, 2.0, 3.0], 0, 1).hex().upper()
    script = [
        ("V", b"V1013\r", 0), ("N", b"NRTL0\r", 0), ("F", b"F00\r", 0), ("", b"\r", 0),
        (f"t1008{cmd}", b"\a", 0),                 # channel closed
        ("S8", b"\r", 0), ("S9", b"\a", 0), ("s0014", b"\r", 0), ("O", b"\r", 0),
        ("O", b"\a", 0), ("S6", b"\a", 0),          # already open / bit rate while open
        (f"t1008{cmd}", b"z\r", 1),
        ("t1008AB", b"\a", 0), ("t10", b"\a", 0), ("t8001", b"\a", 0),
        ("t1009" + "00" * 9, b"\a", 0),
        ("r1008", b"z\r", 0),                        # a poll: acknowledged, not passed on
        ("T0000010081122334455667788", b"Z\r", 0),   # extended: acknowledged, ignored
        ("Z0", b"\r", 0), ("Z1", b"\a", 0), ("X", b"\a", 0),
        ("C", b"\r", 0), ("L", b"\r", 0), (f"t1008{cmd}", b"\a", 0),  # listen only
    ]
    for line, reply, n_frames in script:
        got, frames = ask(adapter, port, line)
        assert (line, got) == (line, reply)
        assert len(frames) == n_frames
        if n_frames:
            assert frames == [(0x100, bytes.fromhex(cmd))]


def test_device_frames_reach_the_host_only_while_open(pty) -> None:  # type: ignore[no-untyped-def]
    adapter, port = pty
    adapter.send(0x111, b"\x01\x02")
    assert adapter.dropped_closed == 1
    ask(adapter, port, "O")
    adapter.send(0x111, b"\x01\x02")
    adapter.send(0x701, b"")
    time.sleep(0.05)
    assert port.read(port.in_waiting) == b"t11120102\rt7010\r"


def test_python_can_slcan_in_thread_torque_in_states_out() -> None:
    adapter = SlcanPty()
    node = arm_node(adapter, node=NodeSettings(lockstep=True))
    with NodeThread(node):
        bus = can.Bus(interface="slcan", channel=adapter.path, bitrate=1_000_000,
                      sleep_after_open=0)
        try:
            assert bus.get_version(2.0) == (10, 13)
            client = Client(bus)
            client.send(client.host.control(R.ARM))
            client.states()
            client.send(client.host.control(R.ENABLE))
            first = client.states()
            rx = E2EReceiver.for_frame(JOINT_STATE_IDS[1], 1)
            rx.check(first[JOINT_STATE_IDS[1]])
            for _ in range(20):
                client.send(client.host.torque((0.0, 400.0, 0.0)))
                states = client.states()
                assert rx.check(states[JOINT_STATE_IDS[1]]).value == "ok"
            js = decode_joint_state(states[JOINT_STATE_IDS[1]], 2)
            assert js.torque_enabled and js.velocity_rad_s > 0.0   # 400 N m beats gravity
        finally:
            bus.shutdown()
    adapter.close()


def test_rtloop_firmware_slcan_pty_process_and_sigint() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "rtloop.tools.cli", "firmware", "--slcan-pty", "--lockstep",
         "--scenario", "fig4", "--duration", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    try:
        assert proc.stdout is not None
        first = proc.stdout.readline()
        assert first.startswith("slcan pty: /dev/pts/"), first
        path = first.split(": ", 1)[1].strip()
        bus = can.Bus(interface="slcan", channel=path, bitrate=1_000_000, sleep_after_open=0)
        try:
            client = Client(bus)
            beat = decode_heartbeat(client.wait_for(ARM_HEARTBEAT_ID, 5.0), "ARM_DRIVE")
            assert beat.state is NodeState.IDLE
            client.host.session = beat.session
            client.send(client.host.control(R.ARM))
            q = client.states()
            client.send(client.host.control(R.ENABLE))
            client.states()
            for _ in range(10):
                client.send(client.host.torque((0.0, 0.0, 0.0)))
                client.states()
            q_init = decode_joint_state(q[JOINT_STATE_IDS[1]], 2).position_rad
            cfg = load_config()
            q0 = cfg.controller.setpoint_rad
            delta = initial_offset_rad(q0, 412.0, cfg.robot.params.link_lengths_m)
            assert q_init == pytest.approx(q0[1] - delta, abs=1e-5)     # fig4 start
        finally:
            bus.shutdown()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert "commands fresh 10, applied 10" in out and "ARMED -> ACTIVE" in out
    assert "ACTIVE -> IDLE (shutdown)" in out
