"""AGV frames: wheel speed command, the four reading heads, wheel odometry and range sensor.

Wire scales (from the DBC): wheel speeds int16 at 0.001 m/s (+-32.767 m/s); head levels one
bit each; sync edge counters and wheel ticks are free-running unsigned counters (mod 256 and
mod 65536) that the host differences with :func:`edge_delta` / :func:`tick_delta`.

Reading heads: each head reports the guide-path, code-track and sync-track levels sampled
at the frame instant, plus ``code_latched``, the code level the drive sampled at that head's
most recent sync edge. The sync track clocks the code readings, so the latch (done in the
drive at the edge, not at the 1 kHz frame instant) gives the mid-cell code bit even when
the edge falls between frames. ``sync_edges`` lets the host see how many edges happened:
a delta of 1 per new latch is a complete serial read; a delta above 1 means code bits were
missed (at 1 kHz this needs more than one cell per ms: 10 m/s at 1 cm cells).

Range sensor: ``Distance`` in mm (uint16, 0.001 m, 0..65.535 m) to the nearest obstacle ahead,
capped at the sensor's reach; ``Valid`` = 0 when the sensor has no reading (decoded as None).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

# The head-sample type and the edge modulo are declared once, in agv.heads; re-exported here.
from rtloop.agv.heads import EDGE_MODULO as EDGE_MODULO
from rtloop.agv.heads import HeadSample
from rtloop.agv.heads import edge_delta as edge_delta
from rtloop.hal.wire.codec import CODECS, raw_counter
from rtloop.hal.wire.e2e import seal_session
from rtloop.hal.wire.layout import FRAMES, require_signals

N_HEADS = 4
TICK_MODULO = 65536
_HEAD_FIELDS = ("Guide", "Code", "Sync", "CodeLatched")
_LEVEL_TYPES = (int, bool)  # a level is 0/1; bools (False/True) are accepted as such

_WHEEL = require_signals(FRAMES["WHEEL_CMD"], ("CRC", "Counter", "SessionTag", "LeftSpeed",
                                                    "RightSpeed"))
_HEADS = require_signals(FRAMES["READING_HEADS"], (
    "CRC", "Counter",
    *(f"Head{h}{f}" for h in range(1, N_HEADS + 1) for f in _HEAD_FIELDS),
    *(f"Head{h}SyncEdges" for h in range(1, N_HEADS + 1))))
_ODO = require_signals(FRAMES["WHEEL_ODOMETRY"], ("CRC", "Counter", "LeftTicks", "RightTicks",
                                                   "CmdCounter", "CmdAge"))
#: CmdAge of a sample taken 15 or more samples after its command, or before any command
_AGE_UNKNOWN = 15
_RANGE = require_signals(FRAMES["RANGE_SENSOR"], ("CRC", "Counter", "Valid", "Distance"))
_SPEED_SCALE = _WHEEL.signals[3].scale
_DISTANCE_SCALE = _RANGE.signals[3].scale


@dataclass(frozen=True, slots=True)
class WheelCommand:
    """Decoded wheel surface speed command (m/s), alive counter and SessionTag."""

    left_speed_m_s: float
    right_speed_m_s: float
    counter: int
    session_tag: int = 0


#: Deprecated spelling of :class:`rtloop.agv.heads.HeadSample` (the one head-sample type).
HeadReading = HeadSample


@dataclass(frozen=True, slots=True)
class ReadingHeads:
    """Decoded READING_HEADS frame: the four heads in order 1..4 and the alive counter."""

    heads: tuple[HeadSample, ...]
    counter: int


@dataclass(frozen=True, slots=True)
class WheelOdometry:
    """Decoded free-running wheel encoder tick counters (mod 65536), alive counter, and the
    command the sample follows (its counter, and the samples since: 15 = none or 15+)."""

    left_ticks: int
    right_ticks: int
    counter: int
    cmd_counter: int = 0
    cmd_age: int = _AGE_UNKNOWN


@dataclass(frozen=True, slots=True)
class RangeReading:
    """Decoded RANGE_SENSOR frame: distance ahead in m (None = no reading) and counter."""

    distance_m: float | None
    counter: int


def encode_wheel_command(left_speed_m_s: float, right_speed_m_s: float, counter: int,
                         session: int) -> bytes:
    """WHEEL_CMD payload in ``session`` (its tag and CRC, ``hal.wire.e2e``); strict: speeds
    outside +-32.767 m/s raise ValueError."""
    codec = CODECS["WHEEL_CMD"]
    return seal_session(codec.pack([0, raw_counter(_WHEEL, counter), 0,
                                    codec.to_raw(3, left_speed_m_s),
                                    codec.to_raw(4, right_speed_m_s)]), _WHEEL, session)


def decode_wheel_command(data: bytes | bytearray) -> WheelCommand:
    """Wheel speeds (m/s), counter and SessionTag of a WHEEL_CMD payload (no E2E check)."""
    _, counter, tag, left, right = CODECS["WHEEL_CMD"].unpack(data)
    return WheelCommand(left * _SPEED_SCALE, right * _SPEED_SCALE, counter, tag)


def encode_reading_heads(heads: Sequence[HeadSample], counter: int) -> bytes:
    """READING_HEADS payload for exactly four heads; strict: a level that is not 0/1 (or a
    bool) or a sync edge count outside 0..255 raises ValueError naming the signal."""
    if len(heads) != N_HEADS:
        raise ValueError(f"READING_HEADS: got {len(heads)} heads, expected {N_HEADS}")
    raw = [0, raw_counter(_HEADS, counter)]
    for k, h in enumerate(heads):
        for field, level in zip(_HEAD_FIELDS, h[:4]):
            if level.__class__ not in _LEVEL_TYPES or level not in (0, 1):
                raise ValueError(f"READING_HEADS.Head{k + 1}{field} = {level!r}: "
                                 "expected 0 or 1")
            raw.append(int(level))
    codec = CODECS["READING_HEADS"]
    for k, h in enumerate(heads):
        if h.sync_edges.__class__ is not int:
            raise ValueError(f"READING_HEADS.Head{k + 1}SyncEdges = {h.sync_edges!r}: "
                             "must be an int")
        raw.append(codec.to_raw(2 + 4 * N_HEADS + k, h.sync_edges))
    return codec.pack(raw)


def decode_reading_heads(data: bytes | bytearray) -> ReadingHeads:
    """The four head samples (levels 0/1 as ints) and counter of a READING_HEADS payload
    (no E2E check)."""
    raw = CODECS["READING_HEADS"].unpack(data)
    edges = raw[2 + 4 * N_HEADS:]
    heads = tuple(HeadSample(raw[2 + 4 * k], raw[3 + 4 * k], raw[4 + 4 * k], raw[5 + 4 * k],
                             edges[k]) for k in range(N_HEADS))
    return ReadingHeads(heads, raw[1])


def encode_wheel_odometry(left_ticks: int, right_ticks: int, counter: int,
                          cmd_counter: int = 0, cmd_age: int = _AGE_UNKNOWN) -> bytes:
    """WHEEL_ODOMETRY payload; ticks must already be wrapped to 0..65535 (:func:`wrap_ticks`);
    ``cmd_counter``, ``cmd_age``: the newest fresh WHEEL_CMD and the samples since it came."""
    sigs = _ODO.signals
    for sig, ticks in zip(sigs[2:], (left_ticks, right_ticks)):
        if isinstance(ticks, bool) or not isinstance(ticks, int):
            raise ValueError(f"WHEEL_ODOMETRY.{sig.name} = {ticks!r}: must be an int")
    codec = CODECS["WHEEL_ODOMETRY"]
    return codec.pack([0, raw_counter(_ODO, counter), codec.to_raw(2, left_ticks),
                       codec.to_raw(3, right_ticks), raw_counter(_ODO, cmd_counter),
                       min(max(int(cmd_age), 0), _AGE_UNKNOWN)])


def decode_wheel_odometry(data: bytes | bytearray) -> WheelOdometry:
    """Tick counters and counter of a WHEEL_ODOMETRY payload (no E2E check)."""
    _, counter, left, right, cmd_counter, cmd_age = CODECS["WHEEL_ODOMETRY"].unpack(data)
    return WheelOdometry(left, right, counter, cmd_counter, cmd_age)


def encode_range_sensor(distance_m: float | None, counter: int) -> bytes:
    """RANGE_SENSOR payload; None sends Valid = 0 (no reading); strict: a distance outside
    0..65.535 m (or NaN) raises ValueError."""
    codec = CODECS["RANGE_SENSOR"]
    if distance_m is None:
        return codec.pack([0, raw_counter(_RANGE, counter), 0, 0])
    return codec.pack([0, raw_counter(_RANGE, counter), 1, codec.to_raw(3, distance_m)])


def decode_range_sensor(data: bytes | bytearray) -> RangeReading:
    """Distance (m, None when Valid = 0) and counter of a RANGE_SENSOR payload (no E2E)."""
    _, counter, valid, distance = CODECS["RANGE_SENSOR"].unpack(data)
    return RangeReading(distance * _DISTANCE_SCALE if valid else None, counter)


def wrap_ticks(ticks: int) -> int:
    """A running tick count reduced mod 65536, as the drive puts it on the wire."""
    return ticks % TICK_MODULO


def tick_delta(previous: int, current: int) -> int:
    """Signed tick change between two odometry frames, assuming |change| < 32768."""
    return (current - previous + TICK_MODULO // 2) % TICK_MODULO - TICK_MODULO // 2
