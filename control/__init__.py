"""rtloop's control laws and models, pure Python (no I/O): the public API.

Models (``RobotModel``, Tomei's arm ``Tomei3``), the laws of Tomei 1991 and the ones it is
compared with (``PDGravity``, ``PDSetpointGravity``, ``PID``, ``PIDGravity``, ``AdaptivePD``,
``AdaptiveTracking``, ``SlotineLi``), their records (``JointMeasurement``,
``TorqueCommand``), the fixed-step simulation (``simulate``), the configuration
(``load_config``) and the factories that build the named laws from it. Every law is a pure
``step(state, measurement, dt) -> (command, next_state)``; see docs/library.md.
"""

from rtloop.control.adaptive_pd import AdaptivePD
from rtloop.control.config import Config, ConfigError, load_config
from rtloop.control.factory import REGULATORS, make_regulator
from rtloop.control.pd import PDGravity, PDSetpointGravity
from rtloop.control.pid import PID, PIDGravity
from rtloop.control.robot import Matrix, RobotModel, Vector
from rtloop.control.simulate import SimResult, simulate
from rtloop.control.tomei3 import ArmParameters, Tomei3
from rtloop.control.tracking import AdaptiveTracking, SlotineLi
from rtloop.control.tracking_factory import TRACKERS, make_tracker
from rtloop.control.trajectory import QuinticTrajectory, TabulatedTrajectory, TrajectoryPoint
from rtloop.control.types import (JointMeasurement, MeasurementError, TorqueCommand,
                                  TorqueLimiter, check_measurement)
from rtloop.control.velocity_filter import VelocityFilter, WithVelocityEstimate

__all__ = [
    "REGULATORS", "TRACKERS", "AdaptivePD", "AdaptiveTracking", "ArmParameters", "Config",
    "ConfigError", "JointMeasurement", "Matrix", "MeasurementError", "PDGravity",
    "PDSetpointGravity", "PID", "PIDGravity", "QuinticTrajectory", "RobotModel", "SimResult",
    "SlotineLi", "TabulatedTrajectory", "Tomei3", "TorqueCommand", "TorqueLimiter", "Vector",
    "TrajectoryPoint", "VelocityFilter", "WithVelocityEstimate", "check_measurement",
    "load_config", "make_regulator", "make_tracker", "simulate",
]
