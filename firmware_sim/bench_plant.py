"""The simulated arm with what a bench adds: Coulomb friction, a disturbance torque, a
payload change, first-order actuator lag.

``BenchPlant`` is an ``ArmPlant`` (same brake, same lazy integration to the time asked for,
same divergence check) whose integration adds, per ``BenchEffects``:

- Coulomb friction ``F_c sign(qd)`` beside the model's viscous ``F qd``, with stiction
  (Karnopp): a joint slower than ``STICK_RAD_S`` whose other torques (command, disturbance,
  gravity, Coriolis, viscous) stay within ``+-F_c`` is held still, so the arm stops inside
  the band a PD law predicts, |Kp q~| <= F_c, instead of creeping to zero;
- a disturbance torque added to the command, a step from ``disturbance_at_s`` or a pulse of
  ``disturbance_for_s``;
- the payload switched to ``payload_change_kg`` at ``payload_change_at_s`` (the model is
  rebuilt: inertia and gravity change together, as when a load is gripped);
- first-order lag of the actuator, ``lag_s * tau' = u - tau``: the torque that reaches the
  joints follows the command with time constant ``lag_s`` (0 = none).

Times are seconds from ``t0_s`` (the backend's configure()). Integration is split at the
events so a step or pulse acts from its instant; within each RK4 step the lagged torque is
held at its exact mean over the step (the lag's ODE is solved in closed form).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from rtloop.control.divergence import Divergence, DivergedError, check_arm_state
from rtloop.control.dynamics import rk4_step
from rtloop.control.robot import RobotModel, Vector
from rtloop.firmware_sim.plant import ArmPlant

#: below this speed a joint can stick (Karnopp's band), rad/s: well under one encoder count
#: per period at 2^16 counts and 1 kHz (0.096 rad/s), far above RK4's round-off
STICK_RAD_S = 1e-4


@dataclass(frozen=True)
class BenchEffects:
    """What the bench adds to the rigid arm; each default is "absent".

    coulomb_nm: per-joint Coulomb friction F_c, N m (None: none).
    disturbance_nm: per-joint torque added to the command, N m (None: none), from
        disturbance_at_s, for disturbance_for_s (None: a step, for ever).
    payload_change_kg: the payload from payload_change_at_s on (None: no change).
    lag_s: actuator time constant, s (0: the command reaches the joints at once).
    """

    coulomb_nm: Vector | None = None
    disturbance_nm: Vector | None = None
    disturbance_at_s: float = 0.0
    disturbance_for_s: float | None = None
    payload_change_kg: float | None = None
    payload_change_at_s: float = 0.0
    lag_s: float = 0.0

    @property
    def active(self) -> bool:
        return (self.coulomb_nm is not None or self.disturbance_nm is not None
                or self.payload_change_kg is not None or self.lag_s > 0.0)

    def disturbance(self, since_s: float) -> Vector | None:
        """The disturbance torque at ``since_s`` after t0 (None: none then)."""
        d = self.disturbance_nm
        if d is None or since_s < self.disturbance_at_s:
            return None
        if self.disturbance_for_s is not None and \
                since_s >= self.disturbance_at_s + self.disturbance_for_s:
            return None
        return d

    def events(self) -> list[float]:
        """The times (from t0) at which the plant changes."""
        out = []
        if self.disturbance_nm is not None:
            out.append(self.disturbance_at_s)
            if self.disturbance_for_s is not None:
                out.append(self.disturbance_at_s + self.disturbance_for_s)
        if self.payload_change_kg is not None:
            out.append(self.payload_change_at_s)
        return sorted(out)


class BenchPlant(ArmPlant):
    """An ArmPlant with ``BenchEffects`` (see the module docstring).

    ``model_at(payload_kg)`` builds the model for a payload change; ``applied_torque_nm`` is
    the torque reaching the joints now (the lagged command plus the disturbance).
    """

    def __init__(self, model: RobotModel, q_init: Vector, step_s: float, t_s: float,
                 effects: BenchEffects, model_at: Callable[[float], RobotModel],
                 qd_init: Vector | None = None) -> None:
        super().__init__(model, q_init, step_s, t_s, qd_init)
        for name, v in (("coulomb_nm", effects.coulomb_nm),
                        ("disturbance_nm", effects.disturbance_nm)):
            if v is not None and len(v) != model.n:
                raise ValueError(f"{name} has {len(v)} entries: the model has {model.n} joints")
        self.effects = effects
        self.t0_s = float(t_s)
        self._model_at = model_at
        self._events = [self.t0_s + e for e in effects.events()]
        self.actuator_nm: Vector = (0.0,) * model.n  # the lagged torque (= command if no lag)
        self._switched = False

    @property
    def applied_torque_nm(self) -> Vector:
        d = self.effects.disturbance(self.t_s - self.t0_s)
        tau = self.actuator_nm if self.effects.lag_s > 0.0 else self.torque_nm
        return tau if d is None else tuple(a + b for a, b in zip(tau, d))

    def engage_brake(self) -> None:
        super().engage_brake()
        self.actuator_nm = (0.0,) * self.model.n

    def advance_to(self, t_s: float) -> None:
        """Integrate to ``t_s``, split at the effects' events (see the module docstring)."""
        if t_s <= self.t_s:
            return
        if self.brake_engaged:
            self.t_s = t_s
            self._switch_payload()
            return
        for edge in [e for e in self._events if self.t_s < e < t_s] + [t_s]:
            self._segment(edge)
            self._switch_payload()
        diverged = check_arm_state(t_s, self.q, self.qd, self.torque_nm)
        if diverged is not None:
            raise DivergedError(diverged, "the simulated arm")

    def _switch_payload(self) -> None:
        e = self.effects
        if (e.payload_change_kg is not None and not self._switched
                and self.t_s >= self.t0_s + e.payload_change_at_s):
            self.model = self._model_at(e.payload_change_kg)
            self._switched = True

    def _segment(self, t_end: float) -> None:
        """Integrate from self.t_s to t_end with the disturbance of this segment."""
        elapsed = t_end - self.t_s
        n = max(1, math.ceil(elapsed / self.step_s - 1e-9))
        h = elapsed / n
        d = self.effects.disturbance(self.t_s - self.t0_s)
        lag = self.effects.lag_s
        # the lag: tau(t + h) = u + (tau - u) r, mean over the step u + (tau - u) (1 - r) T / h
        r = math.exp(-h / lag) if lag > 0.0 else 0.0
        mean_part = (1.0 - r) * lag / h if lag > 0.0 else 0.0
        u = self.torque_nm
        try:
            for _ in range(n):
                if lag > 0.0:
                    tau = tuple(ui + (ai - ui) * mean_part for ui, ai in zip(u, self.actuator_nm))
                    self.actuator_nm = tuple(ui + (ai - ui) * r
                                             for ui, ai in zip(u, self.actuator_nm))
                else:
                    tau = u
                if d is not None:
                    tau = tuple(a + b for a, b in zip(tau, d))
                self._step(tau, h)
        except (ValueError, OverflowError) as exc:  # cos(inf): "math domain error"
            raise DivergedError(Divergence(t_end, f"integration ({exc})", math.nan, math.inf),
                                "the simulated arm") from exc
        self.t_s = t_end

    def _step(self, tau: Vector, h: float) -> None:
        fc = self.effects.coulomb_nm
        if fc is None:
            self.q, self.qd = rk4_step(self.model, self.q, self.qd, tau, h)
            return
        before = self.qd
        friction = _CoulombModel(self.model, fc)
        self.q, self.qd = rk4_step(friction, self.q, self.qd, tau, h)
        # stiction: a joint that stopped (slow, or reversed in the step) stays stopped if the
        # other torques cannot break it free
        net = friction.net_torque(self.q, self.qd, tau)
        self.qd = tuple(0.0 if (abs(v) < STICK_RAD_S or v * v0 < 0.0) and abs(t) <= f else v
                        for v, v0, t, f in zip(self.qd, before, net, fc))


class _CoulombModel(RobotModel):
    """``model`` with Karnopp Coulomb friction subtracted from the torque (forward dynamics
    only: what RK4 needs)."""

    def __init__(self, model: RobotModel, coulomb_nm: Vector) -> None:
        self.inner = model
        self.n = model.n
        self.friction = model.friction
        self.coulomb = coulomb_nm

    def net_torque(self, q: Vector, qd: Vector, u: Vector) -> Vector:
        """u - C(q, qd) qd - e(q) - F qd: what friction must hold for the joint to stay."""
        m = self.inner
        c = m.coriolis(q, qd)
        e = m.gravity(q)
        return tuple(u[i] - sum(c[i][j] * qd[j] for j in range(self.n)) - e[i]
                     - self.friction[i] * qd[i] for i in range(self.n))

    def acceleration(self, q: Vector, qd: Vector, u: Vector) -> Vector:
        slow = any(abs(v) < STICK_RAD_S for v in qd)
        net = self.net_torque(q, qd, u) if slow else None
        f = []
        for i, (v, fc) in enumerate(zip(qd, self.coulomb)):
            if abs(v) >= STICK_RAD_S:
                f.append(math.copysign(fc, v))
            else:  # Karnopp: friction holds up to fc against the net torque
                assert net is not None
                f.append(max(-fc, min(fc, net[i])))
        return self.inner.acceleration(q, qd, tuple(a - b for a, b in zip(u, f)))

    # the rest of the model interface is the inner model's
    def inertia(self, q: Vector) -> tuple[tuple[float, ...], ...]:
        return self.inner.inertia(q)

    def inertia_derivative(self, q: Vector) -> tuple[tuple[tuple[float, ...], ...], ...]:
        return self.inner.inertia_derivative(q)

    def potential(self, q: Vector) -> float:
        return self.inner.potential(q)

    def gravity_regressor(self, q: Vector) -> tuple[tuple[float, ...], ...]:
        return self.inner.gravity_regressor(q)

    @property
    def gravity_parameters(self) -> Vector:
        return self.inner.gravity_parameters
