"""Read candump log files (`candump -l` / `candump -L`) as frames, and check them against a DBC.

Grammar of one line, as can-utils writes it (lib.c, sprint_canframe):

    (<seconds>.<micros>) <channel> <id>#<data>           classic data frame
    (<seconds>.<micros>) <channel> <id>#R[<len>]         classic remote frame
    (<seconds>.<micros>) <channel> <id>##<flags><data>   CAN FD frame, <flags> one hex digit
    <id>   3 hex digits: 11-bit id; 8 hex digits: 29-bit id (error frames have bit 29 set)
    <data> pairs of hex digits, optionally `.`-separated; classic frames may end in _<dlc>

Blank lines are skipped. Anything else is a ValueError that names the line.

Usable as a command (no project import needed), e.g. in the guest after a captured step:

    python tests/vcan/candump.py [--dbc FILE.dbc] LOG...

prints a summary per log and exits 1 if a line is malformed or (with --dbc) a frame does not
decode against the DBC, 0 otherwise.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

_LINE = re.compile(
    r"^\((?P<stamp>\d+\.\d+)\)\s+(?P<channel>\S+)\s+"
    r"(?P<id>[0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})"
    r"(?P<sep>##?)(?P<payload>\S*)$"
)
_HEX_PAIRS = re.compile(r"^(?:[0-9A-Fa-f]{2}\.?)*$")
_GRAMMAR = "'(<seconds>.<micros>) <channel> <id>#<hex data>' (or #R[<len>], ##<flags><data>)"
CAN_ERR_FLAG = 0x20000000


class LoggedFrame(NamedTuple):
    """One frame of a candump log; the first four fields are (timestamp, channel, id, data)."""

    stamp_s: float
    channel: str
    can_id: int
    data: bytes
    is_extended_id: bool = False
    is_remote: bool = False
    is_fd: bool = False
    is_error: bool = False


def parse_line(line: str, *, where: str = "line") -> LoggedFrame:
    """Parse one candump log line.

    Args:
        line: the text of the line, with or without its newline.
        where: how to name the line in an error message (e.g. "candump.log:12").

    Returns:
        The frame.

    Raises:
        ValueError: the line does not follow the candump log grammar.
    """
    text = line.strip()
    match = _LINE.match(text)
    if match is None:
        raise ValueError(f"{where}: {text!r} is not a candump log line; expected {_GRAMMAR}")
    id_text, sep, payload = match["id"], match["sep"], match["payload"]
    can_id = int(id_text, 16)
    extended = len(id_text) == 8
    is_error = extended and bool(can_id & CAN_ERR_FLAG)
    if extended and not is_error and can_id > 0x1FFFFFFF:
        raise ValueError(f"{where}: id {id_text} has flag bits set beyond the 29-bit id")
    is_fd = sep == "##"
    is_remote = False
    if is_fd:
        if not payload:
            raise ValueError(f"{where}: CAN FD frame {text!r} lacks its flags digit")
        payload = payload[1:]
    elif payload[:1] in ("R", "r"):
        if not re.fullmatch(r"[Rr][0-8]?", payload):
            raise ValueError(f"{where}: remote frame {text!r}: expected #R or #R<len 0-8>")
        is_remote, payload = True, ""
    elif "_" in payload:
        # len8_dlc: a classic frame of 8 bytes whose DLC field is 9..F (can-utils >= 2021)
        payload, _, dlc = payload.partition("_")
        if not re.fullmatch(r"[9A-Fa-f]", dlc):
            raise ValueError(f"{where}: {text!r}: DLC suffix must be one hex digit 9-F")
    if not _HEX_PAIRS.match(payload):
        raise ValueError(
            f"{where}: data {payload!r} is not pairs of hex digits; expected {_GRAMMAR}"
        )
    data = bytes.fromhex(payload.replace(".", ""))
    limit = 64 if is_fd else 8
    if len(data) > limit:
        raise ValueError(
            f"{where}: {len(data)} data bytes, more than the {limit} of this frame kind"
        )
    return LoggedFrame(
        stamp_s=float(match["stamp"]),
        channel=match["channel"],
        can_id=can_id & 0x1FFFFFFF if is_error else can_id,
        data=data,
        is_extended_id=extended,
        is_remote=is_remote,
        is_fd=is_fd,
        is_error=is_error,
    )


def parse_lines(lines: Iterable[str], *, source: str = "log") -> Iterator[LoggedFrame]:
    """Parse candump log lines lazily, skipping blank ones; errors name `source:lineno`."""
    for number, line in enumerate(lines, start=1):
        if line.strip():
            yield parse_line(line, where=f"{source}:{number}")


def read_log(path: str | Path) -> list[LoggedFrame]:
    """Read a whole candump log file into frames (see parse_line for the errors)."""
    path = Path(path)
    with path.open(encoding="ascii") as handle:
        return list(parse_lines(handle, source=str(path)))


def undecodable(frames: Iterable[LoggedFrame], db: Any) -> list[tuple[LoggedFrame, str]]:
    """Frames that a cantools database cannot decode, each with the reason.

    Args:
        frames: frames from read_log.
        db: a `cantools.database.Database` (e.g. `cantools.database.load_file("x.dbc")`).

    Returns:
        (frame, reason) for each error/remote frame, each frame whose id is not in the DBC,
        and each frame that cantools rejects (wrong length, value out of range); empty if all
        frames decode.
    """
    bad: list[tuple[LoggedFrame, str]] = []
    for frame in frames:
        if frame.is_error or frame.is_remote:
            bad.append((frame, "error frame" if frame.is_error else "remote frame"))
            continue
        try:
            message = db.get_message_by_frame_id(frame.can_id)
        except KeyError:
            bad.append((frame, f"id 0x{frame.can_id:X} is not in the DBC"))
            continue
        if message.is_extended_frame != frame.is_extended_id:
            kind = "extended" if message.is_extended_frame else "standard"
            bad.append((frame, f"{message.name} is a {kind} frame in the DBC"))
            continue
        try:
            message.decode(frame.data, decode_choices=False)
        except Exception as error:  # noqa: BLE001 - cantools raises several kinds, all "no decode"
            bad.append((frame, f"{message.name}: {error}"))
    return bad


def main(argv: list[str] | None = None) -> int:
    """Summarise candump logs; with --dbc, also check every frame decodes against it."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="+", type=Path, help="candump -l / -L log files")
    parser.add_argument("--dbc", type=Path, help="check that every frame decodes against it")
    args = parser.parse_args(argv)
    db = None
    if args.dbc is not None:
        import cantools  # only with --dbc: the plain summary works without the project venv

        db = cantools.database.load_file(str(args.dbc))
    failed = False
    for path in args.logs:
        try:
            frames = read_log(path)
        except (OSError, ValueError) as error:
            print(f"{path}: {error}")
            failed = True
            continue
        ids = sorted({f.can_id for f in frames})
        span = frames[-1].stamp_s - frames[0].stamp_s if frames else 0.0
        print(f"{path}: {len(frames)} frames, {len(ids)} ids, {span:.3f} s")
        if db is not None:
            bad = undecodable(frames, db)
            for frame, reason in bad[:20]:
                print(f"  does not decode: {frame.can_id:X}#{frame.data.hex().upper()}: {reason}")
            if bad:
                print(
                    f"{path}: {len(bad)} of {len(frames)} frames do not decode against {args.dbc}"
                )
                failed = True
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
