"""Bad configuration files and out-of-range gains give clear errors."""

from __future__ import annotations

import math
import tomllib
from importlib import resources

import pytest

from rtloop.control.config import ConfigError, load_config, parse_config
from rtloop.control.pd import PDGravity
from rtloop.control.tomei3 import Tomei3
from rtloop.control.types import TorqueLimiter


def _default() -> dict:
    return tomllib.loads(resources.files("rtloop.control.data").joinpath("tomei3.toml").read_text())


def test_shipped_file_is_the_paper():
    c = load_config()
    assert c.controller.kp == (10000.0,) * 3 and c.controller.kd == (3000.0,) * 3
    assert c.controller.ki == (100.0,) * 3
    assert (c.controller.gamma, c.controller.beta) == (0.1, 100.0)
    assert c.controller.setpoint_rad == (0.0, math.pi / 4, -math.pi / 2)
    assert c.robot.params.link_lengths_m == (0.5, 0.5)


@pytest.mark.parametrize("table, key, value, message", [
    ("controller", "kp", [10000.0, -5.0, 10000.0],
     r"\[controller\] kp\[1\] = -5.0 is out of range: expected 0 < kp <= 1e\+07"),
    ("controller", "kd", [1.0, 2.0],
     r"\[controller\] kd = \[1.0, 2.0\]: expected a list of 3 numbers"),
    ("controller", "gamma", 0.0, r"\[controller\] gamma = 0.0 is out of range: expected 0 < gamma"),
    ("controller", "beta", "fast", r"\[controller\] beta = 'fast': expected a number"),
    ("robot", "payload_kg", -1.0,
     r"\[robot\] payload_kg = -1.0 is out of range: expected 0 <= payload_kg"),
    ("robot", "torque_limit_nm", [0.0, 1.0, 1.0], r"torque_limit_nm\[0\] = 0.0 is out of range"),
    ("simulation", "substeps", 0,
     r"\[simulation\] substeps = 0: expected an integer 1 <= substeps"),
    ("simulation", "period_s", 1.0, r"\[simulation\] period_s = 1.0 is out of range"),
])
def test_out_of_range_values_name_key_value_and_range(table, key, value, message):
    data = _default()
    data[table][key] = value
    with pytest.raises(ConfigError, match=message):
        parse_config(data, "arm.toml")


def test_unknown_and_missing_keys():
    data = _default()
    data["controller"]["kpp"] = 1.0
    with pytest.raises(ConfigError,
                       match=r"unknown key\(s\) \['kpp'\] in \[controller\]; valid keys"):
        parse_config(data)
    data = _default()
    del data["controller"]["kd"]
    with pytest.raises(ConfigError, match=r"\[controller\] kd is missing"):
        parse_config(data)
    data = _default()
    del data["simulation"]
    with pytest.raises(ConfigError, match=r"missing table \[simulation\]"):
        parse_config(data)
    data = _default()
    data["robot"]["model"] = "puma560"
    with pytest.raises(ConfigError, match="model = 'puma560': expected 'tomei3'"):
        parse_config(data)


def test_malformed_and_missing_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[controller\nkp = 1")
    with pytest.raises(ConfigError, match="bad.toml: not valid TOML"):
        load_config(bad)
    with pytest.raises(ConfigError, match="cannot read configuration"):
        load_config(tmp_path / "absent.toml")


def test_controllers_and_limits_reject_bad_gains():
    with pytest.raises(ValueError, match=r"kp\[2\] = -1.0: must be finite and > 0"):
        PDGravity(Tomei3(), (1.0, 1.0, -1.0), (1.0, 1.0, 1.0), (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="kd has 2 entries: expected 3"):
        PDGravity(Tomei3(), (1.0, 1.0, 1.0), (1.0, 1.0), (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"torque_limit_nm\[1\] = nan"):
        TorqueLimiter((1.0, math.nan, 1.0))
    with pytest.raises(ValueError, match="payload_kg"):
        Tomei3(-2.0)


def test_torque_limiter_flags_the_active_limit():
    cmd = TorqueLimiter((10.0, 10.0, 10.0))((12.0, -3.0, -50.0))
    assert cmd.torque_nm == (10.0, -3.0, -10.0) and cmd.limit_active == (1, 0, -1)
