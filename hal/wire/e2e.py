"""AUTOSAR E2E profile 2 style protection: CRC-8H2F with a counter-indexed data ID.

Frame layout (checked by the generator for every DBC frame): byte 0 is the CRC, the low
nibble of byte 1 is the 4-bit alive counter. The CRC is CRC-8H2F (polynomial 0x2F, initial
value 0xFF, final XOR 0xFF, not reflected) over bytes 1..n-1 followed by one more byte,
``data_id_list[counter]``. Because every (frame, counter) pair has its own data ID, a frame
delivered under another ID fails the check (misrouting), as well as corrupt bytes. The
receiver classifies each cycle's frame (or its absence) with :class:`E2EReceiver`.

Sessions: the command frames (:data:`SESSION_FRAMES`, TORQUE_CMD and WHEEL_CMD) belong to the
session the drive armed with (a 16-bit nonce, ``hal.wire.system``). Their CRC runs over bytes
1..n-1, then the session's two bytes (low byte first), then the data ID: a command of another
session (a replayed log, a second host) fails the check as a misrouted frame does, without
the session travelling in the frame. The high nibble of byte 1 carries the session's low
nibble (``SessionTag``), so a drive can tell a command of another session from a corrupt one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from rtloop.hal.wire.layout import FrameSpec, frame_spec

CRC8H2F_POLY = 0x2F
COUNTER_MODULO = 16
SESSION_MODULO = 1 << 16
#: the frames whose CRC covers the session (the drive's commands)
SESSION_FRAMES = frozenset({"TORQUE_CMD", "WHEEL_CMD"})


def _make_table(poly: int) -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


CRC8H2F_TABLE = _make_table(CRC8H2F_POLY)


def e2e_crc(data: bytes | bytearray, data_id: int, session: int | None = None) -> int:
    """Profile 2 CRC of a frame: CRC-8H2F over ``data[1:]``, then the ``session`` (two
    bytes, low first; only for a session-bound frame), then ``data_id``.

    Byte 0 of ``data`` (the CRC slot) is ignored.
    """
    table = CRC8H2F_TABLE
    crc = 0xFF
    for byte in data[1:]:
        crc = table[crc ^ byte]
    if session is not None:
        crc = table[crc ^ (session & 0xFF)]
        crc = table[crc ^ (session >> 8)]
    return table[crc ^ data_id] ^ 0xFF


def check_session(session: int) -> int:
    """A session nonce: an int 1..65535 (0 means none); ValueError otherwise."""
    if session.__class__ is not int or not 0 < session < SESSION_MODULO:
        raise ValueError(f"session = {session!r}: must be an int in 1..65535 (the nonce "
                         "the drive announces in its heartbeat)")
    return session


def seal_session(data: bytes, spec: FrameSpec, session: int) -> bytes:
    """``data`` of a session-bound frame with its SessionTag and CRC set for ``session``."""
    body = bytearray(data)
    body[1] = (body[1] & 0x0F) | ((check_session(session) & 0x0F) << 4)
    body[0] = e2e_crc(body, spec.data_ids[body[1] & 0x0F], session)
    return bytes(body)


def session_tag(data: bytes | bytearray) -> int:
    """The SessionTag of a session-bound frame (the high nibble of byte 1)."""
    return data[1] >> 4


def next_counter(counter: int) -> int:
    """The alive counter value that follows ``counter`` (mod 16)."""
    return (counter + 1) % COUNTER_MODULO


def crc_ok(spec: FrameSpec, data: bytes | bytearray, session: int | None = None) -> bool:
    """True if ``data`` has the frame's length and a valid E2E CRC for its counter (and,
    for a session-bound frame, for ``session``)."""
    return (len(data) == spec.length
            and data[0] == e2e_crc(data, spec.data_ids[data[1] & 0x0F], session))


class E2EStatus(Enum):
    """Receiver verdict for one cycle, after AUTOSAR E2E_P02CheckStatusType."""

    INITIAL = "initial"              # first valid frame: sequence not yet checkable
    OK = "ok"                        # valid, counter advanced by exactly 1
    OK_SOME_LOST = "ok_some_lost"    # valid, counter advanced by 2..max_delta_counter
    REPEATED = "repeated"            # valid but same counter as last time: stale data
    WRONG_SEQUENCE = "wrong_sequence"  # valid but jumped too far; receiver resynchronises
    ERROR = "error"                  # wrong length or CRC (corrupt or misrouted)
    NO_NEW_DATA = "no_new_data"      # nothing received this cycle


FRESH = frozenset({E2EStatus.INITIAL, E2EStatus.OK, E2EStatus.OK_SOME_LOST})


@dataclass
class E2ECounts:
    """Running totals per status, plus frames inferred lost from counter gaps."""

    initial: int = 0
    ok: int = 0
    ok_some_lost: int = 0
    repeated: int = 0
    wrong_sequence: int = 0
    error: int = 0
    no_new_data: int = 0
    lost_frames: int = 0


class E2EReceiver:
    """Checks one frame stream: CRC with the data ID list, then the alive counter sequence.

    Args:
        data_id_list: the 16 data IDs of the stream, indexed by counter.
        max_delta_counter: largest counter step still accepted (1 = no loss tolerated),
            1..14.
        length: expected payload length in bytes; other lengths are ERROR.
        session: for a session-bound stream, the session its CRC must cover (settable:
            :attr:`session`); None for any other stream.
    Call :meth:`check` once per cycle with the frame's bytes, or None if none arrived;
    only statuses in :data:`FRESH` carry new data.
    """

    def __init__(self, data_id_list: Sequence[int], max_delta_counter: int,
                 length: int, session: int | None = None) -> None:
        ids = tuple(data_id_list)
        if len(ids) != COUNTER_MODULO or not all(isinstance(i, int) and 0 <= i <= 255
                                                 for i in ids):
            raise ValueError(f"data_id_list must be 16 integers 0..255, got {data_id_list!r}")
        if not (isinstance(max_delta_counter, int) and 1 <= max_delta_counter <= 14):
            raise ValueError(f"max_delta_counter = {max_delta_counter!r}: must be an int in "
                             "1..14 (1 tolerates no lost frame; 15 would alias 'one behind')")
        if not (isinstance(length, int) and 2 <= length <= 8):
            raise ValueError(f"length = {length!r}: must be 2..8 bytes (profile 2 needs 2)")
        self.data_id_list = ids
        self.max_delta_counter = max_delta_counter
        self.length = length
        self.session = session
        self.counts = E2ECounts()
        self.last_counter: int | None = None

    @classmethod
    def for_frame(cls, frame: str | int | FrameSpec, max_delta_counter: int,
                  session: int | None = None) -> E2EReceiver:
        """Receiver for a DBC frame (name, ID or spec), using its data IDs and length (and,
        for a session-bound frame, checking ``session``)."""
        spec = frame if isinstance(frame, FrameSpec) else frame_spec(frame)
        return cls(spec.data_ids, max_delta_counter, spec.length, session)

    def reset(self) -> None:
        """Forget the last counter: the next valid frame is INITIAL again."""
        self.last_counter = None

    def check(self, data: bytes | bytearray | None) -> E2EStatus:
        """Classify this cycle's frame; updates :attr:`counts` and :attr:`last_counter`."""
        status = self._classify(data)
        setattr(self.counts, status.value, getattr(self.counts, status.value) + 1)
        return status

    def _classify(self, data: bytes | bytearray | None) -> E2EStatus:
        if data is None:
            return E2EStatus.NO_NEW_DATA
        if len(data) != self.length:
            return E2EStatus.ERROR
        counter = data[1] & 0x0F
        if data[0] != e2e_crc(data, self.data_id_list[counter], self.session):
            return E2EStatus.ERROR
        last, self.last_counter = self.last_counter, counter
        if last is None:
            return E2EStatus.INITIAL
        delta = (counter - last) % COUNTER_MODULO
        if delta == 0:
            return E2EStatus.REPEATED
        if delta == 1:
            return E2EStatus.OK
        if delta <= self.max_delta_counter:
            self.counts.lost_frames += delta - 1
            return E2EStatus.OK_SOME_LOST
        return E2EStatus.WRONG_SEQUENCE
