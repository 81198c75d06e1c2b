"""Properties of the arm model (eq. 36): Property 1, e = dU/dq, energy, regressor."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given

from rtloop.control.dynamics import hold_and_integrate
from rtloop.control.robot import RobotModel
from rtloop.control.tomei3 import (TABLE_I_A_0KG, TABLE_I_A_5KG, ArmParameters, Tomei3,
                            end_effector_position)
from tests.control.strategies import joint_positions, joint_velocities, payloads, torques


@given(q=joint_positions, m=payloads)
def test_inertia_is_symmetric_positive_definite(q, m):
    b = np.array(Tomei3(m).inertia(q))
    assert np.allclose(b, b.T, rtol=0, atol=0)
    assert np.linalg.eigvalsh(b)[0] > 0.0


@given(q=joint_positions, qd=joint_velocities, m=payloads)
def test_bdot_minus_2c_is_skew_symmetric(q, qd, m):
    arm = Tomei3(m)
    d = np.array(arm.inertia_derivative(q))
    b_dot = np.einsum("kij,k->ij", d, np.array(qd))
    n = b_dot - 2.0 * np.array(arm.coriolis(q, qd))
    assert np.allclose(n, -n.T, atol=1e-9)
    assert np.allclose(b_dot, np.array(arm.coriolis(q, qd)) + np.array(arm.coriolis(q, qd)).T,
                       atol=1e-9)  # eq. (3)


@given(q=joint_positions)
def test_inertia_derivative_matches_finite_differences(q):
    arm = Tomei3(5.0)
    d = np.array(arm.inertia_derivative(q))
    h = 1e-6
    for k in range(3):
        qp, qm = list(q), list(q)
        qp[k] += h
        qm[k] -= h
        fd = (np.array(arm.inertia(tuple(qp))) - np.array(arm.inertia(tuple(qm)))) / (2 * h)
        assert np.allclose(d[k], fd, atol=1e-6)


@given(q=joint_positions, m=payloads)
def test_gravity_is_gradient_of_potential(q, m):
    arm = Tomei3(m)
    h = 1e-6
    grad = []
    for k in range(3):
        qp, qm = list(q), list(q)
        qp[k] += h
        qm[k] -= h
        grad.append((arm.potential(tuple(qp)) - arm.potential(tuple(qm))) / (2 * h))
    assert np.allclose(arm.gravity(q), grad, atol=1e-6)
    # and e = e_A + e_B m_p (Section VI)
    split = np.add(arm.gravity_known_part(q), np.multiply(arm.gravity_payload_regressor(q), m))
    assert np.allclose(arm.gravity(q), split, atol=1e-9)


def test_table_i_columns_are_reproduced():
    p = ArmParameters()
    assert np.allclose(p.at_payload(0.0)[:8], TABLE_I_A_0KG, atol=1e-12)
    assert np.allclose(p.at_payload(5.0)[:8], TABLE_I_A_5KG, atol=1e-12)
    b1, b2 = p.at_payload(5.0)[8:]
    assert abs(b1 - 213.67) < 0.01 and abs(b2 - 77.432) < 0.001  # Table I, 5 kg


@given(q=joint_positions, qd=joint_velocities, u=torques, m=payloads)
def test_closed_form_dynamics_match_generic_christoffel_solve(q, qd, u, m):
    arm = Tomei3(m)
    assert np.allclose(arm.acceleration(q, qd, u), RobotModel.acceleration(arm, q, qd, u),
                       rtol=1e-9, atol=1e-9)


@given(q=joint_positions, qd=joint_velocities, qdr=joint_velocities, qddr=joint_velocities,
       m=payloads)
def test_regressor_is_linear_in_the_ten_parameters(q, qd, qdr, qddr, m):
    arm = Tomei3(m)
    y = np.array(arm.regressor(q, qd, qdr, qddr))
    expected = (np.array(arm.inertia(q)) @ np.array(qddr)
                + np.array(arm.coriolis(q, qd)) @ np.array(qdr) + np.array(arm.gravity(q)))
    assert y.shape == (3, 10)
    assert np.allclose(y @ np.array(arm.theta), expected, atol=1e-8)


def test_energy_is_conserved_by_the_unforced_frictionless_arm():
    arm = Tomei3(5.0)
    q, qd = (0.3, 0.2, -1.0), (1.0, -0.5, 0.8)
    energy0 = arm.kinetic_energy(q, qd) + arm.potential(q)
    worst = 0.0
    for _ in range(10_000):  # 10 s of RK4 at 1 ms
        q, qd = hold_and_integrate(arm, q, qd, (0.0, 0.0, 0.0), 1e-3)
        worst = max(worst, abs(arm.kinetic_energy(q, qd) + arm.potential(q) - energy0))
    assert worst / abs(energy0) < 1e-8


def test_forward_kinematics_of_the_set_point():
    x, y, z = end_effector_position((0.0, math.pi / 4, -math.pi / 2))
    assert math.isclose(x, math.sqrt(0.5), rel_tol=1e-12) and abs(y) < 1e-15 and abs(z) < 1e-15
    x, y, z = end_effector_position((math.pi / 2, math.pi / 2, 0.0))
    assert abs(x) < 1e-12 and abs(y) < 1e-12 and math.isclose(z, 1.0)
