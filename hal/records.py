"""Records crossing the HAL: frozen, validated, SI units with the unit in the field name.

``Measurement`` carries what the plant reports at one sample: joint positions and velocities,
the four track reading-head signals and the forward range reading when the plant has them
(the AGV), a monotonic stamp and a freshness flag. ``Command`` carries what the host sends:
joint torques, or wheel speeds for the AGV. A field a plant does not have is an empty tuple
(``range_m``: None). Validation runs at construction and
raises ``HalConfigError`` (a ``ValueError``) naming the field, the index and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rtloop.hal.errors import HalConfigError

N_READING_HEADS = 4


def _check_finite(name: str, values: tuple[float, ...]) -> None:
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise HalConfigError(f"{name}[{i}] = {v!r}: must be a finite number")


@dataclass(frozen=True, slots=True)
class HeadSample:
    """One track reading head: the thresholded levels of the three tracks under its spot.

    guide, code, sync: 1 where the head sees the guide-path / code mark / sync mark.
    code_latched: the code level latched by the head at its last sync edge (the sync track
        clocks the code readings, so a drive latches the bit in hardware).
    sync_edges: sync edges counted by the head, modulo 256 (the wire's 8-bit counter), so a
        reader that samples slower than the edges come sees how many it missed.
    """

    guide: int
    code: int
    sync: int
    code_latched: int
    sync_edges: int

    def __post_init__(self) -> None:
        for name in ("guide", "code", "sync", "code_latched"):
            if getattr(self, name) not in (0, 1):
                raise HalConfigError(f"HeadSample.{name} = {getattr(self, name)!r}: expected 0 or 1")
        if not (isinstance(self.sync_edges, int) and 0 <= self.sync_edges <= 255):
            raise HalConfigError(f"HeadSample.sync_edges = {self.sync_edges!r}: expected an "
                                 "edge count modulo 256 (0..255)")

    def as_tuple(self) -> tuple[int, int, int, int, int]:
        return (self.guide, self.code, self.sync, self.code_latched, self.sync_edges)


@dataclass(frozen=True, slots=True)
class Measurement:
    """One sample of the plant.

    stamp_s: monotonic time of the sample, s (the backend's clock, never wall time).
    position_rad, velocity_rad_s: joint state, one entry per joint (empty for the AGV).
    heads: the four track reading heads (``HeadSample``), or empty when the plant has none.
    fresh: False when the backend has no new sample for this cycle and repeats the last one.
    sequence: the backend's sample counter (advances with every new sample).
    range_m: forward range sensor, m: distance along the heading to the nearest obstacle ahead,
        capped at the sensor's reach (a reading at the reach means nothing nearer; ``inf`` is
        allowed for an unbounded reach). None = no reading: the plant has no range sensor, or
        the sensor reported none for this sample. A consumer must not read None as "free".
    """

    stamp_s: float
    position_rad: tuple[float, ...]
    velocity_rad_s: tuple[float, ...]
    heads: tuple[HeadSample, ...] = ()
    fresh: bool = True
    sequence: int = 0
    range_m: float | None = None

    def __post_init__(self) -> None:
        if not math.isfinite(self.stamp_s):
            raise HalConfigError(f"stamp_s = {self.stamp_s!r}: must be a finite time in s")
        if len(self.position_rad) != len(self.velocity_rad_s):
            raise HalConfigError(
                f"position_rad has {len(self.position_rad)} entries and velocity_rad_s "
                f"{len(self.velocity_rad_s)}: expected one of each per joint")
        _check_finite("position_rad", self.position_rad)
        _check_finite("velocity_rad_s", self.velocity_rad_s)
        if len(self.heads) not in (0, N_READING_HEADS):
            raise HalConfigError(f"heads has {len(self.heads)} entries: expected "
                                 f"{N_READING_HEADS} (one per reading head) or none")
        for i, h in enumerate(self.heads):
            if not isinstance(h, HeadSample):
                raise HalConfigError(f"heads[{i}] = {h!r}: expected a HeadSample")
        r = self.range_m
        if r is not None and (isinstance(r, bool) or not isinstance(r, (int, float))
                              or not r >= 0.0):
            raise HalConfigError(f"range_m = {r!r}: expected a distance >= 0 m (inf allowed) "
                                 "or None for no reading")

    def stale_copy(self) -> Measurement:
        """This sample repeated for a cycle without a new one (``fresh`` False)."""
        return Measurement(self.stamp_s, self.position_rad, self.velocity_rad_s,
                           self.heads, False, self.sequence, self.range_m)


@dataclass(frozen=True, slots=True)
class Command:
    """One command to the plant.

    torque_nm: joint torque set points, one per joint (empty for the AGV).
    wheel_velocity_rad_s: AGV wheel speed set points (left, right); empty for the arm.
    """

    torque_nm: tuple[float, ...] = ()
    wheel_velocity_rad_s: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        _check_finite("torque_nm", self.torque_nm)
        _check_finite("wheel_velocity_rad_s", self.wheel_velocity_rad_s)

    @property
    def is_zero(self) -> bool:
        return not any(self.torque_nm) and not any(self.wheel_velocity_rad_s)


@dataclass(frozen=True, slots=True)
class PlantShape:
    """What a backend's plant has: number of joints, reading heads and wheels."""

    n_joints: int
    n_heads: int = 0
    n_wheels: int = 0

    def zero_command(self) -> Command:
        """The safe command: no torque, wheels stopped."""
        return Command((0.0,) * self.n_joints, (0.0,) * self.n_wheels)

    def check_command(self, command: Command) -> None:
        """Raise HalConfigError if the command does not fit this plant."""
        if len(command.torque_nm) != self.n_joints:
            raise HalConfigError(f"torque_nm has {len(command.torque_nm)} entries: this plant "
                                 f"has {self.n_joints} joints")
        if len(command.wheel_velocity_rad_s) != self.n_wheels:
            raise HalConfigError(
                f"wheel_velocity_rad_s has {len(command.wheel_velocity_rad_s)} entries: this "
                f"plant has {self.n_wheels} wheels")
