"""The contract every HAL backend honours, as a test class to subclass per backend.

A backend's test module subclasses ``BackendContract`` and sets ``url`` (and overrides
``make_clock`` or ``make_backend`` if it needs a peer or real time); pytest then runs every
test below against it. ``advance()`` lets time pass between reads.

The suite is device-neutral: commands are the backend's ``shape.zero_command()``, a sample
is checked by ``check_sample`` and the commands the plant cannot take are ``wrong_commands``;
a device whose records differ overrides those two hooks, not the tests.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest

from rtloop.hal.backend import Backend, State
from rtloop.hal.clock import Clock, SteppedClock
from rtloop.hal.errors import HalConfigError, HalError, HalStateError
from rtloop.hal.records import (
    AgvCommand,
    AgvMeasurement,
    AgvShape,
    AnyCommand,
    AnyMeasurement,
    Command,
    Measurement,
)
from rtloop.hal.url import open_backend


class BackendContract:
    url: str = ""
    period_s: float = 1e-3

    def make_clock(self) -> Clock:
        return SteppedClock()

    def make_backend(self, clock: Clock) -> Backend:
        return open_backend(self.url, clock)

    def advance(self) -> None:
        self.clock.sleep_until(self.clock.now() + self.period_s)

    def check_sample(self, backend: Backend, m: AnyMeasurement) -> None:
        """A sample is its device's record, fits the plant shape and holds finite numbers."""
        shape = backend.shape
        if isinstance(shape, AgvShape):         # each device reads its own record
            assert isinstance(m, AgvMeasurement)
            assert len(m.heads) == shape.n_heads
            values = m.wheel_angle_rad + m.wheel_speed_rad_s
        else:
            assert isinstance(m, Measurement)
            assert len(m.position_rad) == shape.n_joints
            values = m.position_rad + m.velocity_rad_s
        assert all(math.isfinite(x) for x in values)

    def wrong_commands(self, backend: Backend) -> list[AnyCommand]:
        """Commands this plant cannot take: another device's record, a wrong length."""
        shape = backend.shape
        if isinstance(shape, AgvShape):         # the arm's record does not fit the AGV
            return [Command((0.0, 0.0))]
        return [Command((0.0,) * (shape.n_joints + 1)), AgvCommand((0.0, 0.0))]

    @pytest.fixture
    def backend(self) -> Iterator[Backend]:
        self.clock = self.make_clock()
        b = self.make_backend(self.clock)
        try:
            yield b
        finally:
            b.close()

    @pytest.fixture
    def active(self, backend: Backend) -> Backend:
        backend.configure()
        backend.activate()
        return backend

    def test_starts_unconfigured_and_refuses_io(self, backend: Backend) -> None:
        assert backend.state is State.UNCONFIGURED
        with pytest.raises(HalStateError, match="read"):
            backend.read()
        with pytest.raises(RuntimeError, match="write"):
            backend.write(backend.shape.zero_command())
        with pytest.raises(HalStateError, match="activate"):
            backend.activate()

    def test_inactive_reads_but_refuses_commands(self, backend: Backend) -> None:
        backend.configure()
        assert backend.state is State.INACTIVE
        self.check_sample(backend, backend.read())
        with pytest.raises(HalStateError, match="INACTIVE"):
            backend.write(backend.shape.zero_command())
        with pytest.raises(HalStateError):
            backend.configure()

    def test_active_accepts_commands_and_stamps_advance(self, active: Backend) -> None:
        stamps = []
        for _ in range(5):
            m = active.read()
            self.check_sample(active, m)
            stamps.append(m.stamp_s)
            active.write(active.shape.zero_command())
            self.advance()
        assert stamps == sorted(stamps) and stamps[-1] > stamps[0]
        assert active.state is State.ACTIVE

    def test_a_command_of_the_wrong_shape_is_refused_without_fault(self, active: Backend) -> None:
        for wrong in self.wrong_commands(active):
            with pytest.raises(HalConfigError, match="Command|torque_nm"):
                active.write(wrong)
        assert active.state is State.ACTIVE
        active.write(active.shape.zero_command())

    def test_deactivate_then_reactivate(self, active: Backend) -> None:
        active.deactivate()
        assert active.state is State.INACTIVE
        with pytest.raises(HalStateError):
            active.write(active.shape.zero_command())
        active.read()
        active.activate()
        active.write(active.shape.zero_command())
        assert active.state is State.ACTIVE

    def test_close_is_idempotent_from_every_state(self, backend: Backend) -> None:
        backend.configure()
        backend.activate()
        backend.close()
        backend.close()
        assert backend.state is State.FINALIZED
        with pytest.raises(HalError):
            backend.read()

    def test_context_manager_closes_on_error(self, backend: Backend) -> None:
        with pytest.raises(ZeroDivisionError):
            with backend:
                backend.activate()
                1 / 0
        assert backend.state is State.FINALIZED
