"""The AGV's configuration: body and drives, the printed tape, and the reading-head layout.

Our reading of Petriu's Figs. 7-8 (the figures themselves are not available; see
docs/agv-vehicle.md): the four heads sit in a row across the vehicle (a lateral bar) at
the axle centre. Following the path, the bar lies across the track: heads 1 and 2 lie
just inside the guide-path edges (steering), head 3 over the code track (left of the
direction of increasing cells) and head 4 over the sync track (right). The layout is
symmetric, so a vehicle facing the other way along the path still has a head over
every track, with heads 3 and 4 swapping roles: both orientations are usable, and the
navigator must know which one it is in (an m-sequence cannot tell).

Vehicle frame: ``x`` forward, ``y`` left, origin at the axle centre (the point the
vehicle turns about in place).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

# HeadSample's home is agv.heads; kept importable here (deprecated spelling, use agv.heads).
from rtloop.agv.heads import HeadSample as HeadSample  # noqa: F401

ROLES = ("guide_right", "guide_left", "code", "sync")


@dataclass(frozen=True)
class TapeGeometry:
    """Printed tracks, lateral offsets positive to the left of increasing cells.

    The guide-path is centred on the path; the code and sync tracks run beside it.
    """

    guide_width_m: float = 0.020
    code_offset_m: float = 0.030
    code_width_m: float = 0.016
    sync_offset_m: float = -0.030
    sync_width_m: float = 0.016

    def __post_init__(self) -> None:
        for name in ("guide_width_m", "code_width_m", "sync_width_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0 < v < 0.2):
                raise ValueError(f"{name}={v} must be a strip width in (0, 0.2) m")
        for name, off, w in (("code_offset_m", self.code_offset_m, self.code_width_m),
                             ("sync_offset_m", self.sync_offset_m, self.sync_width_m)):
            if abs(off) - w / 2 < self.guide_width_m / 2:
                raise ValueError(f"{name}={off} makes that track overlap the guide-path; "
                                 f"use |offset| >= {self.guide_width_m / 2 + w / 2:.4f} m")


@dataclass(frozen=True)
class HeadSpec:
    """One reading head: position on the vehicle and role when facing +cells."""

    name: str
    x_m: float
    y_m: float
    role: str

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"head {self.name!r}: role={self.role!r} must be one of {ROLES}")


def _default_heads() -> tuple[HeadSpec, ...]:
    return (HeadSpec("1", 0.0, -0.007, "guide_right"), HeadSpec("2", 0.0, 0.007, "guide_left"),
            HeadSpec("3", 0.0, 0.030, "code"), HeadSpec("4", 0.0, -0.030, "sync"))


@dataclass(frozen=True)
class HeadLayout:
    """Four heads, their light spot and hysteresis thresholds (covered fraction)."""

    heads: tuple[HeadSpec, ...] = field(default_factory=_default_heads)
    spot_diameter_m: float = 0.006
    on_fraction: float = 0.6
    off_fraction: float = 0.4

    def __post_init__(self) -> None:
        if len(self.heads) != 4:
            raise ValueError(f"heads has {len(self.heads)} entries: the AGV has four heads")
        roles = sorted(h.role for h in self.heads)
        if roles != sorted(ROLES):
            raise ValueError(f"head roles {roles} must be each of {list(ROLES)} once")
        if not 0.0 < self.off_fraction < self.on_fraction < 1.0:
            raise ValueError(f"off_fraction={self.off_fraction}, on_fraction={self.on_fraction}:"
                             " need 0 < off < on < 1 (hysteresis)")
        if not (math.isfinite(self.spot_diameter_m) and 0 < self.spot_diameter_m < 0.05):
            raise ValueError(f"spot_diameter_m={self.spot_diameter_m} must be in (0, 0.05) m")

    def index(self, role: str, orientation: int = 1) -> int:
        """Index of the head playing ``role`` when facing ``orientation`` (+1/-1) along
        the cells; facing -1 each role goes to the head mirrored across the bar."""
        base = next(i for i, h in enumerate(self.heads) if h.role == role)
        if orientation == 1:
            return base
        h = self.heads[base]
        partner = self.partner(base)
        if partner is None:
            raise ValueError(f"head layout has no mirror of head {h.name!r} at y={-h.y_m} m: "
                             "it cannot follow the path facing -1; add a mirrored head")
        mirrored_role = {"guide_right": "guide_left", "guide_left": "guide_right",
                         "code": "sync", "sync": "code"}[role]
        return next(i for i, g in enumerate(self.heads) if g.role == mirrored_role)

    def partner(self, i: int) -> int | None:
        """The head mirrored across the bar (same x, opposite y), or None."""
        h = self.heads[i]
        for j, g in enumerate(self.heads):
            if j != i and abs(g.x_m - h.x_m) < 1e-9 and abs(g.y_m + h.y_m) < 1e-9:
                return j
        return None

    def supports(self, orientation: int) -> bool:
        try:
            for role in ROLES:
                self.index(role, orientation)
        except ValueError:
            return False
        return True


@dataclass(frozen=True)
class VehicleConfig:
    """Body and drives of the differential-drive AGV (nominal values the controller uses)."""

    wheel_radius_m: float = 0.05
    wheelbase_m: float = 0.40
    max_wheel_speed_m_s: float = 0.6
    max_wheel_accel_m_s2: float = 0.8
    body_radius_m: float = 0.25
    range_sensor_x_m: float = 0.25
    range_max_m: float = 2.0
    encoder_counts_per_rev: int = 4096
    tape: TapeGeometry = field(default_factory=TapeGeometry)
    layout: HeadLayout = field(default_factory=HeadLayout)

    def __post_init__(self) -> None:
        for name in ("wheel_radius_m", "wheelbase_m", "max_wheel_speed_m_s",
                     "max_wheel_accel_m_s2", "body_radius_m", "range_max_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name}={v} must be a positive number")
        if self.encoder_counts_per_rev < 0:
            raise ValueError(f"encoder_counts_per_rev={self.encoder_counts_per_rev} must be "
                             ">= 0 (0 = ideal)")
