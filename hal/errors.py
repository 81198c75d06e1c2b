"""The HAL's exception tree: one root, leaves that also inherit the matching builtin.

    HalError                                   any HAL failure
    +-- HalConfigError(HalError, ValueError)   bad URL, option or record value (before any I/O)
    +-- HalStateError(HalError, RuntimeError)  call not allowed in the lifecycle state
    +-- HalTimeoutError(HalError, TimeoutError) no measurement within the backend's deadline
    +-- HalConnectionError(HalError, ConnectionError) link lost (bus-off, device gone)
    +-- HalFaultError(HalError, RuntimeError)  the device reports a fault, or one was injected

Catching the builtin (``except ValueError``) works as well as catching the HAL class, so the
command-line wrappers need no HAL-specific code to turn them into one-line messages.
"""

from __future__ import annotations


class HalError(Exception):
    """Root of every error raised by a HAL backend."""


class HalConfigError(HalError, ValueError):
    """A backend URL, option or record value is invalid; raised before any I/O."""


class HalStateError(HalError, RuntimeError):
    """The call is not allowed in the backend's current lifecycle state."""


class HalTimeoutError(HalError, TimeoutError):
    """No measurement arrived within the backend's deadline."""


class HalConnectionError(HalError, ConnectionError):
    """The link to the device is lost."""


class HalFaultError(HalError, RuntimeError):
    """The device reports a fault (or the simulator injected one)."""
