"""The committed generated table equals what the DBC gives; the layout splitter's rules."""

from __future__ import annotations

import pytest
from cantools.database.can import Database

from rtloop.hal.wire.generate import TABLE_PATH, main, partition, render


def test_committed_table_is_regenerated_exactly(dbc: Database) -> None:
    assert TABLE_PATH.read_text() == render(dbc), "run: python -m rtloop.hal.wire.generate"


def test_check_mode_reports_up_to_date() -> None:
    assert main(["--check"]) == 0


def test_partition_prefers_small_fields() -> None:
    # CRC byte, counter byte, three int16
    spans = [(0, 0), (1, 1), (2, 3), (4, 5), (6, 7)]
    assert partition(8, spans) == [(0, 1), (1, 1), (2, 2), (4, 2), (6, 2)]


def test_partition_widens_a_field_for_a_24_bit_signal() -> None:
    # CRC, counter+flags in byte 1, int24 in bytes 2..4, int16 in bytes 5..6: B, I, h
    spans = [(0, 0), (1, 1), (1, 1), (2, 4), (5, 6)]
    assert partition(7, spans) == [(0, 1), (1, 4), (5, 2)]


def test_partition_refuses_a_layout_struct_cannot_express() -> None:
    # a 24-bit signal filling a 3-byte frame: no 1/2/4/8-byte field fits it
    with pytest.raises(ValueError, match="no split of 3 bytes"):
        partition(3, [(0, 2)])
