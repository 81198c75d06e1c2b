"""Misspelt keys are named as unknown with the closest key; [tracking] is optional; --set."""

from __future__ import annotations

import tomllib
from importlib import resources

import pytest

from rtloop.control.config import ConfigError, apply_override, load_config, parse_config
from rtloop.control.stability import check_conditions


def _default() -> dict:
    return tomllib.loads(resources.files("rtloop.control.data").joinpath("tomei3.toml").read_text())


@pytest.mark.parametrize("table, good, bad", [
    ("controller", "gamma", "gama"),
    ("controller", "kp", "kpp"),
    ("simulation", "substeps", "substep"),
    ("tracking", "slotine_li_beta", "slotine_li_bta"),
])
def test_a_misspelt_key_is_unknown_with_the_closest_known_key(table, good, bad):
    data = _default()
    data[table][bad] = data[table].pop(good)
    with pytest.raises(ConfigError) as info:
        parse_config(data, "arm.toml")
    message = str(info.value)
    assert "unknown key" in message and repr(bad) in message
    assert f"did you mean {good!r}" in message
    assert "is missing" not in message


def test_a_misspelt_table_is_unknown_with_the_closest_table():
    data = _default()
    data["trackin"] = data.pop("tracking")
    with pytest.raises(ConfigError, match=r"unknown key 'trackin' in the top level: did you "
                                          r"mean 'tracking'\?"):
        parse_config(data, "arm.toml")


def test_a_configuration_without_tracking_needs_no_tracking_table():
    data = _default()
    del data["tracking"]
    config = parse_config(data, "regulate.toml")
    assert config.tracking is None
    names = [c["name"] for c in check_conditions(config)["conditions"]]
    assert names == ["theorem2", "theorem3", "eq21"]  # no Theorem 5 without tracking gains


def test_overrides_are_typed_like_the_toml_value(tmp_path):
    config = load_config(None, ["controller.gamma=0.01", "controller.kp=[2e4, 2e4, 3e4]",
                                "simulation.substeps=4", "robot.parameters.b_0kg=[190, 53]"])
    assert config.controller.gamma == 0.01
    assert config.controller.kp == (2e4, 2e4, 3e4)
    assert config.simulation.substeps == 4
    assert config.robot.params.b_0kg == (190.0, 53.0)
    assert load_config().controller.gamma == 0.1  # the file itself is untouched


@pytest.mark.parametrize("item, message", [
    ("controller.gama=0.01", r"unknown key\(s\) \['gama'\] in \[controller\]; valid keys: "
                             r".*; did you mean 'gamma'\? \(with --set controller.gama=0.01\)"),
    ("controler.gamma=0.01", r"no table \[controler\]; did you mean 'controller'\?"),
    ("controller.gamma=abc", r"\[controller\] gamma = 'abc': expected a number in s"),
    ("controller.gamma=-1", r"\[controller\] gamma = -1.0 is out of range"),
    ("controller.kp=[1, 2]", r"\[controller\] kp = \[1, 2\]: expected a list of 3 numbers"),
    ("simulation.substeps=1.5", r"\[simulation\] substeps = 1.5: expected an integer"),
    ("gamma=0.1", r"expected section.key=value"),
    ("controller.gamma", r"expected section.key=value"),
])
def test_a_bad_override_is_one_clear_error(item, message):
    with pytest.raises(ConfigError, match=message):
        load_config(None, [item])


def test_an_override_reaches_a_nested_table_only_if_it_exists():
    data = _default()
    apply_override(data, "robot.parameters.b_0kg=[1, 2]")
    assert data["robot"]["parameters"]["b_0kg"] == [1, 2]
    with pytest.raises(ConfigError, match=r"no table \[robot.parameter\]; did you mean "
                                          r"'parameters'\?"):
        apply_override(data, "robot.parameter.b_0kg=[1, 2]")


def test_fixed_table_names_the_closest_key_too():
    data = _default()
    data["fixed"]["count_per_rev"] = data["fixed"].pop("counts_per_rev")
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['count_per_rev'\] in \[fixed\]; "
                                          r"valid keys: .*; did you mean 'counts_per_rev'\?$"):
        parse_config(data)
