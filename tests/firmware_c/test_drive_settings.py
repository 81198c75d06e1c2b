"""firmware_c/drive_settings.py: the configuration's drive limits as C, rounded inward.

The header it writes compiles with the library under the strict flags, the drive accepts the
settings, and each value is the configuration's (``arm_drive_settings``, what ``rtloop
firmware --config`` enforces) in wire units, never more permissive.
"""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest
from cbuild import FIRMWARE, HOST_FLAGS, compiler

from rtloop.control.config import load_config
from rtloop.firmware_sim.arm_device import arm_drive_settings
from rtloop.hal.wire import ENCODER_COUNTS_PER_REV

sys.path.insert(0, str(FIRMWARE))
from drive_settings import INT32_MAX, header, main, wire_settings  # noqa: E402

PROGRAM = r"""
#include <stdio.h>
#include "rtloop_drive_config.h"
int main(void) {
    const rtloop_drive_settings s = RTLOOP_DRIVE_SETTINGS_CONFIG;
    printf("%d %lu %d %d %ld %ld %ld %lu\n", rtloop_drive_check_settings(&s),
           (unsigned long)s.watchdog_us, s.torque_limit[0], s.torque_limit[2],
           (long)s.position_min[0], (long)s.position_max[2], (long)s.velocity_limit[1],
           (unsigned long)s.torque_ramp_us);
    return 0;
}
"""


def test_the_shipped_configuration_in_wire_units() -> None:
    s = arm_drive_settings(load_config())
    w = wire_settings(s)
    per_rad = ENCODER_COUNTS_PER_REV / math.tau
    # 4000 N m is beyond the wire's 3276.7: the wire's range is the clamp
    assert w["torque_limit"] == [32767] * 3
    # 3.14159 rad = 524287.6 counts: the C travel ends at the count inside it
    assert w["position_max"] == [524287] * 3 and w["position_min"] == [-524287] * 3
    top = w["position_max"][0]
    assert top / per_rad <= s.position_max_rad[0] < (top + 1) / per_rad
    assert w["velocity_limit"] == [5000] * 3 and w["torque_ramp_us"] == 50_000
    assert (w["watchdog_us"], w["heartbeat_period_us"], w["heartbeat_offset_us"],
            w["fault_repeat_us"], w["host_heartbeat_us"]) == (5000, 100_000, 50_000, 10_000, 0)


def test_limits_round_inward_and_inf_is_none() -> None:
    s = replace(arm_drive_settings(load_config()), torque_limit_nm=(12.34, math.inf, 0.15),
                velocity_limit_rad_s=(1.2345, math.inf, 2.0),
                position_min_rad=(-1.0, -math.inf, 0.1), position_max_rad=(1.0, math.inf, 0.2))
    w = wire_settings(s)
    assert w["torque_limit"] == [123, 32767, 1]
    assert w["velocity_limit"] == [1234, INT32_MAX, 2000]
    per_rad = ENCODER_COUNTS_PER_REV / math.tau
    assert w["position_min"][0] == math.ceil(-per_rad)
    assert w["position_max"][0] == math.floor(per_rad)
    assert w["position_min"][1] == -(1 << 31) and w["position_max"][1] == INT32_MAX


def test_the_header_compiles_and_the_drive_accepts_it(tmp_path: Path) -> None:
    cc = compiler()
    if cc is None:
        pytest.skip("no C compiler (gcc or cc) on PATH")
    (tmp_path / "rtloop_drive_config.h").write_text(
        header(wire_settings(arm_drive_settings(load_config())), "tomei3.toml"))
    (tmp_path / "main.c").write_text(PROGRAM)
    exe = tmp_path / "settings"
    sources = [str(FIRMWARE / "src" / f) for f in ("rtloop_drive.c", "rtloop_frames.c",
                                                   "rtloop_wire.c")]
    subprocess.run([cc, *HOST_FLAGS, "-I", str(FIRMWARE / "include"), "-I", str(tmp_path),
                    str(tmp_path / "main.c"), *sources, "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    assert out.split() == ["0", "5000", "32767", "32767", "-524287", "524287", "5000", "50000"]


def test_a_bad_config_is_one_line_and_rc_2(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--config", str(tmp_path / "missing.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("drive_settings: ") and err.count("\n") == 1
