"""Record adapters: between the HAL's records and a controller's own input and output.

The loop is generic over "a controller with ``initial_state(m)`` and
``step(state, m, dt) -> (output, next_state)``" and an adapter that converts the HAL
measurement into the controller's input, its output into a HAL command, and says
what extra signals to log. ``ArmAdapter`` serves the joint-space regulators of
``control/`` (``Measurement`` in, ``Command`` out); the AGV gets its own adapter
(``AgvMeasurement`` in, ``AgvCommand`` out: reading heads in, wheel speeds out).

``DeviceAdapter[M, C]`` is the protocol for one device's records. The device-independent
loop takes an ``Adapter`` (``DeviceAdapter[Any, AnyCommand]``): it reads whichever record
its backend produces and cannot name it statically, because backend and adapter are paired
at run time by the device check (``open_backend``'s device argument), not by their types.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol, TypeAlias, TypeVar

import numpy as np

from rtloop.control.casestudy import SETTLING_THRESHOLDS_MM, settling_time_s
from rtloop.control.factory import payload_estimate_kg
from rtloop.control.tomei3 import end_effector_distance_m
from rtloop.control.trajectory import TrajectoryPoint
from rtloop.control.types import JointMeasurement, TorqueCommand, new_measurement
from rtloop.hal.records import AnyCommand, Command, Measurement

#: the HAL measurement record an adapter reads (consumed only: contravariant)
M_contra = TypeVar("M_contra", contravariant=True)
#: the HAL command record an adapter produces (returned only: covariant)
C_co = TypeVar("C_co", covariant=True)


class DeviceAdapter(Protocol[M_contra, C_co]):
    """Between one device's HAL records (``M_contra`` in, ``C_co`` out) and a controller."""

    @property
    def extras(self) -> tuple[str, ...]:
        """Names of the scalar signals ``extra_values`` returns, logged every cycle."""
        ...

    def to_controller(self, m: M_contra) -> Any: ...

    def to_command(self, output: Any) -> C_co: ...

    def extra_values(self, controller: Any, state: Any) -> tuple[float, ...]: ...

    def derive(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]: ...

    def summary(self, arrays: dict[str, np.ndarray]) -> dict[str, Any]: ...


#: what the device-independent loop takes: any device's adapter (see the module docstring)
Adapter: TypeAlias = DeviceAdapter[Any, AnyCommand]


class ArmAdapter:
    """Joint measurements in, joint torques out; logs the payload estimate.

    Derived at save time (off the control path): ``error_mm``, the end-effector distance to
    the set point, and ``joint_error_rad`` = q - q0.
    """

    extras: tuple[str, ...] = ("payload_estimate_kg",)

    def __init__(self, setpoint_rad: tuple[float, ...],
                 link_lengths_m: tuple[float, float] = (0.5, 0.5),
                 distance: Callable[[Any, Any], Any] | None = None) -> None:
        self.setpoint_rad = tuple(float(x) for x in setpoint_rad)
        self.link_lengths_m = link_lengths_m
        #: the robot's end-effector distance (``config.robot.end_effector_distance_m``);
        #: None: the paper's arm with ``link_lengths_m``
        self.distance = distance

    def to_controller(self, m: Measurement) -> JointMeasurement:
        return new_measurement((m.stamp_s, m.position_rad, m.velocity_rad_s))  # m is checked

    def to_command(self, output: TorqueCommand) -> Command:
        return Command(output.torque_nm)

    def extra_values(self, controller: Any, state: Any) -> tuple[float, ...]:
        p = None if state is None else payload_estimate_kg(controller, state)
        return (math.nan if p is None else p,)

    def derive(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        q = arrays["q_rad"]
        q0 = np.asarray(self.setpoint_rad)
        d = (end_effector_distance_m(q, q0, self.link_lengths_m) if self.distance is None
             else self.distance(q, q0))
        return {"error_mm": 1000.0 * d,
                "joint_error_rad": q - q0}

    def summary(self, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
        if len(arrays["t_s"]) == 0:
            return {}
        d = self.derive(arrays)
        t, err = arrays["t_s"], d["error_mm"]
        good = ~np.isnan(err)
        est = arrays["payload_estimate_kg"]
        return {
            "final_error_mm": float(err[good][-1]) if good.any() else None,
            "settling_s": {k: (settling_time_s(t[good], err[good], v) if good.any() else None)
                           for k, v in SETTLING_THRESHOLDS_MM.items()},
            "peak_torque_nm": float(np.nanmax(np.abs(arrays["torque_nm"]))),
            "final_payload_estimate_kg": None if np.isnan(est[-1]) else float(est[-1]),
        }


class TrackingAdapter(ArmAdapter):
    """``ArmAdapter`` for a tracking law: the error is measured from the trajectory.

    Derived at save time, besides ArmAdapter's (whose set point is the trajectory's end):
    ``tracking_error_rad`` = q - q_d(t) and ``tracking_error_mm``, the end-effector distance
    between q and q_d(t), with t the log's time since the start of the run (the tracking
    laws' reference time, ``control.tracking_factory.FromFirstSample``). The summary adds
    their RMS, maximum and final value.
    """

    def __init__(self, trajectory: Callable[[float], TrajectoryPoint],
                 link_lengths_m: tuple[float, float] = (0.5, 0.5),
                 distance: Callable[[Any, Any], Any] | None = None) -> None:
        super().__init__(trajectory(math.inf).position_rad, link_lengths_m, distance)
        self.trajectory = trajectory

    def derive(self, arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = super().derive(arrays)
        q = arrays["q_rad"]
        qd = np.array([self.trajectory(t).position_rad if math.isfinite(t) else
                       (math.nan,) * q.shape[1] for t in arrays["t_s"].tolist()],
                      dtype=float).reshape(q.shape)
        out["tracking_error_rad"] = q - qd
        out["tracking_error_mm"] = 1000.0 * (
            end_effector_distance_m(q, qd, self.link_lengths_m) if self.distance is None
            else self.distance(q, qd))
        return out

    def summary(self, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
        s = super().summary(arrays)
        if not s:
            return s
        err = self.derive(arrays)["tracking_error_mm"]
        err = err[~np.isnan(err)]
        if len(err):
            s["tracking_error_mm"] = {"rms": float(np.sqrt(np.mean(err ** 2))),
                                      "max": float(np.max(err)), "final": float(err[-1])}
        return s
