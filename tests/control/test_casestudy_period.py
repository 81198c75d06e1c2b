"""`rtloop casestudy --period`: the case study at another control period (issue 13: 2.05 ms).

The CiA 402 profile's default cycle is 2050 us (``hal.wire.busload.CIA402_PERIOD_US``), which
divides neither 1 s nor 20 s: the metrics must still report the error at those times.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rtloop.control.casestudy import metrics
from rtloop.control.config import load_config
from rtloop.control.simulate import SimResult
from rtloop.hal.wire.busload import CIA402_PERIOD_US
from rtloop.tools.casestudy import with_period
from rtloop.tools.cli import main

PERIOD_S = CIA402_PERIOD_US / 1e6


def _result(t: np.ndarray) -> SimResult:
    n = len(t)
    return SimResult(t, np.zeros((n, 3)), np.zeros((n, 3)), np.ones((n, 3)), np.full(n, np.nan))


def test_an_error_time_within_half_a_period_of_the_end_is_reported() -> None:
    t = np.arange(2440) * PERIOD_S            # 5 s at 2.05 ms: the last sample is 4.99995 s
    m = metrics(_result(t), np.linspace(10.0, 0.0, len(t)))
    assert set(m["error_mm"]) == {"1", "2", "5"}
    assert m["error_mm"]["5"] == 0.0          # the last sample, the nearest to 5 s
    short = np.arange(2439) * PERIOD_S        # 4.99790 s: more than half a period short
    assert set(metrics(_result(short), np.ones(len(short)))["error_mm"]) == {"1", "2"}


def test_with_period_replaces_only_the_simulation_period() -> None:
    config = load_config()
    assert with_period(config, None) is config
    other = with_period(config, PERIOD_S)
    assert other.simulation.period_s == PERIOD_S
    assert other.simulation.substeps == config.simulation.substeps
    assert other.controller == config.controller and other.robot == config.robot


def test_casestudy_runs_at_the_given_period(tmp_path: Path) -> None:
    assert main(["casestudy", "--out", str(tmp_path), "--duration", "5", "--controllers", "apd",
                 "--period", f"{PERIOD_S:g}"]) == 0
    report = json.loads((tmp_path / "metrics.json").read_text())
    assert report["config"]["period_s"] == PERIOD_S
    apd = report["scenarios"]["fig4"]["controllers"]["apd"]
    assert set(apd["error_mm"]) == {"1", "2", "5"}
    settle = apd["settling_s"]["1mm"]
    # a sample time of the 2.05 ms grid (the 1 ms run settles at 3.222 s, not on it)
    assert math.isclose(settle / PERIOD_S, round(settle / PERIOD_S), abs_tol=1e-6)
    assert 3.1 < settle < 3.3


@pytest.mark.parametrize("value", ["0", "-0.001", "0.2", "nan", "inf", "2ms"])
def test_a_bad_period_is_one_line_naming_the_option(value: str,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["casestudy", "--out", "/tmp/never-written", "--period", value]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--period" in err and repr(value) in err
