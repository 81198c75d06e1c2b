"""`rtloop plot A B ...` overlays runs; `rtloop casestudy --logs` keeps each run's series."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import numpy as np
import pytest

from rtloop.hal.log import load
from rtloop.tools.cli import main
from rtloop.tools.plot import figure

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def casestudy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cs")
    assert main(["casestudy", "--out", str(out), "--duration", "1", "--controllers", "pd,apd",
                 "--logs"]) == 0
    return out


def test_casestudy_logs_load_as_run_logs_with_the_metrics_values(casestudy: Path):
    report = json.loads((casestudy / "metrics.json").read_text())
    names = sorted(p.name for p in (casestudy / "logs").iterdir())
    assert names == sorted(f"{s}_{c}.npz" for s in ("fig1", "fig2", "fig3", "fig4")
                           for c in ("pd", "apd"))
    for scenario, entry in report["scenarios"].items():
        for name, m in entry["controllers"].items():
            log = load(casestudy / "logs" / f"{scenario}_{name}.npz")
            assert log["meta"]["scenario"] == scenario and log["meta"]["controller"] == name
            assert len(log["t_s"]) == 1001 and log["q_rad"].shape == (1001, 3)
            # the series is the one the metrics come from: e(1 s) and the peak torque
            assert log["error_mm"][-1] == pytest.approx(m["error_mm"]["1"], rel=1e-12)
            assert np.max(np.abs(log["torque_nm"])) == pytest.approx(m["peak_torque_nm"])
            if name == "apd":
                assert log["payload_estimate_kg"][-1] == pytest.approx(m["payload_estimate_kg"])


def test_plot_overlays_several_runs(casestudy: Path, capsys):
    logs = [casestudy / "logs" / f"fig4_{c}.npz" for c in ("pd", "apd")]
    out = casestudy / "compare.png"
    assert main(["plot", *map(str, logs), "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000 and "written" in capsys.readouterr().out
    runs = [(p.stem, *(lambda d: ({k: v for k, v in d.items() if k != "meta"}, d["meta"]))(
        load(p))) for p in logs]
    fig = figure(runs)
    error_axis, torque_axis = fig.axes[0], fig.axes[1]
    assert [ln.get_label() for ln in error_axis.lines] == ["fig4_pd", "fig4_apd"]
    for line, (_, arrays, _) in zip(error_axis.lines, runs):
        assert np.array_equal(line.get_ydata(), np.maximum(arrays["error_mm"], 1e-6))
    assert len(torque_axis.lines) == 2  # one torque norm per run


def test_plot_default_name_for_several(casestudy: Path):
    logs = [casestudy / "logs" / f"fig1_{c}.npz" for c in ("pd", "apd")]
    assert main(["plot", *map(str, logs)]) == 0
    assert (casestudy / "logs" / "fig1_pd_overlay.png").exists()


def test_plot_refuses_a_file_that_is_no_log(tmp_path: Path, casestudy: Path, capsys):
    bad = tmp_path / "x.npz"
    bad.write_text("not a log")
    assert main(["plot", str(casestudy / "logs" / "fig1_pd.npz"), str(bad)]) == 2
    assert "x.npz" in capsys.readouterr().err
