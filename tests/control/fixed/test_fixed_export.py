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
    (tmp_path / "rtloop_fixed.h").write_text(render_c(D, with_table=True))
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


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler on this machine")
def test_a_c_port_on_the_generated_header_is_bit_exact_with_the_python_step(tmp_path):
    # apd_step.c is FixedAPD.step in C99 (int32_t/int64_t, >> on signed values): the same
    # integers out for the same integers in proves the rounding rule and the formats port.
    import random

    from rtloop.control.fixed.controllers import FixedAPD
    from tests.control.fixed.fixed_strategies import M_MAX, V_MAX

    here = __file__.rsplit("/", 1)[0]
    (tmp_path / "rtloop_fixed.h").write_text(render_c(D, with_table=True))
    exe = tmp_path / "apd_step"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Werror", "-I", str(tmp_path), "-o",
                    str(exe), f"{here}/apd_step.c"], check=True, capture_output=True)
    rng = random.Random(20261213)
    cpr, q0 = D.fixed.counts_per_rev, D.setpoint_counts
    cases = []
    for k in range(3000):
        wide = k % 3 == 0
        q = tuple(rng.randint(-cpr, cpr) if wide else q0[i] + rng.randint(-300, 300)
                  for i in range(3))
        if k % 100 == 1:  # far outside the envelope: saturation paths
            q = tuple(rng.choice([-(2**31), 2**31 - 1, 0]) for _ in range(3))
        v = tuple(rng.randint(-V_MAX, V_MAX) if wide else rng.randint(-3000, 3000)
                  for _ in range(3))
        cases.append((q, v, rng.randint(-M_MAX, M_MAX)))
    text = "".join(" ".join(map(str, q + v + (m,))) + "\n" for q, v, m in cases)
    out = subprocess.run([str(exe)], input=text, check=True, capture_output=True, text=True)
    law = FixedAPD(D)
    for (q, v, m), line in zip(cases, out.stdout.splitlines(), strict=True):
        u, _, state = law.step(law.initial_state()._replace(payload=m), q, v)
        assert tuple(int(x) for x in line.split()) == u + (state.payload, state.saturations)
