"""The vcan CiA 402 checker (check_cia402_loop.py), on the host, on an SLCAN run.

In the guest it reads candump's capture of vcan0; here the capture is the host backend's own
frame log (``?profile=cia402&log=...``: over SLCAN the host sees every frame on the bus, SDO and
NMT included), rewritten to candump -L lines. A real run passes; a foreign COB-ID, a PDO of the
wrong length, a missing SYNC and a run that did not converge fail, naming the problem.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from rtloop.tools.cli import main
from tests.hal.cia402_fixtures import drives_slcan

ROOT = Path(__file__).resolve().parents[2]
CHECK = ROOT / "tests" / "vcan" / "check_cia402_loop.py"
DURATION_S = 3.0


def _run(tmp: Path, duration_s: float) -> dict[str, Path]:
    paths = {"host": tmp / "cia402.host.log", "run": tmp / "cia402.mcap",
             "candump": tmp / "cia402.candump.log"}
    with drives_slcan("--scenario", "fig4", "--period-ms", "2.05") as (url, proc):
        assert main(["run", "--hal", f"{url}&log={paths['host']}", "--controller", "apd",
                     "--stepped", "--duration", str(duration_s), "--log", str(paths["run"]),
                     "--quiet"]) == 0
        proc.terminate()
    # candump -L lines: "(stamp) vcan0 ID#DATA", without python-can's direction suffix
    lines = paths["host"].read_text().splitlines()
    paths["candump"].write_text("".join(re.sub(r" [RT]$", "", ln).replace(" slcan0 ", " vcan0 ")
                                        + "\n" for ln in lines))
    return paths


def _check(paths: dict[str, Path], *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(CHECK), "--candump", str(paths["candump"]), "--run",
         str(paths["run"]), *extra], capture_output=True, text=True, cwd=ROOT)


def _edited(paths: dict[str, Path], tmp: Path, lines: list[str]) -> dict[str, Path]:
    bad = dict(paths, candump=tmp / "bad.candump.log")
    bad["candump"].write_text("\n".join(lines) + "\n")
    return bad


@pytest.fixture(scope="module")
def converged(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return _run(tmp_path_factory.mktemp("cia402_loop"), DURATION_S)


def test_a_real_run_passes(converged: dict[str, Path]) -> None:
    r = _check(converged)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "cia402 loop: PASS" in r.stdout
    found = re.search(r"SYNC (\d+)\); run: completed, (\d+) cycles", r.stdout)
    assert found is not None, r.stdout
    syncs, cycles = int(found.group(1)), int(found.group(2))
    assert cycles == pytest.approx(DURATION_S / 0.00205, abs=1)   # the 2.05 ms cycle_us
    assert syncs == cycles + 3                    # + first poll, zero write, deactivate


def test_a_foreign_cob_id_fails(converged: dict[str, Path], tmp_path: Path) -> None:
    lines = converged["candump"].read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if " 080#" in ln)
    stamp = lines[i].split()[0]
    # 0x381 is node 1's TPDO3: a predefined COB-ID, but the host disabled that PDO
    lines[i + 1:i + 1] = [f"{stamp} vcan0 381#0000", f"{stamp} vcan0 123#DEADBEEF"]
    r = _check(_edited(converged, tmp_path, lines))
    assert r.returncode == 1, r.stdout
    assert re.search(r"FAIL foreign: frame \d+ 381#0000: COB-ID 0x381 is no CANopen service",
                     r.stdout), r.stdout
    assert "COB-ID 0x123 is no CANopen service" in r.stdout


def test_a_pdo_of_the_wrong_length_fails(converged: dict[str, Path], tmp_path: Path) -> None:
    lines = converged["candump"].read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if " 182#" in ln)
    lines[i] = lines[i][:-2]                                # TPDO1 of node 2: 5 bytes, not 6
    r = _check(_edited(converged, tmp_path, lines))
    assert r.returncode == 1, r.stdout
    assert "TPDO1 of node 2 is 5 bytes, its mapping ['6041:0/16', '6064:0/32'] is 48 bits" \
        in r.stdout, r.stdout


def test_a_pdo_decoded_with_the_eds_default_mapping_fails(converged: dict[str, Path],
                                                          tmp_path: Path) -> None:
    # without the downloads that remap TPDO1, it is the EDS default (statusword only, 2 bytes)
    lines = [ln for ln in converged["candump"].read_text().splitlines()
             if not re.search(r" 601#2[37BF]001A", ln)]
    r = _check(_edited(converged, tmp_path, lines))
    assert r.returncode == 1, r.stdout
    assert "TPDO1 of node 1 is 6 bytes, its mapping ['6041:0/16'] is 16 bits" in r.stdout


def test_a_missing_sync_fails(converged: dict[str, Path], tmp_path: Path) -> None:
    lines = converged["candump"].read_text().splitlines()
    syncs = [k for k, ln in enumerate(lines) if " 080#" in ln]
    del lines[syncs[len(syncs) // 2]]
    r = _check(_edited(converged, tmp_path, lines))
    assert r.returncode == 1, r.stdout
    assert re.search(r"FAIL rhythm: frame \d+ 080#: SYNC \d+ follows RPDOs \{1: 2, 2: 2, 3: 2\}",
                     r.stdout), r.stdout
    assert re.search(r"FAIL SYNC: \d+ on the bus, the backend counted \d+, one per cycle", r.stdout)


def test_an_unconverged_run_fails(converged: dict[str, Path]) -> None:
    r = _check(converged, "--max-error-mm", "1")
    assert r.returncode == 1 and "FAIL run: final error 1.86" in r.stdout, r.stdout
