"""Outputs checked before the work, and numbers that are numbers (issue 12, classes 3 and 5):
`rtloop agv drive|track|decode` and the AGV options of `rtloop firmware` refuse with exit code
2 and one line naming the option, before anything runs."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from rtloop.agv.layout import build_track
from rtloop.agv.manifest import write_manifest
from rtloop.tools.cli import main


@pytest.fixture(scope="module")
def manifest(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("inputs") / "track.json"
    write_manifest(build_track([12.0], 0.01), path)
    return path


def refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    t0 = time.monotonic()
    try:
        code = main(argv)
    except SystemExit as exc:                          # argparse's usage error
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1, (code, err)
    assert time.monotonic() - t0 < 5.0 and "stop_reason" not in out   # nothing ran
    return err


def blocker(tmp_path: Path) -> Path:
    f = tmp_path / "a_file"
    f.write_text("not a directory\n")
    return f


@pytest.mark.parametrize("where, match", [
    (lambda p: blocker(p), "exists and is not a directory"),
    (lambda p: blocker(p) / "sub", "cannot write there"),
])
def test_agv_drive_out_that_cannot_be_written_is_refused_before_the_run(
        manifest: Path, tmp_path: Path, where: object, match: str,
        capsys: pytest.CaptureFixture[str]) -> None:
    out = where(tmp_path)  # type: ignore[operator]
    err = refused(["agv", "drive", "--track", str(manifest), "--destination-m", "8",
                   "--out", str(out)], capsys)
    assert f"--out {out}" in err and match in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_agv_drive_out_in_a_read_only_place(manifest: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        err = refused(["agv", "drive", "--track", str(manifest), "--destination-m", "8",
                       "--out", str(ro / "o")], capsys)
    finally:
        ro.chmod(0o700)
    assert "cannot write there" in err


def test_agv_drive_creates_and_probes_a_nested_out(manifest: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "a" / "b"
    assert main(["agv", "drive", "--track", str(manifest), "--destination-m", "1",
                 "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "trajectory.png"]


def test_agv_track_and_decode_outputs_are_checked_first(manifest: Path, tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]
                                                        ) -> None:
    f = blocker(tmp_path)
    err = refused(["agv", "track", "--length-m", "3", "--q-m", "0.01", "--out", str(f)], capsys)
    assert f"--out {f}: exists and is not a directory" in err
    samples = tmp_path / "s.csv"
    samples.write_text("sync,code\n0,1\n")
    for out, match in ((tmp_path, "is a directory"),
                       (f / "x.csv", "exists and is not a directory")):
        err = refused(["agv", "decode", "--manifest", str(manifest), "--samples",
                       str(samples), "--direction", "+1", "--out", str(out)], capsys)
        assert f"--out {out}" in err and match in err


@pytest.mark.parametrize("option, value", [
    ("--destination-m", "nan"), ("--destination-m", "-1"), ("--destination-m", "inf"),
    ("--obstacle-at-m", "nan"), ("--obstacle-at-m", "-inf"), ("--start-m", "-0.5"),
    ("--start-m", "nan"), ("--seed", "-1"), ("--seed", "1.5"), ("--max-time-s", "0"),
    ("--max-time-s", "nan"), ("--max-time-s", "-3"), ("--wheel-error-pct", "nan"),
    ("--wheel-error-pct", "50"), ("--wheelbase-error-pct", "inf"), ("--slip-std", "-0.1"),
    ("--slip-std", "nan"),
])
def test_agv_drive_numbers_that_are_not_numbers(manifest: Path, tmp_path: Path, option: str,
                                                value: str,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["agv", "drive", "--track", str(manifest), "--out", str(tmp_path / "o")]
    if option != "--destination-m":
        argv += ["--destination-m", "8"]
    err = refused([*argv, f"{option}={value}"], capsys)
    assert f"argument {option}: '{value}'" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("option, value", [
    ("--obstacle-at-m", "nan"), ("--obstacle-at-m", "-1"), ("--obstacles", "nan"),
    ("--obstacles", "1,-2"), ("--obstacles", "inf"), ("--seed", "-1"), ("--seed", "x"),
    ("--seed", "1.5"),
])
def test_firmware_agv_numbers_that_are_not_numbers(manifest: Path, option: str, value: str,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    err = refused(["firmware", "--slcan-pty", "--plant", "agv", "--track", str(manifest),
                   f"{option}={value}"], capsys)
    assert option in err and value in err
    assert "slcan pty" not in err


def test_zero_where_zero_is_documented(manifest: Path, tmp_path: Path) -> None:
    """--duration 0 (until a signal), --spin-us 0 and --seed 0 parse: zero is not refused
    where it means something."""
    import argparse

    from rtloop.tools import firmware

    p = argparse.ArgumentParser()
    firmware.add_arguments(p)
    args = p.parse_args(["--slcan-pty", "--plant", "agv", "--track", str(manifest),
                         "--duration", "0", "--spin-us", "0", "--seed", "0"])
    assert (args.duration, args.spin_us, args.seed) == (0.0, 0.0, 0)
    firmware._agv(args)
