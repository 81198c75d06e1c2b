"""What a simulated bus device is, and what the node needs from a frame transport.

A :class:`Device` is the firmware of one CAN node (the arm drive, later the AGV base): it
takes frames in, advances its physics one fixed step at a time and puts frames out. It does
no I/O and knows no clock: every call gets ``now_s`` (the node's monotonic time) so the
watchdog, heartbeats and fault timers are testable without a bus. :class:`FramePort` is the
transport the node drives (a python-can bus, or the SLCAN pseudo-terminal).

Frames are ``(arbitration_id, data)`` pairs: 11-bit IDs, classic CAN data frames only.
"""

from __future__ import annotations

from typing import Protocol

from rtloop.hal.wire import next_counter

Frame = tuple[int, bytes]


class Device(Protocol):
    """One simulated CAN node: frames in -> effect; step(dt); frames out.

    Per paced period the node calls, in this order: :meth:`on_frame` for every frame
    received since the last period, :meth:`housekeeping` (watchdog, heartbeats, faults),
    :meth:`cyclic_frames` (the states sampled now) and :meth:`step` (physics over the next
    period with the outputs held). In lockstep mode each frame for which :meth:`on_frame`
    returns True (a fresh cyclic command) triggers one ``step`` then ``cyclic_frames``.
    """

    name: str

    @property
    def rx_ids(self) -> frozenset[int]:
        """The frame IDs this node takes (a CANopen node's change when the host remaps)."""
        ...

    @property
    def state(self) -> int:
        """The node state (a DBC NodeState), as the heartbeat reports it."""
        ...

    def on_frame(self, arbitration_id: int, data: bytes, now_s: float) -> bool:
        """Take one received frame; True if it was a fresh (E2E-valid) cyclic command."""
        ...

    def housekeeping(self, now_s: float) -> list[Frame]:
        """Timers (watchdog, heartbeat, faults); returns the frames due now."""
        ...

    def step(self, dt_s: float, now_s: float) -> None:
        """Advance the physics by ``dt_s`` with the outputs the firmware holds at ``now_s``."""
        ...

    def cyclic_frames(self) -> list[Frame]:
        """The cyclic state frames, sampled from the physics as it is now."""
        ...

    def raise_fault(self, code: int, channel: int, now_s: float) -> None:
        """Latch a device fault (fault injection: a power stage fault, for example)."""
        ...

    def shutdown(self, now_s: float) -> list[Frame]:
        """Outputs off (zero torque, wheels stopped); returns the last frames to send."""
        ...


class FramePort(Protocol):
    """A frame transport as the node sees it (python-can bus or SLCAN pty)."""

    def send(self, arbitration_id: int, data: bytes) -> None:
        """Queue one data frame for transmission; never blocks for long."""
        ...

    def recv(self, timeout_s: float) -> Frame | None:
        """The next received standard data frame, or None after ``timeout_s`` (0 = poll)."""
        ...

    def close(self) -> None:
        ...


class TxCounters:
    """The E2E alive counter of each transmitted frame ID (starts at 0, +1 mod 16)."""

    def __init__(self) -> None:
        self._next: dict[int, int] = {}

    def take(self, frame_id: int) -> int:
        counter = self._next.get(frame_id, 0)
        self._next[frame_id] = next_counter(counter)
        return counter
