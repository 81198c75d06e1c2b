"""Every integer constant of the fixed-point controllers, derived once from the configuration.

Units on the wire (``FixedConfig``): position in encoder counts (r = 2 pi / N rad per
count), velocity in counts/s Q.V, torque in units of ``torque_unit_nm`` (U).
A gain is converted to the integer units it multiplies, then given the largest
number of fraction bits that keeps it in an int32 (:func:`frac_bits_for`):

    kp      = Kp r / U                  torque units per count
    kd      = Kd r / (U 2^V)            torque units per velocity LSB
    ki_dt   = Ki dt r / U               torque units per count and tick (PID)
    b       = b / U                     torque units (gravity coefficients b1, b2)
    slope   = db/dm_p / U               torque units per kg (payload regressor e_B)
    r_rad   = r                         rad per count
    gamma_v = gamma r / 2^V             rad per velocity LSB
    beta_dt = beta dt U                 kg per (torque unit/kg x rad) per tick

Intermediate formats are sized from the operating envelope (``max_speed_rad_s``,
``max_payload_kg``, |q~| < 16 rad). A configuration is rejected
(:class:`FixedConfigError`) when a constant does not fit a word, keeps fewer than
``min_constant_bits`` significant bits, or a format cannot resolve the torque of a
one-count error or the adaptation step of a one-count error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rtloop.control.config import Config, tomei3_robot
from rtloop.control.fixed.qformat import INT32_MAX, QFormat, frac_bits_for
from rtloop.control.fixed.settings import FixedConfig, FixedConfigError, validate_fixed_config
from rtloop.control.fixed.trig import CosTable, PhaseConverter

QT_RAD = QFormat(32, 27)     # position error, rad: |q~| < 16 rad
SUMSQ = QFormat(64, 30)      # 1 + 2 q~^T q~, rad^2
SCALE = QFormat(32, 29)      # 2 / (1 + 2 q~^T q~) <= 2
W_MAX = 1.0 / math.sqrt(2.0)  # max of 2 |x| / (1 + 2 x^2)


@dataclass(frozen=True)
class Constant:
    """One derived integer constant: ``raw`` in format ``fmt`` stands for ``value`` (``unit``)."""

    name: str
    value: float
    unit: str
    fmt: QFormat
    raw: int

    @property
    def quantized(self) -> float:
        return self.fmt.to_float(self.raw)

    @property
    def error(self) -> float:
        """Quantization error raw 2^-f - value, in ``unit``."""
        return self.quantized - self.value


@dataclass(frozen=True)
class Derivation:
    """The formats and constants of one configuration (see the module docstring)."""

    fixed: FixedConfig
    source: str
    period_s: float
    rad_per_count: float
    setpoint_counts: tuple[int, ...]
    torque_limit_units: tuple[int, ...]
    formats: dict[str, QFormat]
    constants: dict[str, Constant]
    cos_table: CosTable
    phase: PhaseConverter

    def c(self, name: str) -> Constant:
        return self.constants[name]

    def fmt(self, name: str) -> QFormat:
        return self.formats[name]


def make_constant(name: str, value: float, unit: str, min_bits: int, source: str,
                  why: str = "") -> Constant:
    """``value`` as an int32 with the most fraction bits that fit; rejected if it cannot be."""
    try:
        f = frac_bits_for(abs(value))
    except ValueError:
        raise FixedConfigError(
            f"{source}: {name} = {value:.6g} {unit} does not fit an int32 even with 0 fraction "
            f"bits (|value| > {INT32_MAX}){why}") from None
    fmt = QFormat(32, f)
    raw = fmt.from_float(value)
    if value != 0.0 and abs(raw) < 1 << (min_bits - 1):
        raise FixedConfigError(
            f"{source}: {name} = {value:.6g} {unit} keeps only {abs(raw).bit_length()} "
            f"significant bit(s) in {fmt.name}, fewer than min_constant_bits = {min_bits}{why}")
    return Constant(name, value, unit, fmt, raw)


def derive(config: Config, fixed: FixedConfig | None = None) -> Derivation:
    """Formats and constants for ``config``; raises FixedConfigError naming the bad value."""
    fx = fixed or FixedConfig()
    src = config.source
    validate_fixed_config(fx, src)
    c, params = config.controller, tomei3_robot(config, "the fixed-point controllers").params
    period = fx.period_s if fx.period_s is not None else config.simulation.period_s
    n_cpr = fx.counts_per_rev
    r = 2.0 * math.pi / n_cpr
    unit = fx.torque_unit_nm
    v_bits = fx.velocity_frac_bits
    hint = f" (counts_per_rev = {n_cpr}, torque_unit_nm = {unit:g})"
    consts: dict[str, Constant] = {}

    def add(name: str, value: float, what: str, why: str = hint) -> None:
        consts[name] = make_constant(name, value, what, fx.min_constant_bits, src, why)

    for i in range(3):
        add(f"kp[{i}]", c.kp[i] * r / unit, "torque units/count")
        add(f"kd[{i}]", c.kd[i] * r / unit / 2**v_bits, "torque units/velocity LSB")
        add(f"ki_dt[{i}]", c.ki[i] * period * r / unit, "torque units/(count tick)")
    nominal = params.at_payload(c.nominal_payload_kg)[8:]
    for label, b in (("nominal", nominal), ("known", params.b_0kg)):
        for j in range(2):
            add(f"gravity_{label}[b{j + 1}]", b[j] / unit, "torque units")
    for j in range(2):
        add(f"gravity_payload[b{j + 1}]", params.b_slope_per_kg[j] / unit, "torque units/kg")
    add("r_rad", r, "rad/count")
    add("gamma_v", c.gamma * r / 2**v_bits, "rad/velocity LSB")
    add("beta_dt", c.beta * period * unit, "kg^2/(torque unit rad)")

    formats = _formats(config, fx, r, src)
    _check_resolution(config, fx, r, period, formats, src)
    payload_acc = formats["integrator"]
    consts["payload0"] = Constant("payload0", c.nominal_payload_kg, "kg", payload_acc,
                                  payload_acc.from_float(c.nominal_payload_kg))
    limits = []
    for i, lim in enumerate(config.robot.torque_limit_nm):
        if math.isinf(lim):
            limits.append(INT32_MAX)
            continue
        raw = math.floor(lim / unit + 0.5)
        if raw > INT32_MAX:
            raise FixedConfigError(
                f"{src}: [robot] torque_limit_nm[{i}] = {lim:g} N m is {raw} torque units: "
                f"does not fit the int32 torque output; raise torque_unit_nm above "
                f"{lim / INT32_MAX:.3g} N m or use inf")
        limits.append(raw)
    setpoint = tuple(math.floor(q / r + 0.5) for q in c.setpoint_rad)
    return Derivation(fx, src, period, r, setpoint, tuple(limits), formats, consts,
                      CosTable(fx.trig_table_bits, fx.trig_frac_bits), PhaseConverter(n_cpr))


def _formats(config: Config, fx: FixedConfig, r: float, src: str) -> dict[str, QFormat]:
    params, c = tomei3_robot(config, "the fixed-point controllers").params, config.controller
    speed_lsb = fx.max_speed_rad_s / r * 2**fx.velocity_frac_bits
    if speed_lsb > INT32_MAX:
        raise FixedConfigError(
            f"{src}: [fixed] max_speed_rad_s = {fx.max_speed_rad_s:g} rad/s is {speed_lsb:.4g} "
            f"velocity LSB: does not fit the int32 wire velocity with velocity_frac_bits = "
            f"{fx.velocity_frac_bits}; lower velocity_frac_bits or max_speed_rad_s")
    payload_raw = fx.max_payload_kg * 2**fx.payload_frac_bits
    if payload_raw > INT32_MAX:
        raise FixedConfigError(
            f"{src}: [fixed] max_payload_kg = {fx.max_payload_kg:g} kg does not fit "
            f"Q.{fx.payload_frac_bits} "
            f"in an int32 (at most {INT32_MAX / 2**fx.payload_frac_bits:.4g} kg); lower "
            "payload_frac_bits or max_payload_kg")
    eb_max = sum(params.b_slope_per_kg) / fx.torque_unit_nm * 1.001
    s_max = (c.gamma * fx.max_speed_rad_s + W_MAX) * 1.001
    s_bits = frac_bits_for(s_max, max_frac=30)
    eb_bits = frac_bits_for(eb_max, max_frac=30) if eb_max > 0 else 30
    y_bits = frac_bits_for(3 * eb_max * s_max + 1.0, max_frac=62)
    return {
        "position": QFormat(32, 0),
        "velocity": QFormat(32, fx.velocity_frac_bits),
        "torque": QFormat(32, 0),
        "accumulator": QFormat(64, fx.accumulator_frac_bits),
        "phase": QFormat(32, 32, signed=False),
        "cos": QFormat(32, fx.trig_frac_bits),
        "payload": QFormat(32, fx.payload_frac_bits),
        "integrator": QFormat(64, fx.payload_frac_bits + fx.adaptation_extra_bits),
        "qt_rad": QT_RAD,
        "sumsq": SUMSQ,
        "scale": SCALE,
        "regressor": QFormat(32, eb_bits),
        "s": QFormat(32, s_bits),
        "y": QFormat(32, y_bits),
    }


def _check_resolution(config: Config, fx: FixedConfig, r: float, period: float,
                      formats: dict[str, QFormat], src: str) -> None:
    c, params = config.controller, tomei3_robot(config, "the fixed-point controllers").params
    kp_count = min(c.kp) * r
    if fx.torque_unit_nm > kp_count:
        raise FixedConfigError(
            f"{src}: [fixed] torque_unit_nm = {fx.torque_unit_nm:g} N m is coarser than the "
            f"torque of a one-count position error, min(kp) 2 pi / counts_per_rev = "
            f"{kp_count:.4g} N m: the loop could not see single counts; use torque_unit_nm "
            f"<= {kp_count:.4g}")
    if formats["s"].lsb > r:
        raise FixedConfigError(
            f"{src}: [controller] gamma = {c.gamma:g} s with [fixed] max_speed_rad_s = "
            f"{fx.max_speed_rad_s:g} makes gamma qd span {formats['s'].name}, whose LSB "
            f"{formats['s'].lsb:.3g} rad is coarser than one count ({r:.3g} rad); lower "
            "max_speed_rad_s")
    q0 = c.setpoint_rad
    c2, c23 = math.cos(q0[1]), math.cos(q0[1] + q0[2])
    slope = params.b_slope_per_kg
    eb = max(abs(slope[0] * c2 + slope[1] * c23), abs(slope[1] * c23))  # N m/kg
    step_kg = c.beta * period * eb * 2.0 * r
    lsb = formats["integrator"].lsb
    if 0.0 < step_kg < lsb:
        raise FixedConfigError(
            f"{src}: [fixed] payload_frac_bits + adaptation_extra_bits = "
            f"{fx.payload_frac_bits + fx.adaptation_extra_bits}: the adaptation step of a "
            f"one-count error at the set point, {step_kg:.3g} kg, is below the integrator LSB "
            f"{lsb:.3g} kg (a dead zone); add adaptation_extra_bits")
