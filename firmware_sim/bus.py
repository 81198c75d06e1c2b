"""The node's python-can transport, chosen by URL (the only module here importing ``can``).

Grammar::

    socketcan://CHANNEL     Linux SocketCAN, e.g. socketcan://vcan0, socketcan://can0
    virtual://NAME          python-can's in-process virtual bus (threads of one process)

For an SLCAN adapter the firmware is the adapter: see ``firmware_sim.slcan_pty``.
"""

from __future__ import annotations

from dataclasses import dataclass
from urllib.parse import urlsplit

import can

from rtloop.firmware_sim.device import Frame

GRAMMAR = "socketcan://CHANNEL (e.g. socketcan://vcan0) or virtual://NAME"
INTERFACES = {"socketcan": "socketcan", "virtual": "virtual"}


@dataclass(frozen=True)
class BusUrl:
    """A parsed ``--bus`` URL: python-can interface name and channel."""

    interface: str
    channel: str


def parse_bus_url(url: str) -> BusUrl:
    """Split and check a bus URL; ValueError names the URL and restates the grammar."""
    if not isinstance(url, str) or "://" not in url:
        raise ValueError(f"bus URL {url!r} is malformed: expected {GRAMMAR}")
    parts = urlsplit(url)
    scheme = parts.scheme.lower()
    if scheme not in INTERFACES:
        raise ValueError(f"bus URL {url!r}: unknown scheme {scheme!r}; expected {GRAMMAR}")
    channel = parts.netloc + parts.path
    if not channel or parts.query or parts.fragment:
        raise ValueError(f"bus URL {url!r}: expected {GRAMMAR} (a channel, no options)")
    return BusUrl(INTERFACES[scheme], channel)


class CanPort:
    """:class:`~firmware_sim.device.FramePort` over a python-can bus (owned: closed here).

    A transmit buffer overflow (``can.CanOperationError``, e.g. ENOBUFS) loses the frame
    and is counted in :attr:`tx_errors`, as a drive's full mailbox would.
    """

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        self.tx_errors = 0
        self.rx_ignored = 0

    @classmethod
    def open(cls, url: str | BusUrl) -> CanPort:
        u = parse_bus_url(url) if isinstance(url, str) else url
        try:
            return cls(can.Bus(interface=u.interface, channel=u.channel))
        except (OSError, can.CanError) as exc:
            raise ConnectionError(
                f"bus {u.interface}://{u.channel}: cannot open channel {u.channel!r} ({exc}); "
                "is the interface up (ip link set up vcan0)? A kernel without CAN gives "
                "errno 97: use --slcan-pty, or the VM of make test-vcan") from exc

    def send(self, arbitration_id: int, data: bytes) -> None:
        msg = can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False)
        try:
            self.bus.send(msg, timeout=0.0)
        except can.CanOperationError:
            self.tx_errors += 1

    def recv(self, timeout_s: float) -> Frame | None:
        msg = self.bus.recv(timeout_s)
        while msg is not None:
            if not (msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame
                    or msg.is_fd):
                return msg.arbitration_id, bytes(msg.data)
            self.rx_ignored += 1         # remote (polls), extended and error frames
            msg = self.bus.recv(0.0)
        return None

    def close(self) -> None:
        self.bus.shutdown()
