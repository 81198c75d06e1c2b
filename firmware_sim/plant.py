"""The simulated arm: rigid-body dynamics under a held torque, with a brake.

The torque written by the host is held until the next write (zero-order hold); the state
is advanced lazily to the time asked for, with classical RK4 from ``control.dynamics`` in
equal steps no longer than ``step_s``. While the brake is engaged (the drive is disabled)
the arm is held still and time passes without motion. With ``compiled`` the steps of the
paper's arm are its compiled kernel (``Tomei3.compiled_step``: the same numbers, six times
faster; ``sim://`` takes it, the firmware processes keep the Python one, which starts at once).

A state that leaves every physical range (``control.divergence``: an unstable loop) raises
``DivergedError`` naming the time and the signal, instead of integrating on into nan.
"""

from __future__ import annotations

import math

from rtloop.control.divergence import Divergence, DivergedError, check_arm_state
from rtloop.control.dynamics import hold_and_integrate, step3_of
from rtloop.control.robot import RobotModel, Step3, Vector


class ArmPlant:
    """An n-joint arm started at rest at ``q_init`` at time ``t_s``, brake engaged."""

    def __init__(self, model: RobotModel, q_init: Vector, step_s: float, t_s: float = 0.0,
                 qd_init: Vector | None = None, compiled: bool = False) -> None:
        if not (math.isfinite(step_s) and step_s > 0.0):
            raise ValueError(f"step_s = {step_s!r}: the integration step must be > 0 s")
        if len(q_init) != model.n:
            raise ValueError(f"q_init has {len(q_init)} entries: the model has {model.n} joints")
        self.model = model
        self.step_s = step_s
        self.t_s = float(t_s)
        self.q: Vector = tuple(float(x) for x in q_init)
        self.qd: Vector = tuple(qd_init) if qd_init is not None else (0.0,) * model.n
        self.torque_nm: Vector = (0.0,) * model.n
        self.brake_engaged = True
        #: step with the model's compiled step where it has one (dynamics.step3_of)
        self.compiled = compiled
        self._step3_of: RobotModel = model  # the model _step3 was taken from
        self._step3: Step3 | None = step3_of(model, compiled)  # found here: never mid-run

    def hold(self, torque_nm: Vector) -> None:
        """Apply ``torque_nm`` from now until the next call."""
        self.torque_nm = torque_nm

    def release_brake(self) -> None:
        self.brake_engaged = False

    def engage_brake(self) -> None:
        """Stop the arm where it is and hold it; the held torque is cleared."""
        self.brake_engaged = True
        self.qd = (0.0,) * self.model.n
        self.torque_nm = (0.0,) * self.model.n

    def advance_to(self, t_s: float) -> None:
        """Integrate from the current time to ``t_s`` with the held torque."""
        elapsed = t_s - self.t_s
        if elapsed <= 0.0:
            return
        self.t_s = t_s
        if self.brake_engaged:
            return
        # 1e-9 keeps an interval equal to n steps up to rounding at n steps, not n + 1.
        n = max(1, math.ceil(elapsed / self.step_s - 1e-9))
        model = self.model
        if model is not self._step3_of:  # the 3-joint closed form, found once per model
            self._step3_of = model
            self._step3 = step3_of(model, self.compiled)
        step = self._step3
        try:
            if step is None:
                self.q, self.qd = hold_and_integrate(model, self.q, self.qd, self.torque_nm,
                                                     elapsed, n)
            elif n == 1:  # hold_and_integrate's one step, direct
                self.q, self.qd = step(self.q, self.qd, self.torque_nm, elapsed)
            else:  # hold_and_integrate's steps, with the model's own step
                q, qd, u, h = self.q, self.qd, self.torque_nm, elapsed / n
                for _ in range(n):
                    q, qd = step(q, qd, u, h)
                self.q, self.qd = q, qd
        except (ValueError, OverflowError) as exc:  # cos(inf): "math domain error"
            raise DivergedError(Divergence(t_s, f"integration ({exc})", math.nan, math.inf),
                                "the simulated arm") from exc
        diverged = check_arm_state(t_s, self.q, self.qd, self.torque_nm)
        if diverged is not None:
            raise DivergedError(diverged, "the simulated arm")
