"""Integer fixed-point versions of the regulators, as firmware on a 32-bit MCU would run them.

``make_fixed_regulator(name, config, true_payload_kg)`` returns a controller with the float
interface (``initial_state``, ``step``, ``payload_estimate_kg``) whose step quantizes the
measurement at the wire, runs the integer law and converts the torque back to N m. See
docs/fixed-point.md for the formats, the rounding rule and the error bounds.
"""

from rtloop.control.fixed.adapter import FIXED_REGULATORS, FixedRegulator, make_fixed_regulator
from rtloop.control.fixed.derive import Derivation, derive
from rtloop.control.fixed.settings import FixedConfig, FixedConfigError, fixed_config_from_dict

__all__ = ["FIXED_REGULATORS", "Derivation", "FixedConfig", "FixedConfigError",
           "FixedRegulator", "derive", "fixed_config_from_dict", "make_fixed_regulator"]
