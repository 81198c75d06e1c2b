"""[fixed] settings and the derivation: bad values are rejected naming the value and why."""

from __future__ import annotations

import dataclasses

import pytest

from rtloop.control.config import ConfigError, load_config
from rtloop.control.fixed import FixedConfig, FixedConfigError, derive, fixed_config_from_dict

CONFIG = load_config()


def _with_controller(**changes):
    return dataclasses.replace(CONFIG, controller=dataclasses.replace(CONFIG.controller,
                                                                      **changes))


def test_defaults_and_a_full_table():
    assert fixed_config_from_dict(None) == FixedConfig()
    cfg = fixed_config_from_dict({"counts_per_rev": 1 << 23, "torque_unit_nm": 1e-4,
                                  "velocity_frac_bits": 4, "period_s": 0.002})
    assert cfg.counts_per_rev == 1 << 23 and cfg.torque_unit_nm == 1e-4 and cfg.period_s == 0.002


@pytest.mark.parametrize("table, message", [
    ({"counts_per_rev": 7}, r"\[fixed\] counts_per_rev = 7 is out of range: expected 1024 <= "
                            r"counts_per_rev <= 2.68435e\+08 \(encoder counts per revolution\)"),
    ({"counts_per_rev": 1048576.0}, r"counts_per_rev = 1048576.0: expected an integer"),
    ({"torque_unit_nm": "1 mNm"}, r"torque_unit_nm = '1 mNm': expected a number"),
    ({"trig_table_bits": True}, r"trig_table_bits = True: expected an integer"),
    ({"period_s": float("nan")}, r"period_s = nan is out of range"),
    ({"count_per_rev": 4096}, r"unknown key\(s\) \['count_per_rev'\] in \[fixed\]; valid keys"),
])
def test_bad_tables_are_rejected_with_key_value_and_range(table, message):
    with pytest.raises(FixedConfigError, match=message):
        fixed_config_from_dict(table, "arm.toml")


def test_the_error_is_a_config_error_and_a_value_error():
    assert issubclass(FixedConfigError, ConfigError) and issubclass(FixedConfigError, ValueError)


def test_a_gain_that_overflows_an_int32_is_rejected():
    # b1 = 213.7 N m at 1e-8 N m per unit is 2.1e10 units: more than an int32 holds.
    with pytest.raises(FixedConfigError,
                       match=r"gravity_nominal\[b1\] = 2\.13675e\+10 torque units does not fit "
                             r"an int32 even with 0 fraction bits"):
        derive(CONFIG, FixedConfig(torque_unit_nm=1e-8))


def test_a_gain_that_loses_its_precision_is_rejected():
    with pytest.raises(FixedConfigError,
                       match=r"gamma_v = .* keeps only \d+ significant bit\(s\) .* fewer than "
                             r"min_constant_bits = 8"):
        derive(_with_controller(gamma=1e-9), FixedConfig(velocity_frac_bits=24,
                                                         counts_per_rev=1 << 28,
                                                         max_speed_rad_s=0.01))


def test_a_torque_unit_coarser_than_one_count_of_kp_is_rejected():
    with pytest.raises(FixedConfigError, match=r"torque_unit_nm = 0.1 N m is coarser than the "
                                               r"torque of a one-count position error"):
        derive(CONFIG, FixedConfig(torque_unit_nm=0.1))


def test_a_speed_envelope_the_wire_velocity_cannot_carry_is_rejected():
    with pytest.raises(FixedConfigError, match=r"max_speed_rad_s = 100 rad/s is .* velocity LSB: "
                                               r"does not fit the int32 wire velocity"):
        derive(CONFIG, FixedConfig(max_speed_rad_s=100.0))


def test_a_payload_envelope_beyond_the_estimate_format_is_rejected():
    with pytest.raises(FixedConfigError, match=r"max_payload_kg = 200 kg does not fit Q.24"):
        derive(CONFIG, FixedConfig(max_payload_kg=200.0))


def test_an_adaptation_dead_zone_is_rejected():
    with pytest.raises(FixedConfigError, match=r"adaptation step of a one-count error .* is below "
                                               r"the integrator LSB"):
        derive(_with_controller(beta=1e-6), FixedConfig(adaptation_extra_bits=0))


def test_a_finite_torque_limit_beyond_the_output_word_is_rejected():
    robot = dataclasses.replace(CONFIG.robot, torque_limit_nm=(5e6, 5e6, 5e6))
    with pytest.raises(FixedConfigError, match=r"torque_limit_nm\[0\] = 5e\+06 N m .* does not fit "
                                               r"the int32 torque output"):
        derive(dataclasses.replace(CONFIG, robot=robot))


def test_the_shipped_configuration_derives_and_the_set_point_is_exact_in_counts():
    d = derive(CONFIG)
    assert d.setpoint_counts == (0, 1 << 17, -(1 << 18))  # pi/4 and -pi/2 at 2^20 counts/rev
    assert d.period_s == CONFIG.simulation.period_s
    assert all(abs(c.error) <= c.fmt.lsb / 2 for c in d.constants.values())
    assert all(c.fmt.fits(c.raw) for c in d.constants.values())
