"""A ``canopen.Network`` driven by the firmware node's loop instead of a python-can bus.

python-canopen's device side (``LocalNode``: SDO server, NMT slave, EMCY producer) talks to a
``Network``: received frames go in through :meth:`canopen.Network.notify`, frames out through
``send_message`` and ``send_periodic`` (the heartbeat). Here the frames out are queued in
:attr:`LoopNetwork.outbox` for the node's loop to send through its port (SLCAN pty or
python-can bus, with the fault injection in between), and the periodic tasks are timers the
loop fires (:meth:`LoopNetwork.due`): no thread, no bus object, so the drive is as
deterministic as the rest of ``firmware_sim`` and works behind any
:class:`~firmware_sim.device.FramePort`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import canopen

from rtloop.firmware_sim.device import Frame


class LoopTask:
    """A periodic frame (the heartbeat) sent by :meth:`LoopNetwork.due`; as canopen's task."""

    def __init__(self, cob_id: int, data: bytes, period_s: float, start_s: float) -> None:
        self.cob_id = cob_id
        self.data = data
        self.period_s = period_s
        self.next_s = start_s          # CiA 301: the first heartbeat goes out at once
        self.stopped = False

    def stop(self) -> None:
        self.stopped = True

    def update(self, data: bytes | bytearray | list[int]) -> None:
        self.data = bytes(data)


class LoopNetwork(canopen.Network):
    """The drives' side of the bus, pumped by the firmware loop (see the module doc)."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        super().__init__(bus=None)
        self.clock = clock
        self.outbox: list[Frame] = []
        self.tasks: list[LoopTask] = []

    def send_message(self, can_id: int, data: Any, remote: bool = False) -> None:
        if not remote:               # a device never polls; remote frames are not ours
            self.outbox.append((can_id, bytes(data)))

    def send_periodic(self, can_id: int, data: Any, period: float,  # type: ignore[override]
                      remote: bool = False) -> LoopTask:  # a task the loop pumps, not a thread
        task = LoopTask(can_id, bytes(data or b""), period, self.clock())
        self.tasks.append(task)
        return task

    def due(self, now_s: float) -> list[Frame]:
        """The queued frames and every periodic frame due at ``now_s``; empties the queue."""
        self.tasks = [t for t in self.tasks if not t.stopped]
        for t in self.tasks:
            if now_s >= t.next_s:
                self.outbox.append((t.cob_id, t.data))
                # no burst after a stall: the next one is a period from now
                t.next_s = max(t.next_s + t.period_s, now_s)
        out, self.outbox = self.outbox, []
        return out

    def receive(self, can_id: int, data: bytes, now_s: float) -> None:
        """Hand one received frame to the subscribed services (SDO server, NMT, ours)."""
        self.notify(can_id, bytearray(data), now_s)
