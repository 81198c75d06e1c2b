"""The three-joint arm of Tomei's case study (Section VI, eq. 36, Table I).

Joints: q1 base yaw, q2 shoulder elevation from the horizontal, q3 elbow.
The nonzero entries of B and e are (eq. 36, with c2 = cos q2, c23 = cos(q2 + q3)):

    B11 = a1 + a2 c2^2 + a3 c23^2 + a4 c2 c23
    B22 = a5 + a4 cos q3          B23 = B32 = a6 + a7 cos q3          B33 = a8
    e2  = b1 c2 + b2 c23          e3  = b2 c23                         e1 = 0

Every a_i and b_i is linear in the payload mass m_p between the two columns
of Table I (b1 = 189.1708 + 4.9008 m_p, b2 = 52.9286 + 4.9008 m_p), so
e(q) = e_A(q) + e_B(q) m_p. The potential is U = b1 sin q2 + b2 sin(q2 + q3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rtloop.control.robot import Acceleration3, Matrix, RobotModel, Step3, Vector

# Table I, payload 0 kg and 5 kg (a1..a8).
TABLE_I_A_0KG: Vector = (23.380, 9.2063, 2.4515, 5.4000, 82.399, 2.6274, 2.7000, 25.779)
TABLE_I_A_5KG: Vector = (23.380, 10.456, 3.7015, 7.9000, 84.899, 3.8744, 3.9500, 27.027)
# Section VI: b1, b2 = intercept + slope * m_p.
B_INTERCEPT: Vector = (189.1708, 52.9286)
B_SLOPE_PER_KG: Vector = (4.9008, 4.9008)

PARAMETER_NAMES = ("a1", "a2", "a3", "a4", "a5", "a6", "a7", "a8", "b1", "b2")


@dataclass(frozen=True)
class ArmParameters:
    """Payload-affine parameters: a(m_p) = a_0kg + a_slope m_p, b likewise."""

    a_0kg: Vector = TABLE_I_A_0KG
    a_slope_per_kg: Vector = tuple((h - z) / 5.0 for z, h in zip(TABLE_I_A_0KG, TABLE_I_A_5KG))
    b_0kg: Vector = B_INTERCEPT
    b_slope_per_kg: Vector = B_SLOPE_PER_KG
    link_lengths_m: tuple[float, float] = (0.5, 0.5)  # l2, l3
    friction_nm_s_per_rad: Vector = (0.0, 0.0, 0.0)

    def at_payload(self, payload_kg: float) -> Vector:
        """The ten parameters (a1..a8, b1, b2) for a payload mass, kg."""
        a = tuple(z + s * payload_kg for z, s in zip(self.a_0kg, self.a_slope_per_kg))
        b = tuple(z + s * payload_kg for z, s in zip(self.b_0kg, self.b_slope_per_kg))
        return a + b


def _inertia(p: Vector, c2: float, c23: float, c3: float) -> Matrix:
    a1, a2, a3, a4, a5, a6, a7, a8 = p[:8]
    b23 = a6 + a7 * c3
    return (
        (a1 + a2 * c2 * c2 + a3 * c23 * c23 + a4 * c2 * c23, 0.0, 0.0),
        (0.0, a5 + a4 * c3, b23),
        (0.0, b23, a8),
    )


def _inertia_derivative(p: Vector, q: Vector) -> tuple[Matrix, ...]:
    a2, a3, a4, a7 = p[1], p[2], p[3], p[6]
    q2, q3 = q[1], q[2]
    c2, s2 = math.cos(q2), math.sin(q2)
    c23, s23 = math.cos(q2 + q3), math.sin(q2 + q3)
    s3 = math.sin(q3)
    d2_11 = -2.0 * a2 * c2 * s2 - 2.0 * a3 * c23 * s23 - a4 * (s2 * c23 + c2 * s23)
    d3_11 = -2.0 * a3 * c23 * s23 - a4 * c2 * s23
    zero = ((0.0, 0.0, 0.0),) * 3
    return (
        zero,
        ((d2_11, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        ((d3_11, 0.0, 0.0), (0.0, -a4 * s3, -a7 * s3), (0.0, -a7 * s3, 0.0)),
    )


class Tomei3(RobotModel):
    """Tomei's 3-joint arm (eq. 36) carrying a payload of ``payload_kg``."""

    n = 3

    def __init__(self, payload_kg: float = 0.0, params: ArmParameters | None = None) -> None:
        if not math.isfinite(payload_kg) or payload_kg < 0.0:
            raise ValueError(f"payload_kg = {payload_kg!r}: must be a finite mass >= 0 kg")
        self.params = params or ArmParameters()
        self.payload_kg = payload_kg
        self.theta: Vector = self.params.at_payload(payload_kg)
        self.friction = self.params.friction_nm_s_per_rad
        self.acceleration3: Acceleration3 = _make_acceleration3(self.theta, self.friction)

    # --- model interface -------------------------------------------------------------
    def inertia(self, q: Vector) -> Matrix:
        return _inertia(self.theta, math.cos(q[1]), math.cos(q[1] + q[2]), math.cos(q[2]))

    def inertia_derivative(self, q: Vector) -> tuple[Matrix, ...]:
        return _inertia_derivative(self.theta, q)

    def potential(self, q: Vector) -> float:
        b1, b2 = self.theta[8], self.theta[9]
        return b1 * math.sin(q[1]) + b2 * math.sin(q[1] + q[2])

    def gravity_regressor(self, q: Vector) -> Matrix:
        c2, c23 = math.cos(q[1]), math.cos(q[1] + q[2])
        return ((0.0, 0.0), (c2, c23), (0.0, c23))

    @property
    def gravity_parameters(self) -> Vector:
        return self.theta[8:]

    def gravity(self, q: Vector) -> Vector:
        c2, c23 = math.cos(q[1]), math.cos(q[1] + q[2])
        b2c23 = self.theta[9] * c23
        return (0.0, self.theta[8] * c2 + b2c23, b2c23)

    # --- payload split e(q) = e_A(q) + e_B(q) m_p (Section VI) --------------------------
    def gravity_known_part(self, q: Vector) -> Vector:
        """e_A(q): the gravity vector of the arm without payload."""
        return _payload_affine_gravity(self.params.b_0kg, q)

    def gravity_payload_regressor(self, q: Vector) -> Vector:
        """e_B(q): the gravity torque per kilogram of payload, N m/kg."""
        return _payload_affine_gravity(self.params.b_slope_per_kg, q)

    def gravity_split(self, q: Vector) -> tuple[Vector, Vector]:
        """(e_A(q), e_B(q)) together: the adaptive PD needs both at every sample, and they
        share their two cosines."""
        c2, c23 = math.cos(q[1]), math.cos(q[1] + q[2])
        (a1, a2), (b1, b2) = self.params.b_0kg, self.params.b_slope_per_kg
        return (0.0, a1 * c2 + a2 * c23, a2 * c23), (0.0, b1 * c2 + b2 * c23, b2 * c23)

    # --- fast forward dynamics for the plant (closed form of eq. 1) --------------------
    def acceleration(self, q: Vector, qd: Vector, u: Vector) -> Vector:
        """qdd from (1), with C qd expanded from the Christoffel symbols of (36)."""
        return self.acceleration3(q[0], q[1], q[2], qd[0], qd[1], qd[2], u[0], u[1], u[2])

    def three_joint_acceleration(self) -> Acceleration3:
        return self.acceleration3

    def compiled_step(self) -> Step3:
        """``dynamics.rk4_step3`` of this arm, compiled (``control.batch_kernel.rk4_step3``):
        the same operations, the same (q, qd) to the bit, in a sixth of the time. What the
        simulated plant of ``sim://`` steps with; importing numba and loading (or, the first
        time, compiling) the kernel is paid here, once."""
        from rtloop.control.batch_kernel import rk4_step3

        th, f = np.array(self.theta, dtype=float), np.array(self.friction, dtype=float)

        def step(q: Vector, qd: Vector, u: Vector, h: float) -> tuple[Vector, Vector]:
            x1, x2, x3 = q
            v1, v2, v3 = qd
            u1, u2, u3 = u
            out: tuple[Vector, Vector] = rk4_step3(th, f, x1, x2, x3, v1, v2, v3, u1, u2, u3, h)
            return out
        step((0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 1e-3)  # loaded (or compiled) now, not later
        return step

    # --- parameter regressor for the tracking laws ------------------------------------
    def regressor(self, q: Vector, qd: Vector, qd_r: Vector, qdd_r: Vector) -> Matrix:
        """Y(q, qd, qd_r, qdd_r), 3 x 10, with Y theta = B qdd_r + C(q, qd) qd_r + e(q).

        Columns follow ``PARAMETER_NAMES`` (a1..a8, b1, b2); every term of B, C and e
        is linear in them (Property 2), so column i is the model evaluated with the
        i-th unit parameter vector.
        """
        c2, c23, c3 = math.cos(q[1]), math.cos(q[1] + q[2]), math.cos(q[2])
        cols = []
        for i in range(8):
            unit = tuple(1.0 if k == i else 0.0 for k in range(10))
            bq = _inertia(unit, c2, c23, c3)
            d = _inertia_derivative(unit, q)
            col = []
            for r in range(3):
                acc = sum(bq[r][j] * qdd_r[j] for j in range(3))
                for j in range(3):
                    cij = 0.5 * sum((d[k][r][j] + d[j][r][k] - d[r][j][k]) * qd[k]
                                    for k in range(3))
                    acc += cij * qd_r[j]
                col.append(acc)
            cols.append(col)
        cols.append([0.0, c2, 0.0])
        cols.append([0.0, c23, c23])
        return tuple(tuple(cols[c][r] for c in range(10)) for r in range(3))


def _make_acceleration3(theta: Vector, friction: Vector) -> Acceleration3:
    """The closed-form forward dynamics of (1)+(36) with the parameters bound as constants.

    C qd is expanded from the Christoffel symbols: with D2 = dB11/dq2, D3 = dB11/dq3,
    E3 = dB22/dq3, G3 = dB23/dq3 (the only nonzero derivatives of B),
    h1 = qd1 (D2 qd2 + D3 qd3), h2 = qd3 (E3 qd2 + G3 qd3) - D2 qd1^2 / 2,
    h3 = -(D3 qd1^2 + E3 qd2^2) / 2; then B qdd = u - h - e - F qd is solved with
    B11 alone and the 2 x 2 block of joints 2-3 by Cramer's rule. The parameters are
    bound as closure constants and the vectors passed as nine floats: this runs four times
    per RK4 step, and building and indexing tuples cost as much as the formulas
    (bench/bench_speed.py). The viscous friction F qd is a torque: with any, it is taken
    from u before the same formulas; without (the paper's arm), those are all there is.
    """
    a1, a2, a3, a4, a5, a6, a7, a8, b1, b2 = theta
    f1, f2, f3 = friction
    cos, sin = math.cos, math.sin

    def acceleration(q1: float, q2: float, q3: float, qd1: float, qd2: float, qd3: float,
                     u1: float, u2: float, u3: float) -> tuple[float, float, float]:
        c2, s2, c3, s3 = cos(q2), sin(q2), cos(q3), sin(q3)
        c23, s23 = c2 * c3 - s2 * s3, s2 * c3 + c2 * s3
        d3_11 = -2.0 * a3 * c23 * s23 - a4 * c2 * s23
        d2_11 = -2.0 * a2 * c2 * s2 + d3_11 - a4 * s2 * c23
        d3_22 = -a4 * s3
        d3_23 = -a7 * s3
        b2c23 = b2 * c23
        r1 = u1 - qd1 * (d2_11 * qd2 + d3_11 * qd3)
        r2 = (u2 - qd3 * (d3_22 * qd2 + d3_23 * qd3) + 0.5 * d2_11 * qd1 * qd1
              - b1 * c2 - b2c23)
        r3 = u3 + 0.5 * (d3_11 * qd1 * qd1 + d3_22 * qd2 * qd2) - b2c23
        m22 = a5 + a4 * c3
        m23 = a6 + a7 * c3
        det = m22 * a8 - m23 * m23
        return ((r1 / (a1 + a2 * c2 * c2 + a3 * c23 * c23 + a4 * c2 * c23),
                 (a8 * r2 - m23 * r3) / det, (m22 * r3 - m23 * r2) / det))

    if not (f1 or f2 or f3):
        return acceleration

    def with_friction(q1: float, q2: float, q3: float, qd1: float, qd2: float, qd3: float,
                      u1: float, u2: float, u3: float) -> tuple[float, float, float]:
        return acceleration(q1, q2, q3, qd1, qd2, qd3,
                            u1 - f1 * qd1, u2 - f2 * qd2, u3 - f3 * qd3)

    return with_friction


def _payload_affine_gravity(b: Vector, q: Vector) -> Vector:
    c2, c23 = math.cos(q[1]), math.cos(q[1] + q[2])
    return (0.0, b[0] * c2 + b[1] * c23, b[1] * c23)


def end_effector_position(q: npt.ArrayLike,
                          link_lengths_m: tuple[float, float] = (0.5, 0.5)) -> np.ndarray:
    """Forward kinematics of the anthropomorphic arm, metres: the one copy in the package.

    x = cos q1 (l2 cos q2 + l3 cos(q2 + q3)), y = sin q1 (...), z = l2 sin q2 + l3 sin(q2 + q3).

    Args:
        q: joint angles, rad: one joint vector (a tuple of three) or an array of shape (..., 3)
            (a recorded run); the kinematics is evaluated along the last axis.
        link_lengths_m: (l2, l3), the upper arm and the forearm, m (the robot configuration).

    Returns:
        The end-effector positions (x, y, z), shape (..., 3); unpack a single one as
        ``x, y, z = end_effector_position(q)``.

    Raises:
        ValueError: the last axis of ``q`` does not hold three joint angles.
    """
    x = np.asarray(q, dtype=float)
    if x.shape[-1:] != (3,):
        raise ValueError(f"q: shape {x.shape}: expected three joint angles along the last axis, "
                         "shape (..., 3)")
    l2, l3 = link_lengths_m
    q2, q23 = x[..., 1], x[..., 1] + x[..., 2]
    reach = l2 * np.cos(q2) + l3 * np.cos(q23)
    return np.stack([np.cos(x[..., 0]) * reach, np.sin(x[..., 0]) * reach,
                     l2 * np.sin(q2) + l3 * np.sin(q23)], axis=-1)


def end_effector_distance_m(q: npt.ArrayLike, q0: npt.ArrayLike,
                            link_lengths_m: tuple[float, float] = (0.5, 0.5)) -> np.ndarray:
    """Cartesian distance between the end effector at q and at q0, metres, shape (...).

    ``q`` and ``q0`` broadcast: a recorded run of shape (n, 3) against one set point.
    Two single joint vectors are computed as floats (``casestudy.initial_offset_rad``
    bisects on this: NumPy's call overhead on three numbers is 40 times the arithmetic).
    """
    x, x0 = np.asarray(q, dtype=float), np.asarray(q0, dtype=float)
    if x.shape == x0.shape == (3,):
        one: np.ndarray = np.asarray(math.dist(_position(x.tolist(), link_lengths_m),
                                               _position(x0.tolist(), link_lengths_m)))
        return one
    d: np.ndarray = np.linalg.norm(end_effector_position(x, link_lengths_m)
                                   - end_effector_position(x0, link_lengths_m), axis=-1)
    return d


def _position(q: list[float], link_lengths_m: tuple[float, float]) -> tuple[float, ...]:
    """``end_effector_position`` of one joint vector, as floats (the same formulas)."""
    l2, l3 = link_lengths_m
    q1, q2, q3 = q
    q23 = q2 + q3
    reach = l2 * math.cos(q2) + l3 * math.cos(q23)
    return math.cos(q1) * reach, math.sin(q1) * reach, l2 * math.sin(q2) + l3 * math.sin(q23)


def end_effector_error_m(q: Vector, q0: Vector,
                         link_lengths_m: tuple[float, float] = (0.5, 0.5)) -> float:
    """Cartesian distance between the end effector at q and at the set point q0, metres."""
    return float(end_effector_distance_m(q, q0, link_lengths_m))
