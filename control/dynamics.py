"""Fixed-step integration of the robot dynamics (1) under a held torque.

The controller is sampled at t_k and its torque held over [t_k, t_k + h)
(zero-order hold); the plant state is advanced with classical RK4 over that
interval, in ``substeps`` equal steps. There is no variable-step solver and the
controller never runs inside the right-hand side.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from rtloop.control.robot import Acceleration3, RobotModel, Step3, Vector


def rk4_step(model: RobotModel, q: Vector, qd: Vector, u: Vector,
             h: float) -> tuple[Vector, Vector]:
    """One RK4 step of x' = (qd, qdd(q, qd, u)) with u constant; returns (q, qd) at t + h."""
    if len(q) == 3:
        return _rk4_step3(model, q, qd, u, h)
    acc = model.acceleration
    r = range(len(q))
    half = 0.5 * h
    a1 = acc(q, qd, u)
    v2 = tuple(qd[i] + half * a1[i] for i in r)
    a2 = acc(tuple(q[i] + half * qd[i] for i in r), v2, u)
    v3 = tuple(qd[i] + half * a2[i] for i in r)
    a3 = acc(tuple(q[i] + half * v2[i] for i in r), v3, u)
    v4 = tuple(qd[i] + h * a3[i] for i in r)
    a4 = acc(tuple(q[i] + h * v3[i] for i in r), v4, u)
    s = h / 6.0
    return (
        tuple(q[i] + s * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]) for i in r),
        tuple(qd[i] + s * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]) for i in r),
    )


def _rk4_step3(model: RobotModel, q: Vector, qd: Vector, u: Vector,
               h: float) -> tuple[Vector, Vector]:
    # The same formulas as rk4_step, unrolled for three joints: the generic version spends
    # more time building tuples than evaluating the dynamics (see bench/bench_arm.py).
    acc3 = model.three_joint_acceleration()
    if acc3 is None:
        def acc3(q1: float, q2: float, q3: float, v1: float, v2: float, v3: float,
                 u1: float, u2: float, u3: float) -> tuple[float, float, float]:
            a = model.acceleration((q1, q2, q3), (v1, v2, v3), (u1, u2, u3))
            return a[0], a[1], a[2]
    return rk4_step3(acc3, q, qd, u, h)


def rk4_step3(acc: Acceleration3, q: Vector, qd: Vector, u: Vector,
              h: float) -> tuple[Vector, Vector]:
    """``rk4_step`` for three joints, the vectors carried as local floats (the same sums)."""
    x1, x2, x3 = q
    v1, v2, v3 = qd
    u1, u2, u3 = u
    k = 0.5 * h
    a1, a2, a3 = acc(x1, x2, x3, v1, v2, v3, u1, u2, u3)
    w1, w2, w3 = v1 + k * a1, v2 + k * a2, v3 + k * a3
    b1, b2, b3 = acc(x1 + k * v1, x2 + k * v2, x3 + k * v3, w1, w2, w3, u1, u2, u3)
    y1, y2, y3 = v1 + k * b1, v2 + k * b2, v3 + k * b3
    c1, c2, c3 = acc(x1 + k * w1, x2 + k * w2, x3 + k * w3, y1, y2, y3, u1, u2, u3)
    z1, z2, z3 = v1 + h * c1, v2 + h * c2, v3 + h * c3
    d1, d2, d3 = acc(x1 + h * y1, x2 + h * y2, x3 + h * y3, z1, z2, z3, u1, u2, u3)
    s = h / 6.0
    return (
        (x1 + s * (v1 + 2.0 * (w1 + y1) + z1), x2 + s * (v2 + 2.0 * (w2 + y2) + z2),
         x3 + s * (v3 + 2.0 * (w3 + y3) + z3)),
        (v1 + s * (a1 + 2.0 * (b1 + c1) + d1), v2 + s * (a2 + 2.0 * (b2 + c2) + d2),
         v3 + s * (a3 + 2.0 * (b3 + c3) + d3)),
    )


def step3_of(model: RobotModel, compiled: bool = False) -> Step3 | None:
    """One RK4 step of a 3-joint model's closed form, ``(q, qd, u, h) -> (q, qd)``; None when
    it has none (then ``rk4_step``). ``compiled``: the model's compiled step where it has one
    (``Tomei3.compiled_step``, the same result to the bit), else this Python one."""
    if compiled:
        step: Step3 | None = getattr(model, "compiled_step", lambda: None)()
        if step is not None:
            return step
    acc3 = model.three_joint_acceleration() if model.n == 3 else None
    return None if acc3 is None else partial(rk4_step3, acc3)


Integrator = Callable[[Vector, Vector, Vector], tuple[Vector, Vector]]


def integrator(model: RobotModel, period_s: float, substeps: int = 1) -> Integrator:
    """``hold_and_integrate`` bound to a model, a period and a step count: ``(q, qd, u) ->
    (q, qd)`` one period later. A fixed-step loop resolves the model's fastest form once,
    not at every period."""
    if substeps < 1:
        raise ValueError(f"substeps = {substeps!r}: must be an integer >= 1")
    h = period_s / substeps
    acc3 = model.three_joint_acceleration() if model.n == 3 else None
    if acc3 is not None and substeps == 1:
        return lambda q, qd, u: rk4_step3(acc3, q, qd, u, h)
    return lambda q, qd, u: hold_and_integrate(model, q, qd, u, period_s, substeps)


def hold_and_integrate(model: RobotModel, q: Vector, qd: Vector, u: Vector, period_s: float,
                       substeps: int = 1) -> tuple[Vector, Vector]:
    """Advance (q, qd) by one control period with u held, in ``substeps`` RK4 steps."""
    if substeps < 1:
        raise ValueError(f"substeps = {substeps!r}: must be an integer >= 1")
    h = period_s / substeps
    acc3 = model.three_joint_acceleration() if len(q) == 3 else None
    for _ in range(substeps):
        q, qd = rk4_step(model, q, qd, u, h) if acc3 is None else rk4_step3(acc3, q, qd, u, h)
    return q, qd
