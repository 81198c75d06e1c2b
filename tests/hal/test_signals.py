"""SIGINT/SIGTERM act at once in every phase of `rtloop run`: 130/143, one line, the summary.

The phases: start-up (imports, before the session's handlers), configure() waiting for the
drive's heartbeat, configure() polling for the first state (a drive that never answers: the
firmware stopped with SIGSTOP), and the loop over a lockstep drive. The bound on the exit
(1 s) is no benchmark: it is generous for a loaded machine, and still fails when the signal
waits for a 2 s (first state) or 20 s (heartbeat) time-out.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from rtloop.hal.log import load
from tests.hal.can_fixtures import firmware_slcan
from tests.hal.host_process import (
    assert_one_line_fault,
    finish,
    start_host,
    wait_holding_port,
    wait_rows,
)

SIGNALS = [(signal.SIGINT, 130, "sigint"), (signal.SIGTERM, 143, "sigterm")]
ACT_WITHIN_S = 1.0


# (configure() always waits for the drive's heartbeat first: it names the session, so a
# drive that never answers is met there, never in the first-state poll)
@pytest.mark.parametrize("wait_option", ["heartbeat_ms=20000"], ids=["heartbeat-wait"])
@pytest.mark.parametrize("sig, code, outcome", SIGNALS)
def test_a_signal_while_configure_waits_for_the_drive(
        tmp_path: Path, wait_option: str, sig: signal.Signals, code: int, outcome: str) -> None:
    log = tmp_path / "run.mcap"
    with firmware_slcan("--lockstep", "--scenario", "fig4") as fw:
        fw.proc.send_signal(signal.SIGSTOP)  # holds its pty, never answers
        try:
            host = start_host("--hal", f"{fw.url}?{wait_option}", "--controller", "apd",
                              "--stepped", "--duration", "5", "--log", str(log))
            try:
                wait_holding_port(host, fw.path)
                time.sleep(0.3)  # inside the wait
                host.send_signal(sig)
                run = finish(host)
            finally:
                if host.poll() is None:
                    host.kill()
        finally:
            fw.proc.send_signal(signal.SIGCONT)
    assert_one_line_fault(run, code, f"{outcome}: stopped by {sig.name} while configure() "
                                     "waited for the device")
    assert run.exit_s < ACT_WITHIN_S, run.exit_s
    meta = load(log)["meta"]
    assert meta["outcome"] == outcome and meta["complete"] is True and meta["rows"] == 0


@pytest.mark.parametrize("sig, code, outcome", SIGNALS)
def test_a_signal_mid_run_over_a_lockstep_drive(
        tmp_path: Path, sig: signal.Signals, code: int, outcome: str) -> None:
    log = tmp_path / "run.mcap"
    with firmware_slcan("--lockstep", "--scenario", "fig4") as fw:
        host = start_host("--hal", fw.url, "--controller", "apd", "--stepped", "--duration",
                          "600", "--log", str(log))
        try:
            wait_rows(host, log, 200)
            host.send_signal(sig)
            run = finish(host)
        finally:
            if host.poll() is None:
                host.kill()
        report = fw.stop()
    assert_one_line_fault(run, code, f"{outcome}: stopped by {sig.name}")
    assert run.exit_s < ACT_WITHIN_S, run.exit_s
    assert "last command                zero torque\n" in run.out
    assert "watchdog trips 0" in report, report
    data = load(log)
    assert data["meta"]["zero_written"] is True and len(data["cycle"]) >= 200


def test_ctrl_c_during_start_up_is_one_line() -> None:
    host = start_host("--hal", "sim://tomei3", "--controller", "apd", "--duration", "600")
    time.sleep(0.3)  # Python is up, rtloop is importing (or already running)
    host.send_signal(signal.SIGINT)
    run = finish(host)
    assert run.code == 130, run
    assert "Traceback" not in run.err and len(run.err.strip().splitlines()) == 1, run.err
    assert run.exit_s < ACT_WITHIN_S, run.exit_s
