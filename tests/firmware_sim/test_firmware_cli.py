"""`rtloop firmware`: bad arguments are one-line errors (exit 2) before any I/O."""

from __future__ import annotations

import pytest

from rtloop.tools.cli import main


@pytest.mark.parametrize("argv, message", [
    (["--bus", "virtual://x"], "virtual:// is python-can's in-process bus"),
    (["--bus", "vcan0"], "bus URL 'vcan0' is malformed: expected socketcan://CHANNEL"),
    (["--bus", "socketcan://nosuch9"], "cannot open channel 'nosuch9'"),
    (["--slcan-pty", "--fault", "drop:every=0"], "every=0 must be >= 1"),
    (["--slcan-pty", "--fault", "warp:x=1"], "unknown kind 'warp'"),
    (["--slcan-pty", "--q-init", "1,2"], "--q-init '1,2': expected three"),
    (["--slcan-pty", "--scenario", "fig4", "--payload-kg", "1"], "--scenario fig4 sets"),
    (["--slcan-pty", "--watchdog-ms", "-1"],
     "argument --watchdog-ms: '-1' is out of range: expected 0 < MS"),
    (["--slcan-pty", "--counts-per-rev", "0"],
     "argument --counts-per-rev: '0' is out of range: expected an integer, 1 <= N"),
    (["--slcan-pty", "--payload-kg", "-3"],
     "argument --payload-kg: '-3' is out of range: expected 0 <= KG <= 1000 (kg)"),
    (["--slcan-pty", "--duration", "-1"],
     "argument --duration: '-1' is out of range: expected S >= 0"),
    (["--slcan-pty", "--period-ms", "0"],
     "argument --period-ms: '0' is out of range: expected 0.01 <= MS <= 1000 (ms)"),
    (["--slcan-pty", "--max-delta-counter", "20"],
     "argument --max-delta-counter: '20' is out of range"),
    (["--slcan-pty", "--config", "/nonexistent.toml"], "nonexistent.toml"),
])
def test_bad_arguments_exit_2_with_one_line(argv: list[str], message: str,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["firmware", *argv]) == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and err.startswith("rtloop firmware: error: ")
    assert message in err, err
    assert "slcan pty" not in out          # validated before the pty was opened


@pytest.mark.parametrize("argv", [[], ["--bus", "socketcan://vcan0", "--slcan-pty"],
                                  ["--slcan-pty", "--q-init", "0,0,0",
                                   "--initial-error-mm", "5"],
                                  ["--slcan-pty", "--plant", "puma560"]])
def test_usage_errors_from_argparse(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["firmware", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rtloop firmware: error: ")
    assert "(see rtloop firmware --help)" in err


def test_duration_run_exits_0_with_report(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["firmware", "--slcan-pty", "--duration", "0.3", "--fault",
                 "drive-fault:after=0.1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("slcan pty: /dev/pts/")
    assert any("firmware: paced" in line for line in out)
    assert any("IDLE -> FAULT (DRIVE_FAULT, channel 0)" in line for line in out)


def test_firmware_priority_and_cpu_are_applied_to_the_node_loop() -> None:
    import os
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-m", "rtloop.tools.cli", "firmware", "--slcan-pty",
                           "--lockstep", "--duration", "0.3", "--cpu", "0", "--priority", "10"],
                          capture_output=True, text=True, timeout=60, env=os.environ)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("slcan pty: ") and lines[1].startswith("firmware: ")
    assert "real-time affinity: on (CPU 0)" in lines
    assert any(line.startswith("real-time SCHED_FIFO: ") for line in lines)
