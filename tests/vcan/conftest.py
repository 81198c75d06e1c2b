"""Fixtures for the vcan tests: the vcan channel, and buses that are always shut down."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

from .availability import CHANNEL, socketcan_problem, unavailable


@pytest.fixture(scope="session")
def vcan_channel() -> str:
    """Name of a working SocketCAN interface (vcan0); skip, or fail in the guest, if none."""
    problem = socketcan_problem(CHANNEL)
    if problem is not None:
        unavailable(
            f"needs SocketCAN interface {CHANNEL} ({problem}); the host kernel has no CAN, "
            "so these run in a VM: make test-vcan"
        )
    return CHANNEL


@pytest.fixture
def open_bus(vcan_channel: str) -> Iterator[Callable[..., Any]]:
    """Factory `open_bus(**kwargs)` for python-can socketcan buses, shut down after the test."""
    import can

    buses: list[Any] = []

    def factory(**kwargs: Any) -> Any:
        bus = can.Bus(interface="socketcan", channel=vcan_channel, **kwargs)
        buses.append(bus)
        return bus

    yield factory
    for bus in buses:
        bus.shutdown()
