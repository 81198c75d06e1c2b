"""The vcan closed-loop checker (check_closed_loop.py), on the host, on an SLCAN run.

In the guest it reads candump's capture of vcan0; here the capture is made from the host's own
frame log (same frames, candump -L format), so the checker's verdicts are tested without a VM:
a converged run passes, a corrupted frame or an unconverged run fails, naming the problem.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.hal.can_fixtures import firmware_slcan
from rtloop.tools.cli import main

ROOT = Path(__file__).resolve().parents[2]
CHECK = ROOT / "tests" / "vcan" / "check_closed_loop.py"


def _run(tmp: Path, name: str, duration_s: float) -> dict[str, Path]:
    paths = {"host": tmp / f"{name}.host.log", "run": tmp / f"{name}.npz",
             "candump": tmp / f"{name}.candump.log"}
    with firmware_slcan("--lockstep", "--scenario", "fig4") as fw:
        main(["run", "--hal", f"{fw.url}?log={paths['host']}", "--controller", "apd",
              "--stepped", "--duration", str(duration_s), "--log", str(paths["run"]), "--quiet"])
    # candump -L lines: "(stamp) vcan0 ID#DATA", without python-can's direction suffix
    lines = paths["host"].read_text().splitlines()
    paths["candump"].write_text("".join(re.sub(r" [RT]$", "", ln).replace(" slcan0 ", " vcan0 ")
                                        + "\n" for ln in lines))
    return paths


def _check(paths: dict[str, Path]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(CHECK), "--dbc", str(ROOT / "hal" / "wire" / "rtloop.dbc"),
         "--candump", str(paths["candump"]), "--host-log", str(paths["host"]),
         "--run", str(paths["run"])], capture_output=True, text=True, cwd=ROOT)


@pytest.fixture(scope="module")
def converged(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return _run(tmp_path_factory.mktemp("closed_loop"), "fig4", 5.0)


def test_a_converged_run_passes(converged: dict[str, Path]) -> None:
    r = _check(converged)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "closed loop: PASS" in r.stdout and "run: completed, 5001 cycles" in r.stdout


def test_a_corrupt_frame_in_the_capture_fails(converged: dict[str, Path], tmp_path: Path) -> None:
    lines = converged["candump"].read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if " 112#" in ln)
    head, data = lines[i].split("#")
    lines[i] = f"{head}#{data[:2]}{int(data[2], 16) ^ 1:X}{data[3:]}"  # flip a counter bit
    bad = dict(converged, candump=tmp_path / "bad.candump.log")
    bad["candump"].write_text("\n".join(lines) + "\n")
    r = _check(bad)
    assert r.returncode == 1 and "FAIL candump: 1 frames fail the E2E CRC" in r.stdout


def test_an_unconverged_run_fails(tmp_path: Path) -> None:
    r = _check(_run(tmp_path, "short", 1.0))
    assert r.returncode == 1
    assert re.search(r"FAIL run: final error [\d.]+ mm, expected < 0.1 mm", r.stdout), r.stdout
