"""Records passed to and from the controllers, and the torque limiter.

Controllers are pure sampled updates ``step(state, measurement, dt) ->
(command, next_state)``; these records are immutable NamedTuples (cheap to
build on the control path) in SI units, the unit in the field name.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import NamedTuple

from rtloop.control.robot import Vector


class JointMeasurement(NamedTuple):
    """Sampled joint state at time ``t_s`` (s): positions (rad) and velocities (rad/s).

    Building one is free (it is on the control path); ``JointMeasurement.checked`` builds
    one from any sequences and validates it, and every controller checks the first one it is
    given (``initial_state``) with ``check_measurement``.
    """

    t_s: float
    position_rad: Vector
    velocity_rad_s: Vector

    @classmethod
    def checked(cls, t_s: float, position_rad: Sequence[float],
                velocity_rad_s: Sequence[float], n_joints: int | None = None
                ) -> JointMeasurement:
        """A validated measurement (see ``check_measurement``) of floats from sequences."""
        m = cls(float(t_s), tuple(float(x) for x in position_rad),
                tuple(float(x) for x in velocity_rad_s))
        return check_measurement(m, len(m.position_rad) if n_joints is None else n_joints)


class MeasurementError(ValueError):
    """A measurement handed to a controller has the wrong length or a non-finite value."""


def check_measurement(m: JointMeasurement, n_joints: int) -> JointMeasurement:
    """``m`` if it has ``n_joints`` finite positions and velocities and a finite time.

    Raises MeasurementError naming the field, and the index and value or the lengths.
    """
    if not isinstance(m, tuple) or len(m) != 3:
        raise MeasurementError(f"measurement {m!r}: expected a JointMeasurement(t_s, "
                               "position_rad, velocity_rad_s)")
    if not (isinstance(m[0], (int, float)) and math.isfinite(m[0])):
        raise MeasurementError(f"t_s = {m[0]!r}: expected a finite time in s")
    for name, values in (("position_rad", m[1]), ("velocity_rad_s", m[2])):
        if len(values) != n_joints:
            raise MeasurementError(f"{name} has {len(values)} entries: expected {n_joints}, "
                                   "one per joint of the model")
        for i, v in enumerate(values):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise MeasurementError(f"{name}[{i}] = {v!r}: expected a finite number")
    return m


class TorqueCommand(NamedTuple):
    """Joint torques (N m) after limiting; ``limit_active[i]`` is -1 (lower limit),
    +1 (upper limit) or 0 (not limited) for joint i."""

    torque_nm: Vector
    limit_active: tuple[int, ...]


#: The records built at every sample (the limiter's command, control.simulate's measurement)
#: from a tuple of their fields in order, without the NamedTuple's Python-level __new__ (half
#: the cost): new_command((torque_nm, limit_active)), new_measurement((t_s, q, qd)).
new_command = functools.partial(tuple.__new__, TorqueCommand)
new_measurement = functools.partial(tuple.__new__, JointMeasurement)
_new = tuple.__new__  # _new(TorqueCommand, fields): new_command without the partial's 30 ns


def zero_command(n: int) -> TorqueCommand:
    return TorqueCommand((0.0,) * n, (0,) * n)


class TorqueLimiter:
    """Clamp each joint torque to [-limit_i, +limit_i] and say which limit is active."""

    def __init__(self, limits_nm: Vector) -> None:
        for i, lim in enumerate(limits_nm):
            if not (lim > 0.0):  # also rejects NaN
                raise ValueError(
                    f"torque_limit_nm[{i}] = {lim!r}: must be > 0 N m (use inf for no limit)")
        self.limits_nm = tuple(float(x) for x in limits_nm)
        self._unlimited = all(math.isinf(x) for x in self.limits_nm)
        self._no_flags = (0,) * len(self.limits_nm)
        self._smallest = min(self.limits_nm) if self.limits_nm else math.inf

    def __call__(self, u: Vector | list[float]) -> TorqueCommand:
        # The common case first: every joint within the smallest limit (a chained comparison
        # per joint costs less than min() and max() of three). A NaN fails it and passes
        # through the loop below unclamped, as it would here.
        lim = self._smallest
        for ui in u:
            if not -lim <= ui <= lim:
                break
        else:
            return _new(TorqueCommand, (tuple(u), self._no_flags))  # new_command, direct
        out = []
        flags = []
        for ui, lim in zip(u, self.limits_nm):
            if ui > lim:
                out.append(lim)
                flags.append(1)
            elif ui < -lim:
                out.append(-lim)
                flags.append(-1)
            else:
                out.append(ui)
                flags.append(0)
        return TorqueCommand(tuple(out), tuple(flags))


NO_LIMIT = TorqueLimiter((math.inf, math.inf, math.inf))


def check_gains(name: str, values: Vector, n: int, *, allow_zero: bool = False) -> Vector:
    """Validate a diagonal gain: n finite values > 0 (or >= 0 when allowed)."""
    values = tuple(float(v) for v in values)
    if len(values) != n:
        raise ValueError(f"{name} has {len(values)} entries: expected {n}, one per joint")
    for i, v in enumerate(values):
        ok = math.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0)
        if not ok:
            bound = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{name}[{i}] = {v!r}: must be finite and {bound} "
                             "(diagonal entries of a positive definite gain matrix)")
    return values


def check_positive(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} = {value!r}: must be a finite number > 0")
    return value
