"""The ``[fixed]`` settings of the integer controllers: wire scales, formats, period, envelope.

Every key is optional (the defaults are the dataclass defaults). Errors name the
table, the key, the value and the valid range, like ``[fixed] counts_per_rev = 7 is
out of range: expected 1024 <= counts_per_rev <= 268435456 (encoder counts per
revolution)``. Unknown keys are rejected with the list of valid ones.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from rtloop.control.errors import ConfigError, closest_hint


class FixedConfigError(ConfigError):
    """A ``[fixed]`` setting, or a constant derived from it, is out of range."""


@dataclass(frozen=True)
class FixedConfig:
    """Settings of the integer controllers (see docs/fixed-point.md)."""

    counts_per_rev: int = 1 << 20      # encoder counts per joint revolution (wire position)
    velocity_frac_bits: int = 8        # wire velocity: counts/s in Q.8 (int32)
    torque_unit_nm: float = 1e-3       # wire torque: one LSB = 1 mN m (int32)
    accumulator_frac_bits: int = 16    # torque accumulator: torque units in Q.16 (int64)
    payload_frac_bits: int = 24        # payload estimate used by the torque: kg in Q7.24
    adaptation_extra_bits: int = 16    # integrator: kg in Q.(24+16) (int64)
    trig_table_bits: int = 12          # cos table of 2^12 + 1 entries
    trig_frac_bits: int = 30           # cos in Q1.30
    period_s: float | None = None      # fixed step period; None: the [simulation] period_s
    period_tolerance_s: float = 1e-9   # |dt - period_s| allowed at run time
    max_speed_rad_s: float = 20.0      # envelope: |qd| the formats must carry
    max_payload_kg: float = 100.0      # envelope: |payload estimate| the formats must carry
    min_constant_bits: int = 8         # significant bits every derived gain must keep


# key -> (lo, hi, what); integers are checked as integers, the rest as floats.
_RANGES: dict[str, tuple[float, float, str]] = {
    "counts_per_rev": (1 << 10, 1 << 28, "encoder counts per revolution"),
    "velocity_frac_bits": (0, 24, "fraction bits of the wire velocity, counts/s"),
    "torque_unit_nm": (1e-9, 10.0, "N m per LSB of the wire torque"),
    "accumulator_frac_bits": (0, 30, "fraction bits of the 64-bit torque accumulator"),
    "payload_frac_bits": (8, 28, "fraction bits of the payload estimate, kg"),
    "adaptation_extra_bits": (0, 24, "integrator bits below the payload LSB"),
    "trig_table_bits": (6, 16, "log2 of the cos table size"),
    "trig_frac_bits": (16, 30, "fraction bits of cos"),
    "period_s": (1e-5, 0.1, "s"),
    "period_tolerance_s": (0.0, 1e-3, "s"),
    "max_speed_rad_s": (1e-3, 1e4, "rad/s"),
    "max_payload_kg": (1e-3, 1e4, "kg"),
    "min_constant_bits": (1, 24, "significant bits"),
}
_INTEGER_KEYS = frozenset(f.name for f in fields(FixedConfig) if f.type == "int")


def _check(key: str, value: Any, source: str) -> Any:
    lo, hi, what = _RANGES[key]
    where = f"{source}: [fixed] {key} = {value!r}"
    if key in _INTEGER_KEYS:
        if isinstance(value, bool) or not isinstance(value, int):
            raise FixedConfigError(f"{where}: expected an integer ({what})")
    elif isinstance(value, bool) or not isinstance(value, (int, float)):
        raise FixedConfigError(f"{where}: expected a number ({what})")
    if not (lo <= value <= hi):  # also rejects NaN
        raise FixedConfigError(f"{where} is out of range: expected {lo:g} <= {key} <= {hi:g} "
                               f"({what})")
    return value if key in _INTEGER_KEYS else float(value)


def fixed_config_from_dict(d: dict[str, Any] | None, source: str = "<config>") -> FixedConfig:
    """Validate a ``[fixed]`` table (a dict from TOML) into a :class:`FixedConfig`."""
    if d is None:
        return FixedConfig()
    if not isinstance(d, dict):
        raise FixedConfigError(f"{source}: [fixed] must be a table, got {type(d).__name__}")
    unknown = sorted(set(d) - set(_RANGES))
    if unknown:
        raise FixedConfigError(f"{source}: unknown key(s) {unknown} in [fixed]; valid keys: "
                               f"{sorted(_RANGES)}{closest_hint(unknown, sorted(_RANGES))}")
    values = {key: _check(key, value, source) for key, value in d.items()}
    cfg = FixedConfig(**values)
    validate_fixed_config(cfg, source)
    return cfg


def validate_fixed_config(cfg: FixedConfig, source: str = "<config>") -> None:
    """Range checks of a FixedConfig built in code (the dict path checks types as well)."""
    for key in _RANGES:
        value = getattr(cfg, key)
        if value is not None:
            _check(key, value, source)
