"""Options the vcan steps use to be quick in a slow guest: `rtloop agv drive --no-figure` and
`rtloop firmware --profile cia402 --watchdog-ms` (the SYNC watchdog's wall-time floor)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rtloop.agv.layout import build_track
from rtloop.agv.manifest import write_manifest
from rtloop.tools.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_agv_drive_no_figure_writes_the_result_only(tmp_path: Path) -> None:
    manifest = tmp_path / "track.json"
    write_manifest(build_track([12.0], 0.01), manifest)
    out = tmp_path / "out"
    assert main(["agv", "drive", "--track", str(manifest), "--destination-m", "1",
                 "--out", str(out), "--no-figure"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["result.json"]


def test_cia402_firmware_takes_a_sync_watchdog_floor() -> None:
    r = subprocess.run([sys.executable, "-m", "rtloop.tools.cli", "firmware", "--profile",
                        "cia402", "--slcan-pty", "--lockstep", "--watchdog-ms", "5000",
                        "--duration", "0.2"], capture_output=True, text=True, cwd=ROOT,
                       timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "lockstep 1 ms, SYNC watchdog floor 5000 ms" in r.stdout, r.stdout


def test_cia402_firmware_still_refuses_a_host_heartbeat_option(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["firmware", "--profile", "cia402", "--slcan-pty", "--host-heartbeat-ms",
                 "100"]) == 2
    assert "--host-heartbeat-ms is an rtloop-profile option" in capsys.readouterr().err
