"""The committed C wire header is what the DBC gives, and the fixed-point header builds."""

from __future__ import annotations

import ctypes
from pathlib import Path

from rtloop.hal.wire.generate import load_dbc, main, render_c

HEADER = Path(__file__).resolve().parents[2] / "firmware_c" / "include" / "rtloop_wire.h"


def test_the_committed_wire_header_is_up_to_date() -> None:
    # regenerate with: python -m rtloop.hal.wire.generate --c firmware_c/include/rtloop_wire.h
    assert main(["--check", "--c", str(HEADER)]) == 0
    assert HEADER.read_text() == render_c(load_dbc())


def test_a_stale_header_is_reported(tmp_path: Path) -> None:
    stale = tmp_path / "rtloop_wire.h"
    stale.write_text(HEADER.read_text().replace("0x110u", "0x111u", 1))
    assert main(["--check", "--c", str(stale)]) == 1
    assert main(["--c", str(stale)]) == 0 and stale.read_text() == HEADER.read_text()


def test_the_fixedpoint_header_compiles_with_the_library(clib: ctypes.CDLL) -> None:
    # the session build (cbuild.build) compiled `rtloop fixedpoint --format c`'s output
    # with RTLOOP_FIXED_PARAMS and every library source under -Werror: its params are there
    params = ctypes.c_int32.in_dll(clib, "shim_params")  # the first field: counts_per_rev
    from rtloop.control.fixed import derive
    from rtloop.control.config import load_config
    assert params.value == derive(load_config()).fixed.counts_per_rev
