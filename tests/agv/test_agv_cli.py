"""`rtloop agv track|decode` end to end, CSV errors, and the purity of agv/."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from agv_strategies import sample_walk

from rtloop.agv.samples import SampleFormatError, parse_samples
from rtloop.agv.manifest import load_manifest
from rtloop.tools.cli import main


def test_track_then_decode_round_trip(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "t"
    assert main(["agv", "track", "--length-m", "3", "--q-m", "0.01", "--poly", "best",
                 "--out", str(out)]) == 0
    manifest = out / "track.json"
    data = json.loads(manifest.read_text())
    assert data["n"] == 9 and len(data["code"]) == 300 and data["convention"].startswith("fib")
    assert len(list((out / "tiles").glob("*.svg"))) == 12
    track = load_manifest(str(manifest))
    velocities = [0.003] * 400 + [-0.0027] * 300
    sync, code, direction, truth = sample_walk(track, 0.2, velocities)
    csv = tmp_path / "s.csv"
    csv.write_text("sync,code,direction\n" + "".join(
        f"{s},{c},{'+1' if d > 0 else -1}\n" for s, c, d in zip(sync, code, direction)))
    capsys.readouterr()
    assert main(["agv", "decode", "--manifest", str(manifest), "--samples", str(csv)]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert rows[0] == "sample,state,position" and len(rows) == len(sync) + 1
    parsed = [r.split(",") for r in rows[1:]]
    assert parsed[0] == ["0", "NO_FIX", ""]
    locked = [(i, cell) for i, cell in truth if parsed[i][1] == "LOCKED"]
    assert len(locked) > len(truth) // 2
    assert all(int(parsed[i][2]) == cell for i, cell in locked)
    out_csv = tmp_path / "o.csv"
    assert main(["agv", "decode", "--manifest", str(manifest), "--samples", str(csv),
                 "--direction", "+1", "--out", str(out_csv)]) == 0
    assert out_csv.read_text().splitlines()[0] == "sample,state,position"


@pytest.mark.parametrize("text, message", [
    ("", "empty file"),
    ("code,sync,speed\n0,1,2\n", "line 1: header"),
    ("sync,code\n0,1\n1,x\n", "line 3: code='x' must be 0 or 1"),
    ("sync,code\n0,1,1\n", "line 2: 3 values, expected 2"),
    ("sync,code,direction\n0,1,2\n", "line 2: direction='2' must be"),
])
def test_malformed_samples_name_the_line(text: str, message: str) -> None:
    with pytest.raises(SampleFormatError, match=message):
        parse_samples(text.splitlines(), "s.csv")


def test_cli_errors_are_one_line_and_exit_2(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["agv", "track", "--length-m", "1", "--q-m", "0.01", "--poly", "4,2",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "is not primitive" in err and len(err.strip().splitlines()) == 1
    main(["agv", "track", "--length-m", "1", "--q-m", "0.01", "--out", str(tmp_path)])
    bad = tmp_path / "bad.csv"
    bad.write_text("sync,code\n0,1\n")
    capsys.readouterr()
    assert main(["agv", "decode", "--manifest", str(tmp_path / "track.json"),
                 "--samples", str(bad)]) == 2
    assert "no 'direction' column" in capsys.readouterr().err
