"""The python-can side of the CAN backend: open the bus, send, receive, log every frame.

With ``hal.can_backend`` the only module that imports ``can``. A :class:`CanLink` turns
python-can's failures into :class:`hal.can_faults.CanFaultError` / ``CanLinkError`` with a
:class:`FaultKind`, and error frames into faults too (``check_error_frame``).

Logging: with ``log=PATH.log`` every frame sent and received goes to a candump ``.log`` file
through python-can's ``CanutilsLogWriter``, so ``cantools decode``, ``python -m can.player``
and can-utils' ``canplayer``/``log2asc`` read it. The control thread only puts the frame on a
queue; a writer thread formats and writes it, and ``close()`` drains the queue and closes the
file (the log is flushed on every path out, including faults). Log time stamps are wall-clock
epoch seconds (python-can's receive stamps; ``time.time()`` for frames sent), as candump
writes them; control time stamps never come from python-can (see ``hal.can_backend``).
"""

from __future__ import annotations

import errno
import queue
import select
import threading
import time
from pathlib import Path

import can

from hal.can_faults import FaultKind, can_error, describe_error_frame
from hal.can_settings import CanSettings

#: how long send() may wait for room in a serial adapter's output buffer, s; SocketCAN and
#: the virtual bus never wait ("Transmit buffer full" at once, reported as TX_BUFFER_FULL)
SERIAL_SEND_TIMEOUT_S = 0.01


class FrameLog:
    """Candump ``.log`` writer fed through a queue by the control thread."""

    def __init__(self, path: Path, channel: str) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._writer = can.CanutilsLogWriter(str(path), channel=channel)
        self._queue: queue.SimpleQueue[can.Message | threading.Event | None] = \
            queue.SimpleQueue()
        self._thread = threading.Thread(target=self._drain, name="can-log", daemon=True)
        self._thread.start()
        self.frames = 0

    def put(self, msg: can.Message) -> None:
        self._queue.put(msg)

    def _drain(self) -> None:
        write = self._writer.on_message_received
        while (item := self._queue.get()) is not None:
            if isinstance(item, threading.Event):
                self._writer.file.flush()
                item.set()
                continue
            write(item)
            self.frames += 1

    def flush(self, timeout_s: float = 1.0) -> None:
        """Wait until every frame queued so far is written and the file flushed."""
        if self._thread.is_alive():
            done = threading.Event()
            self._queue.put(done)
            done.wait(timeout_s)

    def close(self) -> None:
        """Write what is queued, then close the file; idempotent."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
            self._writer.stop()


class CanLink:
    """One python-can bus for ``settings`` plus the optional frame log."""

    def __init__(self, settings: CanSettings, description: str) -> None:
        self.settings = settings
        self.description = description
        self.bus: can.BusABC | None = None
        self.log: FrameLog | None = None
        self._fd: int | None = None
        self._send_timeout: float | None = (SERIAL_SEND_TIMEOUT_S if settings.scheme == "slcan"
                                            else None)

    # --- lifecycle -------------------------------------------------------------------
    def open(self) -> None:
        s = self.settings
        kwargs: dict[str, object] = {"interface": s.scheme, "channel": s.channel}
        if s.scheme == "slcan":
            # timeout=0: python-can's serial reads never block; recv() waits in select()
            # instead (with its default 1 ms read timeout every poll of an empty port costs
            # 1 ms, which is the whole cycle at 1 kHz)
            kwargs.update(bitrate=s.bitrate, tty_baudrate=s.tty_baudrate,
                          sleep_after_open=s.open_delay_s, timeout=0)
        else:
            kwargs["receive_own_messages"] = s.receive_own
        try:
            self.bus = can.Bus(**kwargs)
        except (can.CanError, OSError, ValueError) as exc:
            raise can_error(self.description, FaultKind.OPEN_FAILED,
                            f"cannot open the bus: {exc}") from exc
        self._fd = self.bus.fileno() if s.scheme == "slcan" else None
        if s.log_path is not None:
            channel = s.channel if s.scheme != "slcan" else "slcan0"
            self.log = FrameLog(s.log_path, channel)

    def close(self) -> None:
        """Shut the bus down and flush the log; safe to call more than once."""
        bus, self.bus = self.bus, None
        try:
            if bus is not None:
                bus.shutdown()
        finally:
            if self.log is not None:
                self.log.close()

    # --- I/O -------------------------------------------------------------------------
    def send(self, frame_id: int, data: bytes) -> None:
        """Send one standard data frame; never waits on SocketCAN or virtual."""
        bus = self.bus
        assert bus is not None
        msg = can.Message(arbitration_id=frame_id, data=data, is_extended_id=False,
                          timestamp=time.time(), is_rx=False)
        try:
            bus.send(msg, self._send_timeout)
        except (can.CanError, OSError) as exc:
            raise can_error(self.description, _send_fault_kind(exc),
                            f"send of frame 0x{frame_id:03X} failed: {exc}") from exc
        finally:
            if self.log is not None:
                self.log.put(msg)

    def recv(self, timeout_s: float) -> can.Message | None:
        """The next frame within ``timeout_s`` (0 = only what is queued), or None."""
        bus = self.bus
        assert bus is not None
        try:
            if self._fd is not None:
                msg = bus.recv(0.0)
                if msg is None and timeout_s > 0.0:
                    if not select.select((self._fd,), (), (), timeout_s)[0]:
                        return None
                    msg = bus.recv(0.0)
            else:
                msg = bus.recv(timeout_s)
        except (can.CanError, OSError, ValueError) as exc:
            raise can_error(self.description, FaultKind.RX_FAILED,
                            f"receive failed: {type(exc).__name__}: {exc}") from exc
        if msg is not None and self.log is not None:
            self.log.put(msg)
        return msg

    def check_bus_state(self) -> None:
        """Raise BUS_OFF if the interface reports the bus-off (ERROR) state."""
        bus = self.bus
        if bus is not None and bus.state is can.BusState.ERROR:
            raise can_error(self.description, FaultKind.BUS_OFF,
                            "the interface reports the bus-off (ERROR) state")

    def check_error_frame(self, msg: can.Message) -> None:
        """Raise ERROR_FRAME or BUS_OFF for an error frame; return for any other frame."""
        if msg.is_error_frame:
            kind, detail = describe_error_frame(msg.arbitration_id, bytes(msg.data))
            raise can_error(self.description, kind, detail)


def _send_fault_kind(exc: BaseException) -> FaultKind:
    if isinstance(exc, OSError) and exc.errno == errno.ENOBUFS:
        return FaultKind.TX_BUFFER_FULL
    text = str(exc).lower()
    if "buffer full" in text or "no buffer space" in text:
        return FaultKind.TX_BUFFER_FULL
    return FaultKind.TX_FAILED
