"""Every format and integer constant of a derivation, as a report, JSON or a C header.

The C header holds what a port needs: wire scales, Q formats, each gain as its raw
int32 with its fraction bits, and for each product of the steps the constant, its
right shift and its rounding half (``(a * b + HALF) >> SHIFT`` in int64_t), the cos
table (the C library, ``firmware_c/``, needs it: the tool always includes it), and, given
the wire's units (:class:`WireUnits`), the constants of the wire <-> controller unit
conversions. Pure text generation: printing is the tool's job.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Any

from rtloop.control.fixed.bounds import cos_error, worst_case
from rtloop.control.fixed.controllers import FixedAPD, FixedPID, Term
from rtloop.control.fixed.derive import Constant, Derivation, make_constant


@dataclass(frozen=True)
class WireUnits:
    """The wire's units (from the DBC; control/ is pure, so the caller passes them in)."""

    velocity_rad_s_per_lsb: float   # JOINTn_STATE.Velocity scale
    torque_nm_per_lsb: float        # TORQUE_CMD.TorqueN scale
    counts_per_rev: int             # JOINTn_STATE.Position: encoder counts per revolution


def wire_conversions(d: Derivation, wire: WireUnits) -> dict[str, Constant]:
    """The four factors between wire LSBs and controller units, each an int32 constant.

    Each conversion is ``(raw * x + half) >> frac_bits`` (round half up, int64), then
    saturated to the target word: the position (wire counts <-> controller counts), the
    velocity (0.001 rad/s <-> counts/s Q.V) and the torque (0.1 N m <-> torque units).
    """
    r, v_bits, unit = d.rad_per_count, d.fmt("velocity").frac_bits, d.fixed.torque_unit_nm
    counts = d.fixed.counts_per_rev / wire.counts_per_rev
    velocity = wire.velocity_rad_s_per_lsb * 2**v_bits / r
    torque = unit / wire.torque_nm_per_lsb
    rows = (("wire.position_to_counts", counts, "controller counts/wire count"),
            ("wire.counts_to_position", 1.0 / counts, "wire counts/controller count"),
            ("wire.velocity_to_qv", velocity, "velocity LSB/wire LSB"),
            ("wire.qv_to_velocity", 1.0 / velocity, "wire LSB/velocity LSB"),
            ("wire.torque_to_units", 1.0 / torque, "torque units/wire LSB"),
            ("wire.units_to_torque", torque, "wire LSB/torque unit"))
    return {name: make_constant(name, value, what, d.fixed.min_constant_bits, d.source)
            for name, value, what in rows}


def _terms(d: Derivation) -> dict[str, Term]:
    """The (constant, shift, half) of every product the integer steps compute."""
    apd, pid = FixedAPD(d), FixedPID(d, None)
    pd = FixedPID(d, (d.c("gravity_nominal[b1]"), d.c("gravity_nominal[b2]")))
    out: dict[str, Term] = {}
    for i in range(3):
        out[f"kp[{i}]"], out[f"kd[{i}]"], out[f"ki_dt[{i}]"] = apd.kp[i], apd.kd[i], pid.ki[i]
    assert apd.g is not None
    out["gravity_known[b1]"], out["gravity_known[b2]"] = apd.g
    assert pd.g is not None
    out["gravity_nominal[b1]"], out["gravity_nominal[b2]"] = pd.g
    out["gravity_payload[b1]"], out["gravity_payload[b2]"] = apd.eb
    for name in ("m", "em", "r", "sq", "w", "gv", "y", "dm"):
        out[f"apd.{name}"] = getattr(apd, name)
    return out


def _integers(d: Derivation) -> dict[str, int]:
    """The other integers the steps use: the 1 of 1 + 2 x~^T x~, 2/d's numerator, clamps."""
    apd, pid = FixedAPD(d), FixedPID(d, None)
    return {"apd.one_q30": apd.one, "apd.scale_numerator": apd.scale_num,
            "apd.payload_clamp": apd.acc_max, "pid.integral_clamp": pid.z_max}


def report(d: Derivation) -> dict[str, Any]:
    """The derivation as plain data (JSON-ready)."""
    bounds = worst_case(d)
    return {
        "source": d.source,
        "period_s": d.period_s,
        "counts_per_rev": d.fixed.counts_per_rev,
        "rad_per_count": d.rad_per_count,
        "torque_unit_nm": d.fixed.torque_unit_nm,
        "rounding": "round half up: (x + (1 << (s - 1))) >> s, arithmetic shift, int64",
        "formats": {k: f.name for k, f in d.formats.items()},
        "constants": {k: {"value": c.value, "unit": c.unit, "format": c.fmt.name,
                          "frac_bits": c.fmt.frac_bits, "raw": c.raw,
                          "relative_error": (c.error / c.value) if c.value else 0.0}
                      for k, c in d.constants.items()},
        "products": {k: {"raw": t.raw, "shift": t.shift, "half": t.half}
                     for k, t in _terms(d).items()},
        "integers": _integers(d),
        "setpoint_counts": list(d.setpoint_counts),
        "torque_limit_units": list(d.torque_limit_units),
        "cos_table": {"entries": len(d.cos_table.values), "format": d.formats["cos"].name,
                      "error_bound": cos_error(d)},
        "worst_case_bounds": {"torque_units": list(bounds.torque_units),
                              "payload_increment_kg": bounds.increment_kg},
    }


def render_text(d: Derivation) -> str:
    r = report(d)
    lines = [f"Fixed-point formats and constants for {r['source']}",
             f"  period {r['period_s']:g} s, {r['counts_per_rev']} counts/rev "
             f"({r['rad_per_count']:.6g} rad/count), torque unit {r['torque_unit_nm']:g} N m",
             f"  rounding: {r['rounding']}", "", "Formats:"]
    lines += [f"  {k:<12} {v}" for k, v in r["formats"].items()]
    lines += ["", "Constants (value in its unit -> raw int in its format):"]
    for k, c in r["constants"].items():
        lines.append(f"  {k:<22} {c['value']:>16.9g} {c['unit']:<28} {c['format']:<15} "
                     f"{c['raw']:>16}  rel.err {c['relative_error']:+.1e}")
    lines += ["", "Products (a * b + half) >> shift, int64:"]
    for k, t in r["products"].items():
        lines.append(f"  {k:<22} raw {t['raw']:>12}  shift {t['shift']:>3}  half {t['half']}")
    lines += [f"  {k:<22} {v}" for k, v in r["integers"].items()]
    lines += ["", f"Set point, counts: {r['setpoint_counts']}",
              f"Torque limits, units: {r['torque_limit_units']}",
              f"cos table: {r['cos_table']['entries']} x {r['cos_table']['format']}, "
              f"|error| <= {r['cos_table']['error_bound']:.3g}",
              "Worst-case |u_fixed - u_float| per joint, torque units: "
              + ", ".join(f"{b:.3f}" for b in r["worst_case_bounds"]["torque_units"]),
              f"Worst-case payload increment error: "
              f"{r['worst_case_bounds']['payload_increment_kg']:.3g} kg"]
    return "\n".join(lines) + "\n"


def _c_name(name: str) -> str:
    return "RTLOOP_" + re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_").upper()


def render_c(d: Derivation, with_table: bool = True, wire: WireUnits | None = None) -> str:
    """The C header: every macro firmware_c/include/rtloop_fixed_params.h reads.

    ``with_table`` (the default) appends the cos table, ``static const``: include the header
    in one translation unit. ``wire`` adds the unit-conversion constants (RTLOOP_WIRE_*).
    """
    r = report(d)
    out = [f"/* rtloop fixed-point constants, generated from {r['source']}.",
           f" * Rounding: {r['rounding']}. */", "#pragma once", "#include <stdint.h>", "",
           f"#define RTLOOP_PERIOD_US {round(d.period_s * 1e6)}",
           f"#define RTLOOP_COUNTS_PER_REV {d.fixed.counts_per_rev}",
           f"#define RTLOOP_TORQUE_UNIT_NM {d.fixed.torque_unit_nm!r}  /* per LSB */",
           f"#define RTLOOP_PHASE_MULT {d.phase.mult}",
           f"#define RTLOOP_PHASE_SHIFT {d.phase.shift}",
           f"#define RTLOOP_TRIG_TABLE_BITS {d.cos_table.table_bits}"]
    out += [f"#define {_c_name('frac_' + k)} {d.formats[k].frac_bits}  /* {v} */"
            for k, v in r["formats"].items()]
    for k, c in r["constants"].items():
        suffix = "LL" if c["raw"] > 2**31 - 1 or c["raw"] < -(2**31) else ""
        out.append(f"#define {_c_name(k)} ({c['raw']}{suffix})  /* {c['value']:.9g} "
                   f"{c['unit']}, {c['format']} */")
    for k, t in r["products"].items():
        out.append(f"#define {_c_name(k + '_shift')} {t['shift']}")
    out += [f"#define {_c_name(k)} ({v}LL)" for k, v in r["integers"].items()]
    out += [f"#define {_c_name(f'setpoint_{i}')} ({q})" for i, q in enumerate(d.setpoint_counts)]
    out += [f"#define {_c_name(f'torque_limit_{i}')} ({q})"
            for i, q in enumerate(d.torque_limit_units)]
    if wire is not None:
        out.append(f"#define RTLOOP_WIRE_COUNTS_PER_REV {wire.counts_per_rev}")
        for k, c in wire_conversions(d, wire).items():
            out.append(f"#define {_c_name(k)} ({c.raw})  /* {c.value:.9g} {c.unit} */")
            out.append(f"#define {_c_name(k + '_shift')} {c.fmt.frac_bits}")
    if with_table:
        vals = d.cos_table.values
        rows = [", ".join(str(v) for v in vals[i:i + 8]) for i in range(0, len(vals), 8)]
        out += ["", f"static const int32_t rtloop_cos_table[{len(vals)}] = {{",
                ",\n".join("    " + row for row in rows), "};"]
    return "\n".join(out) + "\n"


def render_json(d: Derivation) -> str:
    def clean(x: Any) -> Any:
        if isinstance(x, float) and not math.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list):
            return [clean(v) for v in x]
        return x
    return json.dumps(clean(report(d)), indent=2) + "\n"
