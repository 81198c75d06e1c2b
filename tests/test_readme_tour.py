"""The README's five-minute tour, run as a new user would: a fresh copy, a fresh venv.

The shell block between ``<!-- tour:begin -->`` and ``<!-- tour:end -->`` in README.md is
executed as it stands with bash (``set -euo pipefail``) in a copy of the project, with a new
virtual environment (``pip install`` of the copy, not editable) first on the PATH. Needs the
package index (pip), as ``make demo`` does.
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest
from tests.fresh_install import FreshInstall

ROOT = Path(__file__).resolve().parents[1]


def tour_block() -> str:
    text = (ROOT / "README.md").read_text()
    section = re.search(r"<!-- tour:begin -->\s*```sh\n(.*?)```\s*<!-- tour:end -->", text, re.S)
    assert section, "README.md has no tour block between <!-- tour:begin/end --> markers"
    return section.group(1)


@pytest.mark.slow
def test_readme_tour_runs_in_a_fresh_environment(fresh_install: FreshInstall) -> None:
    project = fresh_install.project
    done = subprocess.run(["bash", "-euo", "pipefail", "-c", tour_block()], cwd=project,
                          env=fresh_install.env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-4000:]
    out = project / "out"
    metrics = json.loads((out / "casestudy" / "metrics.json").read_text())
    fig4 = metrics["scenarios"]["fig4"]["controllers"]
    assert fig4["apd"]["error_mm"]["20"] < 1e-6 and fig4["pd"]["error_mm"]["20"] > 1.0
    for figure in ("casestudy/fig1.png", "casestudy/fig4.png", "fig4.png", "agv/trajectory.png"):
        assert (out / figure).stat().st_size > 10_000, figure
    assert "FAILS  eq21" in done.stdout  # rtloop gains says plainly which condition fails
    assert "#define" in (out / "apd_fixed.h").read_text()
    decoded = (out / "slcan.txt").read_text().splitlines()
    assert len(decoded) > 10_000 and any("TORQUE_CMD(" in line for line in decoded)
    assert all(" :: " in line for line in decoded)  # cantools decoded every logged frame
    result = json.loads((out / "agv" / "result.json").read_text())
    assert result["stopped"] is True and result["wrong_lock_events"] == 0
    assert abs(result["final_true_position_m"] - 8.0) <= 0.005
