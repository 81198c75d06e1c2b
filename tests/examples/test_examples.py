"""The shipped example configurations load, validate and mean what examples/README.md says."""

from __future__ import annotations

import json
import runpy
import shutil
from pathlib import Path

from rtloop.agv.manifest import load_manifest
from rtloop.control.config import load_config
from rtloop.control.stability import check_conditions

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_paper_arm_is_the_shipped_default():
    assert load_config(EXAMPLES / "paper_arm.toml").controller == load_config().controller
    assert load_config(EXAMPLES / "paper_arm.toml").robot == load_config().robot


def test_light_arm_satisfies_every_condition():
    cfg = load_config(EXAMPLES / "light_arm.toml")
    report = check_conditions(cfg)
    assert all(c["holds"] for c in report["conditions"]), report["conditions"]
    assert cfg.robot.torque_limit_nm == (400.0,) * 3


def test_loop_with_branch_manifest_is_current(tmp_path):
    track = load_manifest(EXAMPLES / "agv_loop_with_branch" / "track.json")
    assert [s.name for s in track.segments] == ["loop_east", "loop_west", "branch"]
    assert track.junctions == ((0, 1), (1, 0), (0, 2)) and not track.junction_conflicts()
    copy = tmp_path / "make_track.py"
    shutil.copy(EXAMPLES / "agv_loop_with_branch" / "make_track.py", copy)
    runpy.run_path(str(copy), run_name="__main__")
    assert json.loads((tmp_path / "track.json").read_text()) == json.loads(
        (EXAMPLES / "agv_loop_with_branch" / "track.json").read_text())
