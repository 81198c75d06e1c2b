"""Host-side frame builders for the firmware tests (what a controller would send)."""

from __future__ import annotations

from collections.abc import Sequence

from rtloop.hal.wire import (
    AGV_HEARTBEAT_ID,
    ARM_HEARTBEAT_ID,
    CONTROL_ID,
    TORQUE_CMD_ID,
    ControlRequest,
    ControlTarget,
    e2e_crc,
    encode_control,
    decode_heartbeat,
    encode_torque_command,
    frame_spec,
)

#: the session nonce every in-process drive of these tests draws (conftest.py pins
#: ``firmware_sim.drive.random_session``), so a ``Host()`` speaks it without a heartbeat;
#: the session tests give drives their own nonces
TEST_SESSION = 0x5A17


class Host:
    """Counters of a well-behaved host: each frame it sends advances its own counter; every
    command and request is in ``session`` (the drive's)."""

    def __init__(self, session: int = TEST_SESSION) -> None:
        self.cmd_counter = 0
        self.ctl_counter = 0
        self.session = session

    def torque(self, torques_nm: Sequence[float] = (0.0, 0.0, 0.0)) -> tuple[int, bytes]:
        data = encode_torque_command(list(torques_nm), self.cmd_counter, self.session)
        self.cmd_counter = (self.cmd_counter + 1) % 16
        return TORQUE_CMD_ID, data

    def control(self, request: ControlRequest,
                target: ControlTarget = ControlTarget.ARM_DRIVE) -> tuple[int, bytes]:
        data = encode_control(request, target, self.ctl_counter, self.session)
        self.ctl_counter = (self.ctl_counter + 1) % 16
        return CONTROL_ID, data


def reseal(data: bytes, frame_name: str) -> bytes:
    """``data`` with a valid E2E CRC for ``frame_name`` (as a sender for that frame would)."""
    body = bytearray(data)
    body[0] = e2e_crc(body, frame_spec(frame_name).data_ids[body[1] & 0x0F])
    return bytes(body)


class Client:
    """A raw host on a frame transport (python-can bus): send frames, collect decoded ones."""

    def __init__(self, bus: "can.BusABC") -> None:  # noqa: F821 - python-can only in tests
        self.bus = bus
        self.host = Host()

    def join(self, node: str = "ARM_DRIVE", timeout_s: float = 5.0) -> int:
        """Take the session the drive announces in its heartbeat (a firmware process draws
        its own): the host's commands and requests use it from now on."""
        fid = ARM_HEARTBEAT_ID if node == "ARM_DRIVE" else AGV_HEARTBEAT_ID
        self.host.session = decode_heartbeat(self.wait_for(fid, timeout_s), node).session
        return self.host.session

    def send(self, frame: tuple[int, bytes]) -> None:
        import can
        self.bus.send(can.Message(arbitration_id=frame[0], data=frame[1], is_extended_id=False))

    def collect(self, duration_s: float) -> list[tuple[float, int, bytes]]:
        """All frames received for ``duration_s``: (monotonic time, id, data)."""
        import time
        out = []
        end = time.monotonic() + duration_s
        while (left := end - time.monotonic()) > 0:
            msg = self.bus.recv(left)
            if msg is not None:
                out.append((time.monotonic(), msg.arbitration_id, bytes(msg.data)))
        return out

    def wait_for(self, frame_id: int, timeout_s: float = 5.0,
                 pred: "object" = None) -> bytes:
        """The first frame with ``frame_id`` (and ``pred(data)`` true) within the time-out."""
        import time
        end = time.monotonic() + timeout_s
        while (left := end - time.monotonic()) > 0:
            msg = self.bus.recv(left)
            if msg is not None and msg.arbitration_id == frame_id and (
                    pred is None or pred(bytes(msg.data))):  # type: ignore[operator]
                return bytes(msg.data)
        raise AssertionError(f"no frame 0x{frame_id:03X} within {timeout_s} s")

    def states(self, timeout_s: float = 5.0) -> dict[int, bytes]:
        """The next complete set of JOINT1..3_STATE frames (ids 0x111..0x113)."""
        import time
        got: dict[int, bytes] = {}
        end = time.monotonic() + timeout_s
        while len(got) < 3:
            left = end - time.monotonic()
            msg = self.bus.recv(max(left, 0.0)) if left > 0 else None
            if msg is None:
                raise AssertionError(f"incomplete joint states within {timeout_s} s: {got}")
            if 0x111 <= msg.arbitration_id <= 0x113:
                got[msg.arbitration_id] = bytes(msg.data)
        return got
