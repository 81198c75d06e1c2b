"""`rtloop fixedpoint`: the formats and derived constants, as text, JSON and a C header."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import pytest

from rtloop.control.config import load_config
from rtloop.control.fixed import derive
from rtloop.control.fixed.export import render_c, report
from rtloop.tools.cli import main

D = derive(load_config())


def test_the_report_lists_every_constant_with_its_raw_value(capsys):
    assert main(["fixedpoint"]) == 0
    out = capsys.readouterr().out
    for name, c in D.constants.items():
        assert re.search(rf"^  {re.escape(name)} .* {c.raw} ", out, re.M), name
    assert "round half up" in out and "Q7.24 (int32)" in out


def test_json_round_trips_the_report(capsys):
    assert main(["fixedpoint", "--format", "json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["constants"]["kp[0]"]["raw"] == D.c("kp[0]").raw
    assert data["products"]["kp[0]"]["shift"] == D.c("kp[0]").fmt.frac_bits - 16
    assert data["setpoint_counts"] == [0, 131072, -262144]
    assert data == json.loads(json.dumps(report(D)))


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler on this machine")
def test_the_c_header_compiles_and_holds_the_values(tmp_path):
    (tmp_path / "rtloop_fixed.h").write_text(render_c(D))  # the table is in by default
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "rtloop_fixed.h"\n'
        'int main(void) { printf("%d %lld %d %d\\n", (int)RTLOOP_KP_0, '
        '(long long)RTLOOP_PAYLOAD0, rtloop_cos_table[1024], (int)RTLOOP_APD_DM_SHIFT); '
        'return 0; }\n')
    subprocess.run(["cc", "-std=c99", "-Wall", "-Werror", "-o", str(tmp_path / "main"),
                    str(tmp_path / "main.c")], check=True, capture_output=True)
    out = subprocess.run([str(tmp_path / "main")], check=True, capture_output=True, text=True)
    kp, p0, cos_quarter, dm_shift = (int(x) for x in out.stdout.split())
    assert (kp, p0) == (D.c("kp[0]").raw, D.c("payload0").raw)
    assert cos_quarter == D.cos_table.values[1024] and abs(cos_quarter) <= 1  # cos(pi/2)
    assert dm_shift == report(D)["products"]["apd.dm"]["shift"]


def test_a_bad_configuration_is_a_usage_error(tmp_path, capsys):
    assert main(["fixedpoint", "--config", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read configuration" in capsys.readouterr().err


def test_the_table_flag_is_accepted_and_the_header_always_has_the_table(capsys):
    # --table is deprecated (no effect): the C library needs the table, so it is always there
    assert main(["fixedpoint", "--format", "c"]) == 0
    plain = capsys.readouterr().out
    assert main(["fixedpoint", "--format", "c", "--table"]) == 0
    assert capsys.readouterr().out == plain
    assert "rtloop_cos_table[4097]" in plain and "#define RTLOOP_WIRE_VELOCITY_TO_QV " in plain
