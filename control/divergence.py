"""Divergence: when a closed loop has left every physical range, say so, and where.

An unstable loop (a period too long for the gains, a sign error) drives the arm's state to
infinity within a fraction of a second; the first non-finite number then surfaces far away as
``math domain error`` (``cos(inf)``) or as a record refusing ``nan``. Both hide what happened.
``check_arm_state`` names the first signal that left its range, so that a simulation or a plant
stops with "diverged at t = 0.34 s: qd_rad_s[1] = 1.3e+03 ..." and keeps what came before.

The ranges are far outside any real arm and far inside float overflow: a joint that has wound
more than 1000 rad (160 turns) or spins faster than 1000 rad/s (9500 rpm) is a diverged
simulation, never a motion; a torque is only required to be finite (the drive clips it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

MAX_POSITION_RAD = 1e3
MAX_VELOCITY_RAD_S = 1e3
_PLAIN_RANGE = min(MAX_POSITION_RAD, MAX_VELOCITY_RAD_S)
#: what check_arm_state's first test bounds hypot(*q, *qd) by (see there); a loop that runs
#: it in line, without a call per sample, gives the rest of the check to check_arm_state
PLAIN_RANGE = _PLAIN_RANGE


@dataclass(frozen=True)
class Divergence:
    """The first signal of a run that left its range, and when."""

    t_s: float
    signal: str          # e.g. "qd_rad_s[1]"
    value: float
    limit: float         # |signal| <= limit is the range; inf: "finite"

    def __str__(self) -> str:
        bound = "finite" if math.isinf(self.limit) else f"|value| <= {self.limit:g}"
        return (f"diverged at t = {self.t_s:.4f} s: {self.signal} = {self.value:.4g} left its "
                f"range ({bound}); the loop is unstable (period too long for the gains?)")


class DivergedError(ArithmeticError):
    """The closed loop diverged; ``divergence`` says when and which signal."""

    def __init__(self, divergence: Divergence, where: str = "") -> None:
        self.divergence = divergence
        super().__init__(f"{where}: {divergence}" if where else str(divergence))


def check_arm_state(t_s: float, q_rad: Sequence[float], qd_rad_s: Sequence[float],
                    torque_nm: Sequence[float] = ()) -> Divergence | None:
    """The first of q, qd, torque that left its range at ``t_s``, or None if all are in range."""
    # One test for the common case (this runs at every sample): hypot bounds every |entry|, a
    # nan or an inf fails it, and a state that does not pass only goes to the exact test below.
    if math.hypot(*q_rad, *qd_rad_s) <= _PLAIN_RANGE and math.isfinite(sum(torque_nm)):
        return None
    for name, values, limit in (("q_rad", q_rad, MAX_POSITION_RAD),
                                ("qd_rad_s", qd_rad_s, MAX_VELOCITY_RAD_S),
                                ("torque_nm", torque_nm, math.inf)):
        for i, v in enumerate(values):
            if not (math.isfinite(v) and abs(v) <= limit):
                return Divergence(t_s, f"{name}[{i}]", float(v), limit)
    return None
