"""The [drive] table (the drive's own limits) and the finite torque limits of every shipped
configuration; the paper's limit leaves the case study as it was."""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from rtloop.control.casestudy import SCENARIOS, run_scenario
from rtloop.control.config import ConfigError, load_config, parse_config

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = [None, *sorted((ROOT / "examples").glob("*.toml"))]


def _default() -> dict:
    return tomllib.loads(resources.files("rtloop.control.data").joinpath("tomei3.toml").read_text())


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: "tomei3.toml" if p is None else p.name)
def test_every_shipped_configuration_has_finite_limits(path: Path | None) -> None:
    c = load_config(path)
    assert all(math.isfinite(x) and x > 0 for x in c.robot.torque_limit_nm)
    assert c.drive is not None and c.drive.torque_ramp_s > 0
    assert all(lo < hi for lo, hi in zip(c.drive.position_min_rad, c.drive.position_max_rad))
    # the set point is inside the travel
    assert all(lo < q < hi for lo, q, hi in zip(c.drive.position_min_rad,
                                                c.controller.setpoint_rad,
                                                c.drive.position_max_rad))


def test_a_file_without_a_drive_table_still_loads() -> None:
    data = _default()
    del data["drive"]
    assert parse_config(data, "old.toml").drive is None


@pytest.mark.parametrize("key, value, message", [
    ("position_min_rad", [-1.0, 2.0, -1.0],
     r"\[drive\] position_min_rad\[1\] = 2.0 is not below position_max_rad\[1\] = 2.0"),
    ("position_max_rad", [1.0, math.inf, 1.0],
     r"\[drive\] position_max_rad\[1\] = inf is out of range"),
    ("velocity_limit_rad_s", [5.0, 5.0, 0.0],
     r"\[drive\] velocity_limit_rad_s\[2\] = 0.0 is out of range: expected 0 <"),
    ("velocity_limit_rad_s", [5.0, math.nan, 5.0], r"velocity_limit_rad_s\[1\] = nan"),
    ("torque_ramp_s", -0.01, r"\[drive\] torque_ramp_s = -0.01 is out of range"),
    ("torque_ramp_s", "slow", r"\[drive\] torque_ramp_s = 'slow': expected a number"),
    ("speed", 1.0, r"unknown key\(s\) \['speed'\] in \[drive\]"),
])
def test_bad_drive_values_name_the_key(key: str, value: object, message: str) -> None:
    data = _default()
    if key == "position_min_rad":
        data["drive"]["position_max_rad"] = [1.0, 2.0, 1.0]
    data["drive"][key] = value
    with pytest.raises(ConfigError, match=message):
        parse_config(data, "x.toml")


def test_the_paper_torque_limit_leaves_the_case_study_unchanged() -> None:
    limited = load_config()
    data = _default()
    data["robot"]["torque_limit_nm"] = [math.inf] * 3
    free = parse_config(data, "inf.toml")
    for sc in SCENARIOS:
        for controller in ("pd", "pid", "apd"):
            a, _ = run_scenario(limited, sc, controller, 0.3)
            b, _ = run_scenario(free, sc, controller, 0.3)
            assert np.array_equal(a.torque_nm, b.torque_nm), (sc.name, controller)
            assert np.abs(a.torque_nm).max() < min(limited.robot.torque_limit_nm)
