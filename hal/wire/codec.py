"""Precompiled struct codecs, one per DBC frame, with E2E CRC sealing.

A :class:`FrameCodec` packs raw integers (one per signal, in DBC order) with a single
``struct.Struct`` built from the generated layout: a signal that fills a struct field is
passed straight through, smaller ones are shifted and masked into an unsigned field. The
pack/unpack functions are generated as straight-line Python once per frame at import. Scaling
(physical = raw * scale + offset, encoding rounds half to even like cantools) and the strict
range check are here too, so the typed frame modules stay small.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import Any

from rtloop.hal.wire.e2e import e2e_crc
from rtloop.hal.wire.layout import FRAMES, FrameSpec, SignalSpec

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


def _field_members(spec: FrameSpec) -> list[list[tuple[int, SignalSpec]]]:
    members: list[list[tuple[int, SignalSpec]]] = [[] for _ in spec.struct_format[1:]]
    for i, sig in enumerate(spec.signals):
        members[sig.field].append((i, sig))
    return members


def _is_direct(code: str, members: list[tuple[int, SignalSpec]]) -> bool:
    """A field holding one signal at shift 0 as wide as its struct code is passed as is."""
    return len(members) == 1 and members[0][1].shift == 0 \
        and members[0][1].bits == 8 * struct.calcsize(code)


def pack_source(spec: FrameSpec) -> str:
    """Python source of the frame's ``pack(raw) -> bytes`` (one struct call plus the CRC)."""
    exprs = []
    for code, members in zip(spec.struct_format[1:], _field_members(spec)):
        if _is_direct(code, members):
            exprs.append(f"raw[{members[0][0]}]" if members[0][0] else "0")
            continue
        parts = [f"(raw[{i}] & {(1 << sig.bits) - 1:#x}) << {sig.shift}"
                 for i, sig in members if i]
        exprs.append(" | ".join(parts) or "0")
    counter = spec.index("Counter")
    return (f"def pack(raw):\n"
            f'    """{spec.name} bytes from raw values (CRC slot ignored), E2E CRC set."""\n'
            f"    body = bytearray(_struct_pack({', '.join(exprs)}))\n"
            f"    body[0] = _crc(body, _ids[raw[{counter}] & 15])\n"
            f"    return bytes(body)\n")


def unpack_source(spec: FrameSpec) -> str:
    """Python source of the frame's ``unpack(data) -> list[int]`` (raw values, DBC order)."""
    exprs = [""] * len(spec.signals)
    for k, (code, members) in enumerate(zip(spec.struct_format[1:], _field_members(spec))):
        for i, sig in members:
            if _is_direct(code, members):
                exprs[i] = f"f{k}"
                continue
            value = f"((f{k} >> {sig.shift}) & {(1 << sig.bits) - 1:#x})"
            sign = 1 << (sig.bits - 1)
            exprs[i] = f"(({value} ^ {sign:#x}) - {sign:#x})" if sig.signed else value
    names = "".join(f"f{k}, " for k in range(len(spec.struct_format) - 1))
    return (f"def unpack(data):\n"
            f'    """Raw values of all {spec.name} signals, DBC order; ValueError on length."""\n'
            f"    if len(data) != {spec.length}:\n"
            f"        _bad_length(data)\n"
            f"    {names}= _struct_unpack(data)\n"
            f"    return [{', '.join(exprs)}]\n")


class FrameCodec:
    """Pack/unpack one frame's raw signal values; :meth:`pack` also writes the E2E CRC.

    ``pack`` and ``unpack`` are compiled once per frame from :func:`pack_source` and
    :func:`unpack_source` (straight-line code around one ``struct.Struct`` call).
    """

    def __init__(self, spec: FrameSpec) -> None:
        self.spec = spec
        packer = struct.Struct(spec.struct_format)
        if packer.size != spec.length:
            raise ValueError(f"{spec.name}: struct {spec.struct_format!r} is "
                             f"{packer.size} bytes, DBC length {spec.length}")
        namespace: dict[str, Any] = {"_struct_pack": packer.pack, "_crc": e2e_crc,
                                     "_struct_unpack": packer.unpack,
                                     "_ids": spec.data_ids, "_bad_length": self._bad_length}
        for source in (pack_source(spec), unpack_source(spec)):
            exec(compile(source, f"<hal.wire codec {spec.name}>", "exec"), namespace)
        self.pack: Callable[[Sequence[int]], bytes] = namespace["pack"]
        self.unpack: Callable[[bytes | bytearray], list[int]] = namespace["unpack"]
        self._bounds = [(s.minimum - abs(s.scale) * 1e-6, s.maximum + abs(s.scale) * 1e-6,
                         s.scale, s.offset, s.scale == 1 and s.offset == 0)
                        for s in spec.signals]

    def _bad_length(self, data: bytes | bytearray) -> None:
        raise ValueError(f"{self.spec.name}: payload is {len(data)} bytes, "
                         f"expected {self.spec.length}")

    def to_raw(self, index: int, value: Physical) -> int:
        """Strict raw value of signal ``index`` (fast path of :func:`raw_from_physical`)."""
        lo, hi, scale, offset, unscaled = self._bounds[index]
        try:
            if lo <= value <= hi:
                return round(value) if unscaled else round((value - offset) / scale)
        except TypeError:
            pass
        return raw_from_physical(self.spec, self.spec.signals[index], value)

    def encode(self, values: Mapping[str, Physical]) -> bytes:
        """Strict encode from physical values of every signal except ``CRC``."""
        names = [s.name for s in self.spec.signals[1:]]
        if set(values) != set(names):
            missing = sorted(set(names) - set(values))
            extra = sorted(set(values) - set(names))
            raise ValueError(f"{self.spec.name}: signals must be exactly {names}; "
                             f"missing {missing}, unknown {extra}")
        return self.pack([0] + [self.to_raw(i, values[n]) for i, n in enumerate(names, 1)])

    def decode(self, data: bytes | bytearray) -> dict[str, Physical]:
        """Physical values of all signals (including ``CRC``); no E2E check."""
        raw = self.unpack(data)
        return {s.name: physical_from_raw(s, r) for s, r in zip(self.spec.signals, raw)}


CODECS: Mapping[str, FrameCodec] = MappingProxyType(
    {name: FrameCodec(spec) for name, spec in FRAMES.items()})


def raw_counter(frame: FrameSpec, counter: int) -> int:
    """Check an alive counter (int 0..15); ValueError names the frame and the value."""
    if counter.__class__ is not int or not 0 <= counter <= 15:
        raise ValueError(f"{frame.name}.Counter = {counter!r}: must be an int in 0..15")
    return counter
