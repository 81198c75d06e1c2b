"""The firmware as a USB-CAN adapter: the SLCAN (LAWICEL) ASCII protocol on a pseudo-terminal.

``SlcanPty()`` opens a pty; a host opens the slave side (:attr:`SlcanPty.path`, e.g.
``/dev/pts/5``) with python-can's ``slcan`` interface (pyserial underneath) exactly as it
would a real adapter, and the node's device sits behind it: frames go in and out directly,
no python-can bus on this side. Commands (each ends with CR; replies CR = ok, BEL = error)::

    Sn        bit rate, n = 0..8 (10 k .. 1 Mbit/s); only while closed
    sXXYY     BTR0/BTR1 bit timing; only while closed
    O / L     open the channel (L: listen only: the host may not transmit); BEL if open
    C         close the channel (always CR)
    tIIILDD.. standard data frame, 3 hex ID digits, DLC 0..8, 2 hex digits per byte -> z CR
    TIIIIIIIILDD..  extended data frame -> Z CR (accepted, ignored by the 11-bit device)
    rIIIL / RIIIIIIIIL  remote frames -> z / Z CR (accepted, ignored: polls never feed the
              watchdog)
    F         status flags -> F00 CR     V -> V1013 CR (hardware 10, software 13)
    N         serial number -> NRTL0 CR   Z0 -> CR (timestamps off; Z1 is refused)
    (empty)   CR (python-can sends one for "no FD data rate")
    anything else, a malformed frame, or a frame while closed -> BEL

Frames from the device go to the host as ``tIIILDD..CR`` while the channel is open (O or L)
and are dropped (counted) while it is closed. Writes never block the node: if the host
stops reading, frames beyond ``MAX_BACKLOG`` bytes are dropped and counted.
"""

from __future__ import annotations

import fcntl
import os
import select
import time
import tty
from collections import deque

from rtloop.firmware_sim.device import Frame

OK, ERROR = b"\r", b"\a"
MAX_BACKLOG = 64 * 1024
VERSION = "V1013"
SERIAL = "NRTL0"
_HEX = frozenset("0123456789abcdefABCDEF")


class SlcanPty:
    """A :class:`~firmware_sim.device.FramePort` that is an SLCAN adapter on a new pty."""

    def __init__(self) -> None:
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)             # no echo or CR/LF mangling before pyserial opens it
        flags = fcntl.fcntl(self._master, fcntl.F_GETFL)
        fcntl.fcntl(self._master, fcntl.F_SETFL, flags | os.O_NONBLOCK)
        self.path = os.ttyname(self._slave)
        self.is_open = False
        self.listen_only = False
        self.bitrate_command = "S8"
        self._line = bytearray()
        self._frames: deque[Frame] = deque()
        self._out = bytearray()
        self.commands = 0
        self.errors = 0
        self.dropped_closed = 0
        self.dropped_backlog = 0

    # -- FramePort ------------------------------------------------------------------------
    def send(self, arbitration_id: int, data: bytes) -> None:
        if not self.is_open:
            self.dropped_closed += 1
            return
        if len(self._out) > MAX_BACKLOG:
            self.dropped_backlog += 1
            return
        self._out += f"t{arbitration_id:03X}{len(data)}{data.hex().upper()}\r".encode()
        self._flush()

    def recv(self, timeout_s: float) -> Frame | None:
        end = time.monotonic() + timeout_s
        while not self._frames:
            left = end - time.monotonic()
            readable, _, _ = select.select([self._master], [], [], max(left, 0.0))
            if readable:
                self._read()
            elif left <= 0.0:
                break
        self._flush()
        return self._frames.popleft() if self._frames else None

    def close(self) -> None:
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    # -- protocol -------------------------------------------------------------------------
    def _read(self) -> None:
        try:
            chunk = os.read(self._master, 4096)
        except BlockingIOError:
            return
        for byte in chunk:
            if byte == 0x0D:
                self._reply(self._command(self._line.decode("ascii", "replace")))
                self._line.clear()
            elif byte != 0x0A:
                self._line.append(byte)

    def _command(self, line: str) -> bytes:
        """Execute one command line; returns the reply bytes."""
        self.commands += 1
        if not line:
            return OK
        head, arg = line[0], line[1:]
        if head in "tTrR":
            return self._frame(head, arg)
        if head in "OL" and not arg:
            if self.is_open:
                return ERROR
            self.is_open, self.listen_only = True, head == "L"
            return OK
        if line == "C":
            self.is_open = False
            return OK
        if head == "S" and len(arg) == 1 and arg in "012345678":
            return self._closed_only(line)
        if head == "s" and len(arg) == 4 and set(arg) <= _HEX:
            return self._closed_only(line)
        replies = {"F": b"F00\r", "V": f"{VERSION}\r".encode(), "N": f"{SERIAL}\r".encode(),
                   "Z0": OK}
        return replies.get(line, ERROR)

    def _closed_only(self, line: str) -> bytes:
        if self.is_open:
            return ERROR
        self.bitrate_command = line
        return OK

    def _frame(self, kind: str, body: str) -> bytes:
        id_len = 3 if kind in "tr" else 8
        ack = b"z\r" if kind in "tr" else b"Z\r"
        if not self.is_open or self.listen_only or len(body) < id_len + 1 \
                or not set(body[:id_len]) <= _HEX or body[id_len] not in "012345678":
            return ERROR
        frame_id, dlc = int(body[:id_len], 16), int(body[id_len])
        data_hex = body[id_len + 1:]
        if kind in "rR":
            return ack if not data_hex else ERROR
        if frame_id > (0x7FF if kind == "t" else 0x1FFFFFFF) or len(data_hex) != 2 * dlc \
                or not set(data_hex) <= _HEX:
            return ERROR
        if kind == "t":
            self._frames.append((frame_id, bytes.fromhex(data_hex)))
        return ack

    def _reply(self, reply: bytes) -> None:
        self.errors += reply == ERROR
        self._out += reply
        self._flush()

    def _flush(self) -> None:
        while self._out:
            try:
                n = os.write(self._master, self._out)
            except BlockingIOError:
                return
            del self._out[:n]
