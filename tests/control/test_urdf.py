"""The URDF model through Pinocchio: Tomei's arm as a URDF is eq. (36), and the dynamics,
Coriolis matrix and regressors of any URDF arm obey the identities the laws rely on."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rtloop.control.config import load_config
from rtloop.control.robot import solve
from rtloop.control.tomei3 import Tomei3
from rtloop.control.urdf import UrdfArm

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def tomei_urdf():
    return load_config(EXAMPLES / "tomei3_urdf.toml").robot


@pytest.fixture(scope="module")
def panda():
    return load_config(EXAMPLES / "panda.toml").robot


def _states(n: int, count: int = 5, seed: int = 3):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (tuple(rng.uniform(-2.5, 2.5, n)), tuple(rng.uniform(-2, 2, n)),
               tuple(rng.uniform(-2, 2, n)), tuple(rng.uniform(-3, 3, n)))


def test_tomei3_urdf_at_0_kg_is_table_i_exactly(tomei_urdf):
    # to Table I's printed digits (m2 = 33.999967 kg rounds b1 to 189.1708: 6e-8 kg m^2 in a5)
    urdf, closed = tomei_urdf.plant(0.0), Tomei3(0.0)
    for q, qd, _, acc in _states(3):
        np.testing.assert_allclose(urdf.inertia(q), closed.inertia(q), rtol=0, atol=1e-6)
        np.testing.assert_allclose(urdf.coriolis(q, qd), closed.coriolis(q, qd), atol=1e-6)
        np.testing.assert_allclose(urdf.inertia_derivative(q), closed.inertia_derivative(q),
                                   atol=1e-6)
        # b1 = 189.1708 to the printed digits: 5e-7 relative
        np.testing.assert_allclose(urdf.gravity(q), closed.gravity(q), rtol=0, atol=2e-4)
        tau = tuple(3000.0 * a for a in acc)
        np.testing.assert_allclose(urdf.acceleration(q, qd, tau),
                                   closed.acceleration(q, qd, tau), rtol=1e-5, atol=1e-5)


def test_tomei3_urdf_at_5_kg_departs_from_table_i_only_where_table_i_is_no_point_mass(
        tomei_urdf):
    urdf, closed = tomei_urdf.plant(5.0), Tomei3(5.0)
    for q, _, _, _ in _states(3):
        diff = np.abs(np.array(urdf.inertia(q)) - np.array(closed.inertia(q)))
        # Table I's a6 and a8 slopes (0.2494, 0.2496) against l3^2 = 0.25: 3e-3 and 2e-3 kg m^2
        assert diff.max() <= 3.0e-3 + 1e-9
        np.testing.assert_allclose(urdf.gravity_payload_regressor(q),
                                   closed.gravity_payload_regressor(q), atol=1e-9)
        np.testing.assert_allclose(urdf.gravity_known_part(q), closed.gravity_known_part(q),
                                   atol=2e-4)


@pytest.mark.parametrize("which", ["tomei_urdf", "panda"])
def test_regressor_reproduces_the_dynamics(which, request):
    robot = request.getfixturevalue(which)
    arm: UrdfArm = robot.plant(1.5)
    theta = np.array(arm.dynamic_parameters)
    for q, qd, qd_r, qdd_r in _states(arm.n):
        y = np.array(arm.regressor(q, qd, qd_r, qdd_r))
        want = (np.array(arm.inertia(q)) @ qdd_r + np.array(arm.coriolis(q, qd)) @ qd_r
                + np.array(arm.gravity(q)))
        np.testing.assert_allclose(y @ theta, want, atol=1e-9 * max(1.0, abs(want).max()))
        e = np.array(arm.gravity_regressor(q)) @ np.array(arm.gravity_parameters)
        np.testing.assert_allclose(e, arm.gravity(q), atol=1e-9)


def test_panda_dynamics_identities(panda):
    arm = panda.plant(2.0)
    light = panda.plant(0.0)
    for q, qd, _, tau in _states(arm.n):
        b = np.array(arm.inertia(q))
        assert np.allclose(b, b.T) and np.linalg.eigvalsh(b)[0] > 0.0
        # Property 1: dB/dt = C + C^T with dB/dt = sum_k dB/dq_k qd_k
        db = np.einsum("kij,k->ij", np.array(arm.inertia_derivative(q)), qd)
        c = np.array(arm.coriolis(q, qd))
        np.testing.assert_allclose(db, c + c.T, atol=1e-9)
        # forward dynamics (1) through ABA agrees with solving B qdd = u - C qd - e
        rhs = np.array(tau) - c @ qd - np.array(arm.gravity(q))
        np.testing.assert_allclose(arm.acceleration(q, qd, tau), solve(arm.inertia(q), rhs),
                                   rtol=1e-7, atol=1e-7)
        # the payload is a point mass: e is affine in m_p with slope e_B
        np.testing.assert_allclose(np.array(arm.gravity(q)) - light.gravity(q),
                                   2.0 * np.array(arm.gravity_payload_regressor(q)), atol=1e-9)
        np.testing.assert_allclose(arm.gravity_known_part(q), light.gravity(q), atol=1e-9)
        # e = dU/dq
        eps = 1e-6
        grad = [(arm.potential(tuple(x + eps * (i == k) for i, x in enumerate(q)))
                 - arm.potential(tuple(x - eps * (i == k) for i, x in enumerate(q)))) / (2 * eps)
                for k in range(arm.n)]
        np.testing.assert_allclose(grad, arm.gravity(q), atol=1e-5)


def test_friction_enters_the_forward_dynamics(tomei_urdf):
    from dataclasses import replace

    spec = replace(tomei_urdf.spec, friction_nm_s_per_rad=(5.0, 6.0, 7.0))
    arm, free = UrdfArm(spec, 0.0), UrdfArm(tomei_urdf.spec, 0.0)
    q, qd, u = (0.1, 0.5, -0.7), (0.3, -0.2, 0.4), (10.0, 200.0, 50.0)
    with_f = np.array(arm.acceleration(q, qd, u))
    shifted = np.array(free.acceleration(q, qd, tuple(ui - f * v for ui, f, v in
                                                       zip(u, (5.0, 6.0, 7.0), qd))))
    np.testing.assert_allclose(with_f, shifted, atol=1e-12)
    assert not np.allclose(with_f, free.acceleration(q, qd, u))
