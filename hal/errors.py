"""The HAL's exception tree: one root, leaves that also inherit the matching builtin.

    HalError                                   any HAL failure
    +-- HalConfigError(HalError, ValueError)   bad URL, option or record value (before any I/O)
    |   +-- NonFiniteError                     a record field is nan or infinite
    +-- HalStateError(HalError, RuntimeError)  call not allowed in the lifecycle state
    +-- HalTimeoutError(HalError, TimeoutError) no measurement within the backend's deadline
    +-- HalConnectionError(HalError, ConnectionError) link lost (bus-off, device gone)
    +-- HalFaultError(HalError, RuntimeError)  the device reports a fault, or one was injected
    +-- HalDivergedError(HalError, ArithmeticError) the closed loop diverged (a simulated
    |                                          plant's state left every physical range)
    +-- HalStoppedError(HalError)              a wait was given up: the caller asked to stop

Catching the builtin (``except ValueError``) works as well as catching the HAL class, so the
command-line wrappers need no HAL-specific code to turn them into one-line messages.

A ``NonFiniteError`` raised while a loop runs (a record built from a measurement or from a
controller's output refusing nan) is the loop diverging, not a configuration error: the loop
reports it as divergence (``hal.loop.Outcome.DIVERGED``), naming the field and the time.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rtloop.control.divergence import Divergence


class HalError(Exception):
    """Root of every error raised by a HAL backend."""


class HalConfigError(HalError, ValueError):
    """A backend URL, option or record value is invalid; raised before any I/O."""


class NonFiniteError(HalConfigError):
    """A record's field is nan or infinite: ``field`` (e.g. ``"position_rad[0]"``), ``value``.

    At construction by a caller it is a bad value (a ``HalConfigError``); inside a running
    loop it means the loop diverged, and the loop reports it so.
    """

    def __init__(self, message: str, field: str, value: float) -> None:
        super().__init__(message)
        self.field = field
        self.value = value


class HalStateError(HalError, RuntimeError):
    """The call is not allowed in the backend's current lifecycle state."""


class HalTimeoutError(HalError, TimeoutError):
    """No measurement arrived within the backend's deadline."""


class HalConnectionError(HalError, ConnectionError):
    """The link to the device is lost."""


class HalFaultError(HalError, RuntimeError):
    """The device reports a fault (or the simulator injected one)."""


class HalDivergedError(HalError, ArithmeticError):
    """The closed loop diverged: ``divergence`` (``control.divergence.Divergence``) says when
    and which signal left its range; the message names the backend and says the same."""

    def __init__(self, message: str, divergence: Divergence) -> None:
        super().__init__(message)
        self.divergence = divergence


class HalStoppedError(HalError):
    """A wait for the device was given up because the caller asked to stop (a signal)."""
