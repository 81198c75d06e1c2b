"""Precompiled struct codecs, one per DBC frame, with E2E CRC sealing.

A :class:`FrameCodec` packs raw integers (one per signal, in DBC order) with a single
``struct.Struct`` built from the generated layout: a signal that fills a struct field is
passed straight through, smaller ones are shifted and masked into an unsigned field. Scaling
(physical = raw * scale + offset, encoding rounds half to even like cantools) and the strict
range check are here too, so the typed frame modules stay small.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping, Sequence
from types import MappingProxyType

from hal.wire.e2e import e2e_crc
from hal.wire.layout import FRAMES, FrameSpec, SignalSpec

Physical = int | float


def raw_from_physical(frame: FrameSpec, sig: SignalSpec, value: Physical) -> int:
    """Strict SI-to-raw conversion of one signal; ValueError names signal, bound and value.

    The bound check matches cantools strict encoding (tolerance 1e-6 of a scale step).
    """
    if isinstance(value, bool):
        value = int(value)
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{frame.name}.{sig.name} = {value!r}: must be a finite number")
    slack = abs(sig.scale) * 1e-6
    if value < sig.minimum - slack or value > sig.maximum + slack:
        unit = f" {sig.unit}" if sig.unit else ""
        raise ValueError(f"{frame.name}.{sig.name} = {value!r}{unit} is outside "
                         f"[{sig.minimum}, {sig.maximum}]{unit}")
    if sig.scale == 1 and sig.offset == 0 and isinstance(value, int):
        return value
    return round((value - sig.offset) / sig.scale)


def physical_from_raw(sig: SignalSpec, raw: int) -> Physical:
    """Raw-to-SI conversion (ints stay ints for unscaled signals, as in cantools)."""
    if sig.scale == 1 and sig.offset == 0:
        return raw
    return raw * sig.scale + sig.offset


class FrameCodec:
    """Pack/unpack one frame's raw signal values; :meth:`pack` also writes the E2E CRC."""

    def __init__(self, spec: FrameSpec) -> None:
        self.spec = spec
        self._struct = struct.Struct(spec.struct_format)
        if self._struct.size != spec.length:
            raise ValueError(f"{spec.name}: struct {spec.struct_format!r} is "
                             f"{self._struct.size} bytes, DBC length {spec.length}")
        n_fields = len(spec.struct_format) - 1
        self._plan: list[list[tuple[int, int, int, int]]] = [[] for _ in range(n_fields)]
        for i, sig in enumerate(spec.signals):
            sign_bit = 1 << (sig.bits - 1) if sig.signed else 0
            self._plan[sig.field].append((i, sig.shift, (1 << sig.bits) - 1, sign_bit))
        # A field holding one signal at shift 0 whose struct code has its width is direct.
        self._direct = [len(p) == 1 and p[0][1] == 0
                        and p[0][2] == (1 << (8 * struct.calcsize(code))) - 1
                        for p, code in zip(self._plan, spec.struct_format[1:])]
        self._counter_index = spec.index("Counter")

    def pack(self, raw: Sequence[int]) -> bytes:
        """Bytes of the frame from raw values (CRC slot ignored), with its E2E CRC set.

        Raw values are not range checked here: use :func:`raw_from_physical` or
        :meth:`encode` for checked input.
        """
        fields = []
        for direct, plan in zip(self._direct, self._plan):
            if direct:
                index = plan[0][0]
                fields.append(raw[index] if index else 0)
                continue
            word = 0
            for i, shift, mask, _ in plan:
                if i:
                    word |= (raw[i] & mask) << shift
            fields.append(word)
        body = bytearray(self._struct.pack(*fields))
        body[0] = e2e_crc(body, self.spec.data_ids[raw[self._counter_index] & 0x0F])
        return bytes(body)

    def unpack(self, data: bytes | bytearray) -> list[int]:
        """Raw values of all signals, in DBC order; ValueError if the length is wrong."""
        if len(data) != self.spec.length:
            raise ValueError(f"{self.spec.name}: payload is {len(data)} bytes, "
                             f"expected {self.spec.length}")
        fields = self._struct.unpack(data)
        raw = [0] * len(self.spec.signals)
        for direct, plan, word in zip(self._direct, self._plan, fields):
            if direct:
                raw[plan[0][0]] = word
                continue
            for i, shift, mask, sign_bit in plan:
                value = (word >> shift) & mask
                raw[i] = value - (sign_bit << 1) if value & sign_bit else value
        return raw

    def encode(self, values: Mapping[str, Physical]) -> bytes:
        """Strict encode from physical values of every signal except ``CRC``."""
        names = [s.name for s in self.spec.signals[1:]]
        if set(values) != set(names):
            missing = sorted(set(names) - set(values))
            extra = sorted(set(values) - set(names))
            raise ValueError(f"{self.spec.name}: signals must be exactly {names}; "
                             f"missing {missing}, unknown {extra}")
        raw = [0] + [raw_from_physical(self.spec, s, values[s.name])
                     for s in self.spec.signals[1:]]
        return self.pack(raw)

    def decode(self, data: bytes | bytearray) -> dict[str, Physical]:
        """Physical values of all signals (including ``CRC``); no E2E check."""
        raw = self.unpack(data)
        return {s.name: physical_from_raw(s, r) for s, r in zip(self.spec.signals, raw)}


CODECS: Mapping[str, FrameCodec] = MappingProxyType(
    {name: FrameCodec(spec) for name, spec in FRAMES.items()})


def raw_counter(frame: FrameSpec, counter: int) -> int:
    """Check an alive counter (int 0..15); ValueError names the frame and the value."""
    if isinstance(counter, bool) or not isinstance(counter, int) or not 0 <= counter <= 15:
        raise ValueError(f"{frame.name}.Counter = {counter!r}: must be an int in 0..15")
    return counter
