"""Print the fixed-point formats and every derived integer constant, for porting to C.

The formats, gains (raw int32 with their fraction bits), the shift and rounding half of
every product of the integer steps, the set point in counts, the torque limits in torque
units, the cos table's size and error bound, and the worst-case per-step error bounds
against the float laws. The [fixed] settings come from the configuration (defaults when
it has none). The C header always holds the cos table and the wire <-> controller unit
conversions that the C library (firmware_c/) needs, so it compiles with it as it is.

examples:
  rtloop fixedpoint                               # readable report
  rtloop fixedpoint --format c > rtloop_fixed.h
  rtloop fixedpoint --config my_arm.toml --format json
"""

from __future__ import annotations

import argparse

from rtloop.tools.config_args import add_set_argument, load_with_overrides
from rtloop.control.fixed.adapter import resolve_fixed_config
from rtloop.control.fixed.derive import derive
from rtloop.control.fixed.export import WireUnits, render_c, render_json, render_text
from rtloop.hal.wire.arm import ENCODER_COUNTS_PER_REV
from rtloop.hal.wire.layout import FRAMES

HELP = "print the fixed-point formats and derived integer constants (for porting to C)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="TOML configuration (default: the paper's arm)")
    add_set_argument(p)
    p.add_argument("--format", choices=("text", "c", "json"), default="text",
                   help="report (default), a C header, or JSON")
    p.add_argument("--table", action="store_true",
                   help="deprecated, no effect: the C header always includes the cos table")


def wire_units() -> WireUnits:
    """The DBC's scales of the arm's frames, for the header's unit conversions."""
    return WireUnits(FRAMES["JOINT1_STATE"].signal("Velocity").scale,
                     FRAMES["TORQUE_CMD"].signal("Torque1").scale, ENCODER_COUNTS_PER_REV)


def run(args: argparse.Namespace) -> int:
    config = load_with_overrides(args)
    d = derive(config, resolve_fixed_config(config, None))
    if args.format == "c":
        print(render_c(d, with_table=True, wire=wire_units()), end="")
    elif args.format == "json":
        print(render_json(d), end="")
    else:
        print(render_text(d), end="")
    return 0
