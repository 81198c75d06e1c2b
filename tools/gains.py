"""Check the stability conditions of Tomei 1991 for the configured arm and gains.

Computes over the whole configuration space M1 (bound of de/dq, eq. 7), M2 (the same
for the estimated gravity, eq. 16), lambda_m(B), lambda_M(B), k_C (eq. 4), and checks
Theorem 2 (lambda_m(Kp) > M1), Theorem 3 (> M1 + M2) and the lower bounds on gamma of
eqs. (21) (adaptive PD) and (30) (adaptive tracking).

examples:
  rtloop gains                              # the paper's arm and gains
  rtloop gains --config my_arm.toml --json  # machine-readable report
  rtloop gains --max-desired-speed 2.0      # M of eq. (30), rad/s
"""

from __future__ import annotations

import argparse
import json

from rtloop.tools.config_args import add_set_argument, load_with_overrides
from rtloop.control.stability import check_conditions
from rtloop.tools.numbers import positive

HELP = "check Theorems 2-5 (eqs. 7, 21, 30) for the configured robot and gains"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="TOML configuration (default: the paper's arm)")
    add_set_argument(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--max-desired-speed", type=positive("RAD_S", "rad/s", 1e4), default=1.0,
                   metavar="RAD_S",
                   help="M >= ||qd_d(t)|| for eq. (30) (default 1.0 rad/s)")


def run(args: argparse.Namespace) -> int:
    config = load_with_overrides(args)
    report = check_conditions(config, max_desired_speed_rad_s=args.max_desired_speed)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    b = report["bounds"]
    print(f"Stability conditions for {config.source} (Tomei 1991, Theorems 2-5)")
    print(f"  M1  = max ||de/dq||   = {b['m1']:10.3f} N m/rad   (eq. 7, true payload "
          f"{config.robot.payload_kg:g} kg)")
    print(f"  M2  = max ||de^/dq||  = {b['m2']:10.3f} N m/rad   (eq. 16, nominal payload "
          f"{config.controller.nominal_payload_kg:g} kg)")
    print(f"  lambda_m(B)           = {b['lambda_min_b']:10.3f} kg m^2")
    print(f"  lambda_M(B)           = {b['lambda_max_b']:10.3f} kg m^2")
    print(f"  k_C                   = {b['k_c']:10.3f} kg m^2   (eq. 4, sampled maximum)")
    print(f"  bounds: {report['bounds_method']}")
    print()
    for c in report["conditions"]:
        verdict = "HOLDS" if c["holds"] else "FAILS"
        how = (f"margin {c['margin']:.4g}" if c["holds"]
               else f"short by {-c['margin']:.4g} (value is {100 * c['ratio']:.1f}% of the bound)")
        print(f"  {verdict}  {c['name']:<9} {c['law']}: {c['value']:.4g} vs "
              f"{c['bound']:.4g}; {how}")
    return 0
