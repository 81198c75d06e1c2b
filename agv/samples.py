"""Sample files: CSV with header ``sync,code`` (optionally ``direction``), one row a sample.

Strict: the header must name ``sync`` and ``code`` (any order, no other columns
than ``direction``), every value must be ``0`` or ``1`` (direction ``1``, ``+1`` or
``-1``); blank lines are skipped. Errors are SampleFormatError naming the line.
Output rows are ``sample,state,position`` with an empty position while there is no fix.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rtloop.agv.decoder import NO_POSITION, DecoderState

DIRECTION_VALUES = {"1": 1, "+1": 1, "-1": -1}


class SampleFormatError(ValueError):
    """A malformed sample file; the message names the source and line."""


@dataclass(frozen=True)
class Samples:
    """Parsed samples; ``direction`` is None when the file has no direction column."""

    sync: npt.NDArray[np.uint8]
    code: npt.NDArray[np.uint8]
    direction: npt.NDArray[np.int8] | None


def parse_samples(lines: Iterable[str], source: str = "samples") -> Samples:
    """Parse CSV text lines (see module doc)."""
    it = iter(enumerate(lines, start=1))
    header: list[str] | None = None
    for lineno, line in it:
        if line.strip():
            header = [h.strip().lower() for h in line.strip().split(",")]
            break
    if header is None:
        raise SampleFormatError(f"{source}: empty file; expected a header line 'sync,code'")
    allowed = {"sync", "code", "direction"}
    if ("sync" not in header or "code" not in header or not set(header) <= allowed
            or len(set(header)) != len(header)):
        raise SampleFormatError(
            f"{source} line {lineno}: header {','.join(header)!r} must be 'sync,code' with an "
            "optional 'direction' column"
        )
    cols = {name: header.index(name) for name in header}
    sync: list[int] = []
    code: list[int] = []
    direction: list[int] = []
    for lineno, line in it:
        text = line.strip()
        if not text:
            continue
        fields = [f.strip() for f in text.split(",")]
        if len(fields) != len(header):
            raise SampleFormatError(
                f"{source} line {lineno}: {len(fields)} values, expected {len(header)} "
                f"({','.join(header)})"
            )
        for name, out in (("sync", sync), ("code", code)):
            value = fields[cols[name]]
            if value not in ("0", "1"):
                raise SampleFormatError(f"{source} line {lineno}: {name}={value!r} must be 0 or 1")
            out.append(int(value))
        if "direction" in cols:
            value = fields[cols["direction"]]
            if value not in DIRECTION_VALUES:
                raise SampleFormatError(
                    f"{source} line {lineno}: direction={value!r} must be +1 or -1"
                )
            direction.append(DIRECTION_VALUES[value])
    return Samples(np.array(sync, dtype=np.uint8), np.array(code, dtype=np.uint8),
                   np.array(direction, dtype=np.int8) if "direction" in cols else None)


def choose_direction(samples: Samples, direction: str | None) -> npt.NDArray[np.int8]:
    """Direction per sample from ``--direction`` (+1, -1, 'column' or None = column)."""
    if direction is None or direction == "column":
        if samples.direction is None:
            raise SampleFormatError(
                "samples have no 'direction' column; give --direction +1 or -1, or add the column"
            )
        return samples.direction
    if direction not in DIRECTION_VALUES:
        raise ValueError(f"direction={direction!r} must be +1, -1 or 'column'")
    return np.full(len(samples.sync), DIRECTION_VALUES[direction], dtype=np.int8)


def format_rows(states: npt.NDArray[np.uint8], positions: npt.NDArray[np.int64]) -> Iterator[str]:
    """CSV lines ``sample,state,position`` (header first), without newlines."""
    yield "sample,state,position"
    names = [s.name for s in DecoderState]
    for i, (s, p) in enumerate(zip(states.tolist(), positions.tolist())):
        yield f"{i},{names[s]},{'' if p == NO_POSITION else p}"
