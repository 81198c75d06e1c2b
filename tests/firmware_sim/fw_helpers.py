"""Host-side frame builders for the firmware tests (what a controller would send)."""

from __future__ import annotations

from collections.abc import Sequence

from hal.wire import (
    CONTROL_ID,
    TORQUE_CMD_ID,
    ControlRequest,
    ControlTarget,
    e2e_crc,
    encode_control,
    encode_torque_command,
    frame_spec,
)


class Host:
    """Counters of a well-behaved host: each frame it sends advances its own counter."""

    def __init__(self) -> None:
        self.cmd_counter = 0
        self.ctl_counter = 0

    def torque(self, torques_nm: Sequence[float] = (0.0, 0.0, 0.0)) -> tuple[int, bytes]:
        data = encode_torque_command(list(torques_nm), self.cmd_counter)
        self.cmd_counter = (self.cmd_counter + 1) % 16
        return TORQUE_CMD_ID, data

    def control(self, request: ControlRequest,
                target: ControlTarget = ControlTarget.ARM_DRIVE) -> tuple[int, bytes]:
        data = encode_control(request, target, self.ctl_counter)
        self.ctl_counter = (self.ctl_counter + 1) % 16
        return CONTROL_ID, data


def reseal(data: bytes, frame_name: str) -> bytes:
    """``data`` with a valid E2E CRC for ``frame_name`` (as a sender for that frame would)."""
    body = bytearray(data)
    body[0] = e2e_crc(body, frame_spec(frame_name).data_ids[body[1] & 0x0F])
    return bytes(body)
