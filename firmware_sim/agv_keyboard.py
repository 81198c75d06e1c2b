"""The vehicle keyboard: agv.console's line protocol served over a serial port or a stream.

``SerialKeyboard(url)`` opens a pyserial port (a device path, a pty, or any
``serial_for_url`` URL such as ``loop://``) with a zero read timeout; ``poll()`` reads
what has arrived, answers every complete line and returns the replies. ``StreamKeyboard``
does the same for a text stream (stdin) read by a background thread, so the control loop
never blocks on the keyboard.
"""

from __future__ import annotations

import queue
import threading
from typing import TextIO

import serial

from rtloop.agv.console import Vehicle, handle_line


class SerialKeyboard:
    def __init__(self, url: str, vehicle: Vehicle, baudrate: int = 9600) -> None:
        self.port = serial.serial_for_url(url, baudrate=baudrate, timeout=0)
        self.vehicle = vehicle
        self._buf = b""

    def poll(self) -> list[str]:
        data = self.port.read(self.port.in_waiting or 1)
        if not data:
            return []
        self._buf += data
        replies: list[str] = []
        while b"\n" in self._buf:
            raw, self._buf = self._buf.split(b"\n", 1)
            reply = handle_line(self.vehicle, raw.decode("ascii", "replace"))
            self.port.write(reply.encode("ascii", "replace") + b"\r\n")
            replies.append(reply)
        return replies

    def close(self) -> None:
        self.port.close()


class StreamKeyboard:
    def __init__(self, stream: TextIO, out: TextIO, vehicle: Vehicle) -> None:
        self.vehicle, self.out = vehicle, out
        self._lines: queue.Queue[str] = queue.Queue()
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream: TextIO) -> None:
        for line in stream:
            self._lines.put(line)

    def poll(self) -> list[str]:
        replies: list[str] = []
        while True:
            try:
                line = self._lines.get_nowait()
            except queue.Empty:
                return replies
            reply = handle_line(self.vehicle, line)
            self.out.write(reply + "\n")
            self.out.flush()
            replies.append(reply)
