"""Frame registry: typed view of the generated DBC table, plus the frame-ID constants.

Everything here comes from ``_dbc_table`` (generated from ``rtloop.dbc``); nothing is typed
in twice. Look frames up with :func:`frame_spec` by name or 11-bit ID.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from rtloop.hal.wire import _dbc_table


@dataclass(frozen=True, slots=True)
class SignalSpec:
    """One DBC signal: where it sits in the frame's struct fields and how it scales."""

    name: str
    field: int          # index into the frame's struct fields
    shift: int          # bit offset inside that field
    bits: int
    signed: bool
    scale: float
    offset: float
    minimum: float      # physical bounds from the DBC, checked on encode (strict)
    maximum: float
    unit: str
    value_table: str | None

    @property
    def raw_min(self) -> int:
        return -(1 << (self.bits - 1)) if self.signed else 0

    @property
    def raw_max(self) -> int:
        return (1 << (self.bits - 1)) - 1 if self.signed else (1 << self.bits) - 1


@dataclass(frozen=True, slots=True)
class FrameSpec:
    """One DBC message: ID, length, timing attributes, E2E data IDs and signal layout."""

    name: str
    frame_id: int
    length: int
    sender: str
    receivers: tuple[str, ...]
    send_type: str      # "Cyclic" (every cycle_ms) or "Event" (at most once per min_gap_ms)
    cycle_ms: int
    offset_ms: int
    min_gap_ms: int
    data_ids: tuple[int, ...]
    struct_format: str
    signals: tuple[SignalSpec, ...]

    def signal(self, name: str) -> SignalSpec:
        """The signal called ``name``; raises KeyError listing the frame's signals."""
        for sig in self.signals:
            if sig.name == name:
                return sig
        raise KeyError(f"frame {self.name} has no signal {name!r}; "
                       f"signals: {[s.name for s in self.signals]}")

    def index(self, name: str) -> int:
        """Position of signal ``name`` in raw value lists."""
        return self.signals.index(self.signal(name))


def _build() -> tuple[FrameSpec, ...]:
    specs = []
    for row in _dbc_table.FRAMES:
        fields = dict(row)
        fields["signals"] = tuple(SignalSpec(*sig) for sig in row["signals"])
        specs.append(FrameSpec(**fields))
    return tuple(specs)


BITRATE_BPS: int = _dbc_table.BITRATE_BPS
DBC_VERSION: str = _dbc_table.DBC_VERSION
FRAMES: Mapping[str, FrameSpec] = MappingProxyType({f.name: f for f in _build()})
FRAMES_BY_ID: Mapping[int, FrameSpec] = MappingProxyType({f.frame_id: f for f in FRAMES.values()})


def frame_spec(key: str | int) -> FrameSpec:
    """The frame with this name or 11-bit ID; raises KeyError listing the known frames."""
    found = FRAMES.get(key) if isinstance(key, str) else FRAMES_BY_ID.get(key)
    if found is None:
        known = ", ".join(f"{f.name}=0x{f.frame_id:03X}" for f in FRAMES.values())
        shown = f"0x{key:03X}" if isinstance(key, int) else repr(key)
        raise KeyError(f"unknown frame {shown}; known frames: {known}")
    return found


CONTROL_ID = FRAMES["CONTROL"].frame_id
ARM_FAULT_ID = FRAMES["ARM_FAULT"].frame_id
AGV_FAULT_ID = FRAMES["AGV_FAULT"].frame_id
TORQUE_CMD_ID = FRAMES["TORQUE_CMD"].frame_id
JOINT_STATE_IDS: tuple[int, int, int] = (FRAMES["JOINT1_STATE"].frame_id,
                                         FRAMES["JOINT2_STATE"].frame_id,
                                         FRAMES["JOINT3_STATE"].frame_id)
WHEEL_CMD_ID = FRAMES["WHEEL_CMD"].frame_id
READING_HEADS_ID = FRAMES["READING_HEADS"].frame_id
WHEEL_ODOMETRY_ID = FRAMES["WHEEL_ODOMETRY"].frame_id
RANGE_SENSOR_ID = FRAMES["RANGE_SENSOR"].frame_id
HOST_HEARTBEAT_ID = FRAMES["HOST_HEARTBEAT"].frame_id
ARM_HEARTBEAT_ID = FRAMES["ARM_HEARTBEAT"].frame_id
AGV_HEARTBEAT_ID = FRAMES["AGV_HEARTBEAT"].frame_id


def require_signals(spec: FrameSpec, names: tuple[str, ...]) -> FrameSpec:
    """Return ``spec`` if its signals are exactly ``names`` in order, else raise ValueError.

    Typed codecs build raw lists positionally; this makes a reordered DBC fail at import.
    """
    actual = tuple(s.name for s in spec.signals)
    if actual != names:
        raise ValueError(f"{spec.name}: DBC signals {actual} differ from the codec's {names}")
    return spec
