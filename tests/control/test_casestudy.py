"""The case-study scenarios, metrics and the `rtloop casestudy` command."""

from __future__ import annotations

import json

import numpy as np

from rtloop.control.casestudy import initial_offset_rad, settling_time_s
from rtloop.control.tomei3 import end_effector_error_m
from rtloop.tools.cli import main

Q0 = (0.0, np.pi / 4, -np.pi / 2)


def test_initial_offsets_give_the_paper_initial_errors():
    for mm in (24.0, 412.0):
        d = initial_offset_rad(Q0, mm)
        assert d > 0
        assert abs(end_effector_error_m(tuple(x - d for x in Q0), Q0) * 1000 - mm) < 1e-9


def test_settling_time_is_the_last_entry_below_threshold():
    t = np.arange(6.0)
    assert settling_time_s(t, np.array([5, 0.5, 2, 0.5, 0.2, 0.1]), 1.0) == 3.0
    assert settling_time_s(t, np.array([5, 0.5, 2, 0.5, 0.2, 3.0]), 1.0) is None
    assert settling_time_s(t, np.full(6, 0.1), 1.0) == 0.0


def test_casestudy_command_writes_figures_and_metrics(tmp_path, capsys):
    assert main(["casestudy", "--out", str(tmp_path), "--duration", "2",
                 "--controllers", "pd,apd"]) == 0
    for name in ("fig1", "fig2", "fig3", "fig4", "payload_estimate"):
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    m = json.loads((tmp_path / "metrics.json").read_text())
    fig4 = m["scenarios"]["fig4"]
    assert fig4["initial_error_mm"] == 412.0 and fig4["true_payload_kg"] == 0.0
    assert fig4["nominal_payload_kg"] == 5.0
    apd = fig4["controllers"]["apd"]
    assert set(apd) == {"error_mm", "settling_s", "peak_torque_nm", "payload_estimate_kg"}
    assert set(apd["error_mm"]) == {"1", "2"}  # times beyond the 2 s run are left out
    assert set(apd["settling_s"]) == {"1mm", "0.1mm", "0.01mm"}
    assert fig4["controllers"]["pd"]["payload_estimate_kg"] is None
    assert 3000 < apd["peak_torque_nm"] < 4500
    assert "fig4: initial error 412 mm" in capsys.readouterr().out


def test_casestudy_rejects_unknown_controllers(capsys):
    assert main(["casestudy", "--out", "/tmp/x", "--controllers", "pd,lqr"]) == 2
    assert "unknown ['lqr']" in capsys.readouterr().err
