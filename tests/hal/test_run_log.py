"""The recorder and the .npz log: chunked buffers, atomic rewrites, loadable at any time."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from rtloop.hal.log import LogWriter, export_csv, load_log
from rtloop.hal.recorder import Recorder

FIELDS = {"k": ((), "i8"), "x": ((2,), "f8"), "ok": ((), "?")}


def _fill(rec: Recorder, n: int) -> None:
    for k in range(n):
        i, c = rec.row, rec.cur
        c["k"][i] = k
        c["x"][i] = (k, -k)
        c["ok"][i] = k % 2 == 0
        rec.commit()


def test_recorder_concatenates_chunks_in_order() -> None:
    rec = Recorder(FIELDS, chunk_rows=4)
    _fill(rec, 10)
    a = rec.arrays()
    assert rec.rows == 10 and len(rec.chunks) == 2
    assert list(a["k"]) == list(range(10)) and a["x"].shape == (10, 2)
    assert list(rec.arrays(completed_only=True)["k"]) == list(range(8))
    assert np.isnan(rec.cur["x"][rec.row]).all()  # unwritten float rows are NaN, not garbage
    assert Recorder(FIELDS).arrays()["x"].shape == (0, 2)
    with pytest.raises(ValueError, match="chunk_rows"):
        Recorder(FIELDS, chunk_rows=0)


def test_log_is_loadable_from_creation_to_close(tmp_path: Path) -> None:
    path = tmp_path / "run.npz"
    rec = Recorder(FIELDS, chunk_rows=4)
    w = LogWriter(path, rec, {"url": "sim://tomei3"},
                  derive=lambda a: {"y": a["x"][:, 0] * 2}, flush_every_s=0)
    arrays, meta = load_log(path)
    assert len(arrays["k"]) == 0 and meta["complete"] is False
    _fill(rec, 6)
    w._write(completed_only=True)  # what the thread does at each flush
    arrays, meta = load_log(path)
    assert list(arrays["k"]) == [0, 1, 2, 3] and meta["rows"] == 4
    w.close({"outcome": "completed"})
    arrays, meta = load_log(path)
    assert list(arrays["k"]) == list(range(6)) and list(arrays["y"]) == [0, 2, 4, 6, 8, 10]
    assert meta == dict(meta, url="sim://tomei3", outcome="completed", complete=True, rows=6)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]  # no temp file left
    with np.load(path) as data:  # plain numpy, no pickle
        assert data["x"].shape == (6, 2)


def test_writer_thread_flushes_completed_chunks(tmp_path: Path) -> None:
    path = tmp_path / "run.npz"
    rec = Recorder(FIELDS, chunk_rows=2)
    w = LogWriter(path, rec, {}, flush_every_s=0.01)
    w.start()
    _fill(rec, 5)
    for _ in range(500):
        if len(load_log(path)[0]["k"]) == 4:
            break
        w._stop.wait(0.01)
    assert list(load_log(path)[0]["k"]) == [0, 1, 2, 3]
    w.close()
    assert len(load_log(path)[0]["k"]) == 5


def test_log_errors_are_clear(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="does not exist"):
        LogWriter(tmp_path / "nope" / "run.npz", Recorder(FIELDS), {})
    with pytest.raises(ValueError, match="flush_every_s"):
        LogWriter(tmp_path / "run.npz", Recorder(FIELDS), {}, flush_every_s=-1)


def test_csv_export(tmp_path: Path) -> None:
    rec = Recorder(FIELDS, chunk_rows=4)
    _fill(rec, 3)
    export_csv(rec.arrays(), tmp_path / "run.csv")
    rows = list(csv.reader(open(tmp_path / "run.csv")))
    assert rows[0] == ["k", "x[0]", "x[1]", "ok"]
    assert rows[3] == ["2", "2.0", "-2.0", "True"]
