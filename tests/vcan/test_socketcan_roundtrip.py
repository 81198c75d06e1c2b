"""Real SocketCAN round trips on vcan0: python-can to python-can, and against can-utils.

These prove the wire path that the CAN backend uses (kernel raw sockets, not python-can's
in-process `virtual` bus). They skip on the host and run in the guest: `make test-vcan`.
Timeouts are generous on purpose: Python in the TCG guest runs about 17x slower than on the host.
"""

from __future__ import annotations

import random
import shutil
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can
import pytest

from .availability import unavailable
from .candump import parse_lines

pytestmark = pytest.mark.vcan

RECV_TIMEOUT_S = 10.0
FRAME_COUNT = 400
# Frames in flight at once: well under what one socket's default receive buffer holds, so a
# slow receiver never drops frames (the kernel drops silently when a raw socket's queue is full).
WINDOW = 32


def make_frames(count: int, seed: int = 1991) -> list[can.Message]:
    """Classic frames with standard and extended ids, every DLC 0..8, and some remote frames."""
    rng = random.Random(seed)
    frames = [
        can.Message(arbitration_id=0x000, is_extended_id=False, data=b""),
        can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"\xff" * 8),
        can.Message(arbitration_id=0x1FFFFFFF, is_extended_id=True, data=b"\x00" * 8),
    ]
    for index in range(count - len(frames)):
        extended = index % 3 == 0
        arbitration_id = rng.randrange(1 << 29 if extended else 1 << 11)
        dlc = index % 9
        if index % 50 == 49:
            frames.append(
                can.Message(
                    arbitration_id=arbitration_id,
                    is_extended_id=extended,
                    is_remote_frame=True,
                    dlc=dlc,
                )
            )
        else:
            data = bytes(rng.randrange(256) for _ in range(dlc))
            frames.append(
                can.Message(arbitration_id=arbitration_id, is_extended_id=extended, data=data)
            )
    return frames


def describe(msg: can.Message) -> tuple[int, bool, bool, int, bytes]:
    """What must survive the wire: id, id kind, remote flag, DLC, data."""
    data = b"" if msg.is_remote_frame else bytes(msg.data)
    return (msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, msg.dlc, data)


def need_tool(name: str) -> str:
    """Path of a can-utils program; skip (fail in the guest) when it is not installed."""
    path = shutil.which(name)
    if path is None:
        unavailable(f"needs can-utils' {name} on PATH (apt-get install can-utils)")
    return path


def receivers(channel: str) -> int:
    """Number of raw-socket receive filters on `channel` (a bound socket adds at least one)."""
    count = 0
    for path in Path("/proc/net/can").glob("rcvlist_*"):
        for line in path.read_text().splitlines():
            fields = line.split()
            count += bool(fields) and fields[0] == channel
    return count


def test_python_can_round_trip_keeps_every_frame_in_order(
    open_bus: Callable[..., Any], vcan_channel: str
) -> None:
    sent = make_frames(FRAME_COUNT)
    tx, rx = open_bus(), open_bus()
    credits = threading.Semaphore(WINDOW)
    errors: list[Exception] = []

    def send_all() -> None:
        try:
            for msg in sent:
                if not credits.acquire(timeout=RECV_TIMEOUT_S):
                    raise TimeoutError("receiver stopped taking frames")
                tx.send(msg, timeout=RECV_TIMEOUT_S)
        except Exception as error:  # noqa: BLE001 - re-raised by the test thread below
            errors.append(error)

    sender = threading.Thread(target=send_all, name="vcan-sender", daemon=True)
    started = time.monotonic()
    sender.start()
    received: list[can.Message] = []
    for _ in sent:
        msg = rx.recv(timeout=RECV_TIMEOUT_S)
        if msg is None:
            break
        received.append(msg)
        credits.release()
    sender.join(timeout=RECV_TIMEOUT_S)
    elapsed_s = time.monotonic() - started

    assert not errors, f"sending failed: {errors[0]!r}"
    assert len(received) == len(sent), (
        f"received {len(received)} of {len(sent)} frames within {RECV_TIMEOUT_S} s each"
    )
    for index, (want, got) in enumerate(zip(sent, received, strict=True)):
        assert describe(got) == describe(want), f"frame {index} changed on the wire"
        assert got.channel == vcan_channel
    stamps = [msg.timestamp for msg in received]
    assert stamps == sorted(stamps), "receive timestamps go backwards"
    assert rx.recv(timeout=0.2) is None, "an extra frame arrived after the last one sent"
    print(
        f"{len(sent)} frames round trip in {elapsed_s:.2f} s "
        f"({1e3 * elapsed_s / len(sent):.2f} ms each)"
    )


CANSEND_CASES = [
    ("123#DEADBEEF", 0x123, False, False, 4, b"\xde\xad\xbe\xef"),
    ("1ABCDE12#0102030405060708", 0x1ABCDE12, True, False, 8, bytes(range(1, 9))),
    ("7FF#", 0x7FF, False, False, 0, b""),
    ("00000001#55", 0x1, True, False, 1, b"\x55"),
    ("456#R", 0x456, False, True, 0, b""),
]


@pytest.mark.parametrize(("text", "can_id", "extended", "remote", "dlc", "data"), CANSEND_CASES)
def test_cansend_frame_is_received_by_python_can(
    open_bus: Callable[..., Any],
    vcan_channel: str,
    text: str,
    can_id: int,
    extended: bool,
    remote: bool,
    dlc: int,
    data: bytes,
) -> None:
    cansend = need_tool("cansend")
    rx = open_bus()
    subprocess.run([cansend, vcan_channel, text], check=True, timeout=60, stdin=subprocess.DEVNULL)
    msg = rx.recv(timeout=RECV_TIMEOUT_S)
    assert msg is not None, f"python-can did not receive `cansend {vcan_channel} {text}`"
    assert describe(msg) == (can_id, extended, remote, dlc, data)


def test_python_can_frames_are_logged_by_candump(
    open_bus: Callable[..., Any], vcan_channel: str
) -> None:
    candump = need_tool("candump")
    sent = make_frames(30, seed=7)
    tx = open_bus()
    before = receivers(vcan_channel)
    with subprocess.Popen(
        [candump, "-L", "-n", str(len(sent)), "-T", "60000", vcan_channel],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    ) as proc:
        deadline = time.monotonic() + 60
        while receivers(vcan_channel) <= before:  # candump has bound its socket
            assert proc.poll() is None, f"candump exited early: {proc.communicate()[1]}"
            assert time.monotonic() < deadline, "candump did not open its socket within 60 s"
            time.sleep(0.05)
        for msg in sent:
            tx.send(msg, timeout=RECV_TIMEOUT_S)
        out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, f"candump failed: {err}"
    logged = list(parse_lines(out.splitlines(), source="candump -L"))
    assert len(logged) == len(sent), out
    for want, got in zip(sent, logged, strict=True):
        assert got.channel == vcan_channel
        assert (got.can_id, got.is_extended_id, got.is_remote) == (
            want.arbitration_id,
            want.is_extended_id,
            want.is_remote_frame,
        )
        assert got.data == (b"" if want.is_remote_frame else bytes(want.data))
