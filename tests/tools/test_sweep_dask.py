"""`rtloop sweep --executor tcp://...` on a Dask cluster gives the local run's results."""

from __future__ import annotations

import json

import pytest

from rtloop.control.config import load_config
from rtloop.control.sweep import SweepSpec, parse_axis, parse_random_axis
from rtloop.tools.cli import main
from rtloop.tools.sweep import execute

distributed = pytest.importorskip("distributed", reason="the cluster extra: "
                                  "pip install 'rtloop[cluster]'")

CONFIG = load_config()


@pytest.fixture(scope="module")
def scheduler():
    """Two in-process workers behind a real TCP scheduler on loopback."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def test_a_dask_cluster_gives_the_results_of_the_local_pool(scheduler):
    assert scheduler.startswith("tcp://127.0.0.1:")
    spec = SweepSpec("apd", (parse_axis("gamma=0.05,0.5"), parse_axis("duration_s=1,2")),
                     (parse_random_axis("payload_kg=0:10"),), samples=2, seed=3)
    local = execute(spec, CONFIG, processes=1, chunk=3)
    assert execute(spec, CONFIG, executor=scheduler, chunk=2) == local


def test_the_cli_on_the_cluster_writes_the_same_table(scheduler, tmp_path):
    argv = ["sweep", "--controller", "pd", "--grid", "kp_scale=0.5,1", "--grid",
            "initial_error_mm=24,412", "--duration", "1", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "a"), "--processes", "1"]) == 0
    assert main([*argv, "--out", str(tmp_path / "b"), "--executor", scheduler]) == 0
    a, b = (json.loads((tmp_path / d / "sweep.json").read_text()) for d in "ab")
    assert a["rows"] == b["rows"] and b["executor"] == scheduler


def test_no_scheduler_at_the_address_is_one_line(tmp_path, capsys):
    assert main(["sweep", "--controller", "pd", "--duration", "1", "--out", str(tmp_path),
                 "--executor", "tcp://127.0.0.1:9", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no Dask scheduler answers there" in err and err.count("\n") == 1
