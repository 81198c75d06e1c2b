"""System frames: heartbeats (both directions), the enable/arm/e-stop request, fault reports.

Every one carries a 16-bit ``Session``. A drive announces a fresh nonce in its heartbeat
each time it enters IDLE; ARM names it, the other requests (DISABLE, ENABLE, CLEAR_FAULT)
name the drive's present session, and the drive takes no request of another session except
ESTOP. Its fault reports carry the session too, so an operator tool can clear a fault
without waiting for a heartbeat. The host's heartbeat names the session it holds (0 =
none). The session inside the command frames' CRC is ``hal.wire.e2e``'s.

Node states, requests and fault codes are the DBC value tables, generated as IntEnums
(:class:`NodeState`, :class:`ControlRequest`, :class:`ControlTarget`, :class:`FaultCode`).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from rtloop.hal.wire._dbc_table import ControlRequest, ControlTarget, FaultCode, NodeState
from rtloop.hal.wire.codec import CODECS, raw_counter
from rtloop.hal.wire.e2e import SESSION_FRAMES, crc_ok
from rtloop.hal.wire.layout import FRAMES, FRAMES_BY_ID, FrameSpec, require_signals

HEARTBEAT_FRAMES = {"HOST": "HOST_HEARTBEAT", "ARM_DRIVE": "ARM_HEARTBEAT",
                    "AGV_DRIVE": "AGV_HEARTBEAT"}
FAULT_FRAMES = {"ARM_DRIVE": "ARM_FAULT", "AGV_DRIVE": "AGV_FAULT"}
for _name in HEARTBEAT_FRAMES.values():
    require_signals(FRAMES[_name], ("CRC", "Counter", "State", "Session"))
for _name in FAULT_FRAMES.values():
    require_signals(FRAMES[_name], ("CRC", "Counter", "Active", "Channel", "FaultCode",
                                    "Session"))
_CONTROL = require_signals(FRAMES["CONTROL"], ("CRC", "Counter", "Target", "Request",
                                               "Session"))
MAX_FAULT_CHANNEL = FRAMES["ARM_FAULT"].signal("Channel").raw_max


@dataclass(frozen=True, slots=True)
class Heartbeat:
    """Decoded heartbeat: which node sent it, its state, the alive counter and the session
    (a drive's: the nonce it arms with, or its armed session; the host's: 0 = none)."""

    node: str
    state: NodeState
    counter: int
    session: int = 0


@dataclass(frozen=True, slots=True)
class ControlCommand:
    """Decoded enable/arm/e-stop request, the device(s) it addresses and its session."""

    request: ControlRequest
    target: ControlTarget
    counter: int
    session: int = 0


@dataclass(frozen=True, slots=True)
class FaultReport:
    """Decoded fault frame: code, latched (active) or cleared, channel (0 = whole unit)."""

    node: str
    code: FaultCode
    active: bool
    channel: int
    counter: int
    session: int = 0


def _frame_for(table: dict[str, str], node: str, what: str) -> FrameSpec:
    if node not in table:
        raise ValueError(f"node = {node!r}: {what} frames exist for {sorted(table)}")
    return FRAMES[table[node]]


def _enum(enum: type[NodeState] | type[ControlRequest] | type[ControlTarget] | type[FaultCode],
          value: int, where: str) -> int:
    try:
        return int(enum(value))
    except ValueError:
        raise ValueError(f"{where} = {value!r}: not a {enum.__name__}; valid: "
                         f"{', '.join(f'{m.name}={m.value}' for m in enum)}") from None


def _session(value: int, where: str) -> int:
    if value.__class__ is not int or not 0 <= value <= 0xFFFF:
        raise ValueError(f"{where} = {value!r}: must be an int in 0..65535")
    return value


def encode_heartbeat(node: str, state: NodeState, counter: int, session: int = 0) -> bytes:
    """Heartbeat payload of ``node`` (HOST, ARM_DRIVE or AGV_DRIVE) with its state and
    session."""
    spec = _frame_for(HEARTBEAT_FRAMES, node, "heartbeat")
    raw = [0, raw_counter(spec, counter), _enum(NodeState, state, f"{spec.name}.State"),
           _session(session, f"{spec.name}.Session")]
    return CODECS[spec.name].pack(raw)


def decode_heartbeat(data: bytes | bytearray, node: str) -> Heartbeat:
    """Heartbeat of ``node``; an undefined state byte raises ValueError (no E2E check)."""
    spec = _frame_for(HEARTBEAT_FRAMES, node, "heartbeat")
    _, counter, state, session = CODECS[spec.name].unpack(data)
    return Heartbeat(node, NodeState(_enum(NodeState, state, f"{spec.name}.State")), counter,
                     session)


def encode_control(request: ControlRequest, target: ControlTarget, counter: int,
                   session: int = 0) -> bytes:
    """CONTROL payload: enable/arm/e-stop ``request`` for ``target`` in ``session`` (ARM:
    the drive's announced nonce; ESTOP: any)."""
    raw = [0, raw_counter(_CONTROL, counter),
           _enum(ControlTarget, target, "CONTROL.Target"),
           _enum(ControlRequest, request, "CONTROL.Request"),
           _session(session, "CONTROL.Session")]
    return CODECS["CONTROL"].pack(raw)


def decode_control(data: bytes | bytearray) -> ControlCommand:
    """Request, target, counter and session of a CONTROL payload (no E2E check)."""
    _, counter, target, request, session = CODECS["CONTROL"].unpack(data)
    return ControlCommand(ControlRequest(_enum(ControlRequest, request, "CONTROL.Request")),
                          ControlTarget(_enum(ControlTarget, target, "CONTROL.Target")),
                          counter, session)


def encode_fault(node: str, code: FaultCode, active: bool, channel: int, counter: int,
                 session: int = 0) -> bytes:
    """Fault payload of ``node`` (ARM_DRIVE or AGV_DRIVE); channel 0..7, 0 = whole unit;
    ``session``: the drive's present session."""
    spec = _frame_for(FAULT_FRAMES, node, "fault")
    if isinstance(channel, bool) or not isinstance(channel, int) \
            or not 0 <= channel <= MAX_FAULT_CHANNEL:
        raise ValueError(f"{spec.name}.Channel = {channel!r}: must be an int in "
                         f"0..{MAX_FAULT_CHANNEL}")
    raw = [0, raw_counter(spec, counter), int(bool(active)), channel,
           _enum(FaultCode, code, f"{spec.name}.FaultCode"),
           _session(session, f"{spec.name}.Session")]
    return CODECS[spec.name].pack(raw)


def decode_fault(data: bytes | bytearray, node: str) -> FaultReport:
    """Fault report of ``node`` (no E2E check); an undefined code raises ValueError."""
    spec = _frame_for(FAULT_FRAMES, node, "fault")
    _, counter, active, channel, code, session = CODECS[spec.name].unpack(data)
    return FaultReport(node, FaultCode(_enum(FaultCode, code, f"{spec.name}.FaultCode")),
                       bool(active), channel, counter, session)


_CONTROL_REQUEST, _CONTROL_SESSION = _CONTROL.index("Request"), _CONTROL.index("Session")
_SESSION_SOURCES = {FRAMES[name].frame_id: name
                    for name in (*HEARTBEAT_FRAMES.values(), *FAULT_FRAMES.values())
                    if name != "HOST_HEARTBEAT"}


def capture_crc_failures(frames: Iterable[tuple[int, bytes]]) -> list[tuple[int, bytes]]:
    """The frames of a capture (in bus order) that fail their E2E CRC.

    A session-bound command is checked in the session the capture named last: a drive's
    heartbeat or fault report, or a CONTROL ARM (whose CRC passed); before any, it fails.
    Frames with IDs outside the DBC are not checked.
    """
    failed: list[tuple[int, bytes]] = []
    session: int | None = None
    for fid, data in frames:
        spec = FRAMES_BY_ID.get(fid)
        if spec is None:
            continue
        bound = spec.name in SESSION_FRAMES
        if bound and session is None:
            failed.append((fid, data))
            continue
        if not crc_ok(spec, data, session if bound else None):
            failed.append((fid, data))
        elif fid in _SESSION_SOURCES:
            session = CODECS[spec.name].unpack(data)[spec.index("Session")]
        elif fid == _CONTROL.frame_id:
            raw = CODECS["CONTROL"].unpack(data)
            if raw[_CONTROL_REQUEST] == ControlRequest.ARM:
                session = raw[_CONTROL_SESSION]
    return failed
