"""Fault injection between the device and the bus: drop, delay, corrupt, repeat, silence.

Grammar of one fault (``rtloop firmware --fault SPEC``, repeatable; ``parse_fault``)::

    SPEC = KIND[:KEY=VALUE[,KEY=VALUE...]]
      drop            every=N | p=P   lose the frame
      corrupt-crc     every=N | p=P   flip bit 0 of the E2E CRC byte (receiver: ERROR)
      repeat-counter  every=N | p=P   resend with the previous frame's alive counter, CRC
                                      re-sealed (receiver: REPEATED, a stuck sender)
      delay           ms=M            hold every matching frame M ms (order is kept)
      silent          after=S         from S s on, transmit nothing at all
      drive-fault     after=S         latch a drive fault at S s: [code=NAME|N] (default
                                      DRIVE_FAULT), [channel=N] (0 = unit, 1..3 joints)
    common keys (all but silent and drive-fault):
      id=FRAME        only this frame: name (JOINT1_STATE) or ID (0x111); default: all
      dir=tx|rx       frames sent by the device (default) or received by it
      after=S         active from S s after start (default 0)
      seed=N          seed of p= (default 0); every=N hits the N-th, 2N-th, ... frame

Examples: ``corrupt-crc:every=50``, ``drop:p=0.01,seed=3,id=JOINT2_STATE``,
``drop:every=1,dir=rx,id=TORQUE_CMD,after=2`` (the host's commands stop reaching the drive
at 2 s: the watchdog trips), ``delay:ms=3``, ``silent:after=1.5``, ``drive-fault:after=2``.
"""

from __future__ import annotations

import math
import random
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from rtloop.firmware_sim.device import Frame
from rtloop.hal.wire import SESSION_FRAMES, FaultCode, e2e_crc, frame_spec

GRAMMAR = ("KIND[:KEY=VALUE,...] with KIND one of drop|corrupt-crc|repeat-counter "
           "(every=N or p=P), delay (ms=M), silent (after=S), drive-fault (after=S[,code=NAME]"
           "[,channel=N]); common keys id=FRAME, dir=tx|rx, after=S, seed=N")
RATE_KINDS = ("drop", "corrupt-crc", "repeat-counter")
KINDS = (*RATE_KINDS, "delay", "silent", "drive-fault")
_KEYS = {"drop": {"every", "p", "seed", "id", "dir", "after"},
         "corrupt-crc": {"every", "p", "seed", "id", "dir", "after"},
         "repeat-counter": {"every", "p", "seed", "id", "dir", "after"},
         "delay": {"ms", "id", "dir", "after"},
         "silent": {"after"},
         "drive-fault": {"after", "code", "channel"}}


@dataclass(frozen=True)
class FaultSpec:
    """One validated fault; build it with :func:`parse_fault` or directly (tests)."""

    kind: str
    every: int | None = None
    p: float | None = None
    seed: int = 0
    frame_id: int | None = None
    direction: str = "tx"
    after_s: float = 0.0
    delay_ms: float = 0.0
    code: FaultCode = FaultCode.DRIVE_FAULT
    channel: int = 0

    def __post_init__(self) -> None:
        bad = _problem(self)
        if bad:
            raise ValueError(f"fault {self.kind!r}: {bad}; expected {GRAMMAR}")


def _problem(s: FaultSpec) -> str | None:
    if s.kind not in KINDS:
        return f"unknown kind (valid: {', '.join(KINDS)})"
    if s.kind in RATE_KINDS:
        if (s.every is None) == (s.p is None):
            return "give exactly one of every=N or p=P"
        if s.every is not None and s.every < 1:
            return f"every={s.every} must be >= 1"
        if s.p is not None and not 0.0 <= s.p <= 1.0:
            return f"p={s.p} must be a probability in 0..1"
    if s.kind == "delay" and not (math.isfinite(s.delay_ms) and s.delay_ms > 0.0):
        return f"ms={s.delay_ms} must be > 0"
    if s.direction not in ("tx", "rx"):
        return f"dir={s.direction} must be tx or rx"
    if not (math.isfinite(s.after_s) and s.after_s >= 0.0):
        return f"after={s.after_s} must be a time >= 0 s"
    if not 0 <= s.channel <= 3:
        return f"channel={s.channel} must be 0 (unit) or a joint 1..3"
    return None


def parse_fault(text: str) -> FaultSpec:
    """Parse one ``KIND[:KEY=VALUE,...]``; ValueError names the bad part and the grammar."""
    kind, _, rest = text.strip().partition(":")
    kind = kind.strip().lower()
    if kind not in KINDS:
        raise ValueError(f"fault {text!r}: unknown kind {kind!r} (valid: {', '.join(KINDS)}); "
                         f"expected {GRAMMAR}")
    fields: dict[str, str] = {}
    for item in filter(None, (x.strip() for x in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq or not value:
            raise ValueError(f"fault {text!r}: {item!r} is not KEY=VALUE; expected {GRAMMAR}")
        if key not in _KEYS[kind]:
            raise ValueError(f"fault {text!r}: {kind} takes no key {key!r} (valid: "
                             f"{', '.join(sorted(_KEYS[kind]))}); expected {GRAMMAR}")
        if key in fields:
            raise ValueError(f"fault {text!r}: key {key!r} is given twice")
        fields[key] = value
    if kind in ("silent", "drive-fault") and "after" not in fields:
        raise ValueError(f"fault {text!r}: {kind} needs after=S; expected {GRAMMAR}")
    if kind == "delay" and "ms" not in fields:
        raise ValueError(f"fault {text!r}: delay needs ms=M; expected {GRAMMAR}")

    def num(key: str, conv: type[int] | type[float]) -> int | float | None:
        if key not in fields:
            return None
        try:
            return conv(fields[key])
        except ValueError:
            raise ValueError(f"fault {text!r}: {key}={fields[key]!r} is not "
                             f"{'an integer' if conv is int else 'a number'}") from None

    every, p, seed = num("every", int), num("p", float), num("seed", int)
    after, ms, channel = num("after", float), num("ms", float), num("channel", int)
    return FaultSpec(kind, None if every is None else int(every), p,
                     int(seed or 0), _frame_id(fields["id"], text) if "id" in fields else None,
                     fields.get("dir", "tx"), float(after or 0.0), float(ms or 0.0),
                     _code(fields.get("code", "DRIVE_FAULT"), text), int(channel or 0))


def _frame_id(value: str, text: str) -> int:
    try:
        key: str | int = int(value, 0) if value[:1].isdigit() else value.upper()
        return frame_spec(key).frame_id
    except (KeyError, ValueError):
        raise ValueError(f"fault {text!r}: id={value!r} is not a DBC frame name or ID "
                         "(e.g. JOINT1_STATE or 0x111)") from None


def _code(value: str, text: str) -> FaultCode:
    try:
        return FaultCode(int(value)) if value.isdigit() else FaultCode[value.upper()]
    except (KeyError, ValueError):
        raise ValueError(f"fault {text!r}: code={value!r} is not a FaultCode (valid: "
                         f"{', '.join(c.name for c in FaultCode)})") from None


class _Active:
    """Run-time state of one frame fault: hit counter, random stream, delay queue."""

    def __init__(self, spec: FaultSpec) -> None:
        self.spec = spec
        self.seen = 0
        self.hits = 0
        self.rng = random.Random(spec.seed)
        self.queue: deque[tuple[float, Frame]] = deque()

    def hit(self) -> bool:
        self.seen += 1
        s = self.spec
        yes = self.seen % s.every == 0 if s.every is not None else self.rng.random() < (s.p or 0)
        self.hits += yes
        return yes


class FaultInjector:
    """Applies a list of faults to the frames of one node; ``start_s`` is its t = 0.

    ``session`` gives the node's present session (its drive's), with which a repeated counter
    of a session-bound command (TORQUE_CMD, WHEEL_CMD) is resealed, as its sender would.
    """

    def __init__(self, specs: Iterable[FaultSpec], start_s: float,
                 session: Callable[[], int] | None = None) -> None:
        self.specs = tuple(specs)
        self.start_s = start_s
        self._session = session
        self._frame = [_Active(s) for s in self.specs if s.kind not in ("silent", "drive-fault")]
        self._silent = min((s.after_s for s in self.specs if s.kind == "silent"),
                           default=math.inf)
        self._device = [s for s in self.specs if s.kind == "drive-fault"]
        self._last_counter: dict[tuple[str, int], int] = {}
        self.silenced = 0

    def __bool__(self) -> bool:
        return bool(self.specs)

    def apply(self, direction: str, frames: Iterable[Frame], now_s: float) -> list[Frame]:
        """The frames that pass, in order, after the faults of ``direction`` (tx or rx).

        Frames held by a delay come out of a later call once due (call with ``[]`` to
        release them).
        """
        t = now_s - self.start_s
        if direction == "tx" and t >= self._silent:
            out = list(frames)
            self.silenced += len(out)
            return []
        out = []
        for frame in frames:
            passed = self._through(direction, frame, t)
            if passed is not None:
                out.append(passed)
        for fault in self._frame:
            if fault.spec.direction == direction and fault.queue:
                out = self._release(fault, t) + out
        return out

    def _through(self, direction: str, frame: Frame, t: float) -> Frame | None:
        frame_id, data = frame
        for fault in self._frame:
            s = fault.spec
            if s.direction != direction or t < s.after_s or (
                    s.frame_id is not None and s.frame_id != frame_id):
                continue
            if s.kind == "delay":
                fault.hits += 1
                fault.queue.append((t + s.delay_ms / 1000.0, (frame_id, data)))
                return None
            if not fault.hit():
                continue
            if s.kind == "drop":
                return None
            if s.kind == "corrupt-crc":
                data = bytes([data[0] ^ 0x01]) + data[1:]
            else:
                data = self._repeat(direction, frame_id, data)
        if len(data) > 1:   # frames without an E2E header (CANopen SYNC, boot-up) have none
            self._last_counter[(direction, frame_id)] = data[1] & 0x0F
        return frame_id, data

    def _repeat(self, direction: str, frame_id: int, data: bytes) -> bytes:
        last = self._last_counter.get((direction, frame_id))
        if last is None:
            return data
        body = bytearray(data)
        body[1] = (body[1] & 0xF0) | last
        spec = frame_spec(frame_id)
        session = (self._session() if self._session is not None
                   and spec.name in SESSION_FRAMES else None)
        body[0] = e2e_crc(body, spec.data_ids[last], session)
        return bytes(body)

    @staticmethod
    def _release(fault: _Active, t: float) -> list[Frame]:
        due = []
        while fault.queue and fault.queue[0][0] <= t:
            due.append(fault.queue.popleft()[1])
        return due

    def next_release_s(self) -> float:
        """Monotonic time the next delayed frame is due (inf if none)."""
        due = [f.queue[0][0] for f in self._frame if f.queue]
        return self.start_s + min(due) if due else math.inf

    def device_faults(self, now_s: float) -> list[FaultSpec]:
        """The drive-fault entries that fall due at ``now_s`` (each returned once)."""
        t = now_s - self.start_s
        due = [s for s in self._device if t >= s.after_s]
        self._device = [s for s in self._device if t < s.after_s]
        return due

    def counts(self) -> dict[str, int]:
        """Frames hit per fault, keyed by the fault's text form; plus silenced frames."""
        out: dict[str, int] = {}
        for f in self._frame:
            key = f"{f.spec.kind}[{f.spec.direction}]"
            out[key] = out.get(key, 0) + f.hits
        if self._silent != math.inf:
            out["silent"] = self.silenced
        return out
