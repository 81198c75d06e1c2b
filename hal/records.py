"""Records crossing the HAL: frozen, validated, SI units with the unit in the field name.

``Measurement`` carries what the plant reports at one sample: joint positions and velocities,
the four track reading-head signals when the plant has them (the AGV), a monotonic stamp and a
freshness flag. ``Command`` carries what the host sends: joint torques, or wheel speeds for
the AGV. A field a plant does not have is an empty tuple. Validation runs at construction and
raises ``HalConfigError`` (a ``ValueError``) naming the field, the index and the value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hal.errors import HalConfigError

N_READING_HEADS = 4


def _check_finite(name: str, values: tuple[float, ...]) -> None:
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise HalConfigError(f"{name}[{i}] = {v!r}: must be a finite number")


@dataclass(frozen=True, slots=True)
class Measurement:
    """One sample of the plant.

    stamp_s: monotonic time of the sample, s (the backend's clock, never wall time).
    position_rad, velocity_rad_s: joint state, one entry per joint (empty for the AGV).
    head_signal: normalised optical signal of each track reading head, 0 (dark) to 1
        (bright); exactly four entries, or empty when the plant has no heads.
    fresh: False when the backend has no new sample for this cycle and repeats the last one.
    sequence: the backend's sample counter (advances with every new sample).
    """

    stamp_s: float
    position_rad: tuple[float, ...]
    velocity_rad_s: tuple[float, ...]
    head_signal: tuple[float, ...] = ()
    fresh: bool = True
    sequence: int = 0

    def __post_init__(self) -> None:
        if not math.isfinite(self.stamp_s):
            raise HalConfigError(f"stamp_s = {self.stamp_s!r}: must be a finite time in s")
        if len(self.position_rad) != len(self.velocity_rad_s):
            raise HalConfigError(
                f"position_rad has {len(self.position_rad)} entries and velocity_rad_s "
                f"{len(self.velocity_rad_s)}: expected one of each per joint")
        _check_finite("position_rad", self.position_rad)
        _check_finite("velocity_rad_s", self.velocity_rad_s)
        if len(self.head_signal) not in (0, N_READING_HEADS):
            raise HalConfigError(f"head_signal has {len(self.head_signal)} entries: expected "
                                 f"{N_READING_HEADS} (one per reading head) or none")
        for i, v in enumerate(self.head_signal):
            if not 0.0 <= v <= 1.0:
                raise HalConfigError(f"head_signal[{i}] = {v!r}: must be in [0, 1]")

    def stale_copy(self) -> Measurement:
        """This sample repeated for a cycle without a new one (``fresh`` False)."""
        return Measurement(self.stamp_s, self.position_rad, self.velocity_rad_s,
                           self.head_signal, False, self.sequence)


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
