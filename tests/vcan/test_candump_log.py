"""Host-side tests of the candump log reader (no CAN needed)."""

from __future__ import annotations

from pathlib import Path

import cantools
import pytest
from hypothesis import given
from hypothesis import strategies as st

from .candump import LoggedFrame, main, parse_line, parse_lines, read_log, undecodable

# Lines as can-utils 2020.11 (Debian 12) writes them with -l / -L.
GOLDEN = [
    (
        "(1700000000.123456) vcan0 123#DEADBEEF",
        (1700000000.123456, "vcan0", 0x123, b"\xde\xad\xbe\xef"),
    ),
    ("(1700000000.000001) vcan0 7FF#", (1700000000.000001, "vcan0", 0x7FF, b"")),
    (
        "(0000000001.500000) can1 1ABCDE12#0102030405060708",
        (1.5, "can1", 0x1ABCDE12, bytes(range(1, 9))),
    ),
]


@pytest.mark.parametrize(("line", "expected"), GOLDEN)
def test_golden_lines_parse_to_timestamp_channel_id_data(
    line: str, expected: tuple[float, str, int, bytes]
) -> None:
    frame = parse_line(line + "\n")
    stamp_s, channel, can_id, data = frame[:4]
    assert (channel, can_id, data) == expected[1:]
    assert stamp_s == pytest.approx(expected[0], abs=1e-6)


def test_id_width_tells_standard_from_extended() -> None:
    assert not parse_line("(1.0) vcan0 001#").is_extended_id
    assert parse_line("(1.0) vcan0 00000001#").is_extended_id


def test_remote_fd_and_dotted_frames() -> None:
    remote = parse_line("(1.0) vcan0 456#R")
    assert remote.is_remote and remote.data == b""
    assert parse_line("(1.0) vcan0 456#R3").is_remote
    fd = parse_line("(1.0) vcan0 123##1" + "AB" * 12)
    assert fd.is_fd and fd.data == b"\xab" * 12
    assert parse_line("(1.0) vcan0 123#11.22.33").data == b"\x11\x22\x33"
    assert parse_line("(1.0) vcan0 123#1122334455667788_A").data == bytes.fromhex(
        "1122334455667788"
    )


def test_error_frame_is_flagged_and_its_class_kept() -> None:
    frame = parse_line("(1.0) vcan0 20000004#0004000000000000")
    assert frame.is_error and frame.can_id == 0x4


@pytest.mark.parametrize(
    "line",
    [
        "vcan0 123#DEADBEEF",  # no timestamp
        "(1.0) vcan0 12#00",  # id neither 3 nor 8 digits
        "(1.0) vcan0 123#ABC",  # odd number of hex digits
        "(1.0) vcan0 123#0011223344556677889",  # odd, and too long
        "(1.0) vcan0 123#001122334455667788",  # 9 bytes in a classic frame
        "(1.0) vcan0 123#RX",
        "(1.0) vcan0 123  [4]  DE AD BE EF",  # candump's screen format, not its log format
    ],
)
def test_malformed_lines_raise_naming_the_line(line: str) -> None:
    with pytest.raises(ValueError, match=r"dump\.log:7"):
        parse_line(line, where="dump.log:7")


def test_parse_lines_skips_blank_lines_and_counts_line_numbers() -> None:
    lines = ["(1.0) vcan0 123#00", "", "(2.0) vcan0 124#01", "junk"]
    with pytest.raises(ValueError, match="x.log:4"):
        list(parse_lines(lines, source="x.log"))
    assert [f.can_id for f in parse_lines(lines[:3])] == [0x123, 0x124]


frames_strategy = st.builds(
    LoggedFrame,
    stamp_s=st.integers(0, 2**34).map(lambda micros: micros / 1e6),
    channel=st.sampled_from(["vcan0", "can1"]),
    can_id=st.integers(0, 0x7FF),
    data=st.binary(max_size=8),
    is_extended_id=st.just(False),
    is_remote=st.just(False),
    is_fd=st.just(False),
    is_error=st.just(False),
)


def format_line(frame: LoggedFrame) -> str:
    """The line candump -L would print for a classic standard-id data frame."""
    return f"({frame.stamp_s:017.6f}) {frame.channel} {frame.can_id:03X}#{frame.data.hex().upper()}"


@given(frames_strategy)
def test_formatted_frames_parse_back(frame: LoggedFrame) -> None:
    got = parse_line(format_line(frame))
    assert got[1:] == frame[1:]
    assert got.stamp_s == pytest.approx(frame.stamp_s, abs=1e-6)


DBC = """VERSION ""
BS_:
BU_: CTRL
BO_ 291 Command: 4 CTRL
 SG_ torque_nm : 0|16@1- (0.01,0) [-100|100] "Nm" CTRL
 SG_ mode : 16|8@1+ (1,0) [0|3] "" CTRL
"""


def test_undecodable_reports_unknown_ids_wrong_lengths_and_remote_frames(tmp_path: Path) -> None:
    log = tmp_path / "candump.log"
    log.write_text(
        "(1.0) vcan0 123#10270100\n"  # decodes: 100.00 Nm, mode 1
        "(2.0) vcan0 124#00\n"  # not in the DBC
        "(3.0) vcan0 123#00\n"  # too short for Command
        "(4.0) vcan0 123#R\n"
        "(5.0) vcan0 00000123#10270100\n"  # the DBC's 0x123 is a standard frame
    )
    db = cantools.database.load_string(DBC, database_format="dbc")
    bad = undecodable(read_log(log), db)
    assert [frame.stamp_s for frame, _ in bad] == [2.0, 3.0, 4.0, 5.0]
    assert "not in the DBC" in bad[0][1]

    dbc = tmp_path / "x.dbc"
    dbc.write_text(DBC)
    assert main([str(log)]) == 0
    assert main(["--dbc", str(dbc), str(log)]) == 1
    good = tmp_path / "good.log"
    good.write_text("(1.0) vcan0 123#10270100\n")
    assert main(["--dbc", str(dbc), str(good)]) == 0
