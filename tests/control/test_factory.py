"""The controller registry: float laws and their `_fixed` integer versions by name."""

from __future__ import annotations

import tomllib
from importlib import resources

import pytest

from rtloop.control.casestudy import SCENARIOS, run_scenario
from rtloop.control.config import ConfigError, load_config, parse_config
from rtloop.control.factory import make_regulator, regulator_names

CONFIG = load_config()


def test_every_name_builds_and_unknown_names_list_the_choices():
    for name in regulator_names():
        assert hasattr(make_regulator(name, CONFIG, true_payload_kg=0.0), "step")
    with pytest.raises(ValueError,
                       match=r"controller 'lqr' is unknown: choose one of \[.*'apd_fixed'"):
        make_regulator("lqr", CONFIG)
    with pytest.raises(ValueError, match=r"'apd_params_fixed' is unknown"):
        make_regulator("apd_params_fixed", CONFIG)


def test_fixed_adaptive_pd_by_name_tracks_the_float_law():
    fig4 = next(s for s in SCENARIOS if s.name == "fig4")
    fixed = lambda name, cfg, m: make_regulator(name + "_fixed", cfg, m)  # noqa: E731
    r_fixed, e_fixed = run_scenario(CONFIG, fig4, "apd", 2.0, factory=fixed)
    r_float, e_float = run_scenario(CONFIG, fig4, "apd", 2.0)
    assert abs(e_fixed[-1] - e_float[-1]) < 0.01 * e_float[-1] + 0.01  # mm
    assert abs(r_fixed.payload_estimate_kg[-1] - r_float.payload_estimate_kg[-1]) < 0.01


def test_fixed_table_is_validated_with_the_rest_of_the_file():
    data = tomllib.loads(resources.files("rtloop.control.data").joinpath("tomei3.toml").read_text())
    assert parse_config(data).fixed.counts_per_rev == 2 ** 20
    data["fixed"]["counts_per_rev"] = 3
    with pytest.raises(ConfigError, match="counts_per_rev"):
        parse_config(data, "arm.toml")
    del data["fixed"]
    assert parse_config(data).fixed.counts_per_rev == 2 ** 20  # the table is optional
