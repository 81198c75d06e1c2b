"""Is real SocketCAN here? One place decides, so every vcan test skips (or fails) the same way.

On the host (no CAN in its kernel) a missing interface skips the test with the reason. Inside
the guest, tests/vcan/guest.sh sets RTLOOP_VCAN_REQUIRED=1, and a missing interface or tool
fails the test instead: a skip there would hide a broken harness.
"""

from __future__ import annotations

import os
import socket
from typing import NoReturn

import pytest

REQUIRED = os.environ.get("RTLOOP_VCAN_REQUIRED") == "1"
CHANNEL = os.environ.get("RTLOOP_VCAN_CHANNEL", "vcan0")


def socketcan_problem(channel: str) -> str | None:
    """Why a raw CAN socket cannot be bound to `channel`, or None if it can."""
    try:
        with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as sock:
            sock.bind((channel,))
    except (OSError, AttributeError) as error:
        return f"{type(error).__name__}: {error}"
    return None


def unavailable(message: str) -> NoReturn:
    """Skip the current test with `message`, or fail it when running in the guest."""
    if REQUIRED:
        pytest.fail(message, pytrace=False)
    pytest.skip(message)
