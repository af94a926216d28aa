"""Conversions between quaternion, attitude matrix and ZXZ angles, against conventions.md."""

import numpy as np
import pytest

import attjax as aj
from conftest import random_unit_quaternions

ROUNDING = 1e-14  # a handful of float64 roundings on entries of size <= 1


def R1(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, s], [0, -s, c]])


def R3(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])


def cross_matrix(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def test_quaternion_matrix_is_the_conventions_formula(rng):
    for q in random_unit_quaternions(rng, 20):
        v, q4 = q[:3], q[3]
        expected = (q4**2 - v @ v) * np.eye(3) + 2 * np.outer(v, v) - 2 * q4 * cross_matrix(v)
        np.testing.assert_allclose(aj.quaternion_to_matrix(q), expected, atol=ROUNDING)


def test_zxz_matrix_is_R3_R1_R3(rng):
    for phi, theta, psi in rng.uniform(-np.pi, np.pi, (20, 3)):
        expected = R3(psi) @ R1(theta) @ R3(phi)
        np.testing.assert_allclose(aj.zxz_to_matrix(np.array([phi, theta, psi])), expected, atol=ROUNDING)


def test_rotation_about_z_is_R3():
    q = np.array([0.0, 0.0, np.sin(0.35), np.cos(0.35)])
    np.testing.assert_allclose(aj.quaternion_to_matrix(q), R3(0.7), atol=ROUNDING)


def test_matrix_maps_inertial_to_body():
    # A body rotated by +90 deg about Z sees the inertial X axis along its -y axis.
    q = np.array([0.0, 0.0, np.sin(np.pi / 4), np.cos(np.pi / 4)])
    np.testing.assert_allclose(
        aj.quaternion_to_matrix(q) @ np.array([1.0, 0, 0]), [0, -1.0, 0], atol=ROUNDING
    )


def test_quaternion_matrix_round_trip(rng):
    q = random_unit_quaternions(rng, 1000)
    A = aj.quaternion_to_matrix(q)
    np.testing.assert_allclose(A @ np.swapaxes(A, -1, -2), np.broadcast_to(np.eye(3), A.shape), atol=ROUNDING)
    q_back = np.asarray(aj.matrix_to_quaternion(A))
    sign = np.sign(np.sum(q_back * q, axis=-1, keepdims=True))
    np.testing.assert_allclose(q_back, sign * q, atol=ROUNDING)
    assert (q_back[:, 3] >= 0).all()


def test_zxz_round_trip(rng):
    A = aj.quaternion_to_matrix(random_unit_quaternions(rng, 1000))
    angles = np.asarray(aj.matrix_to_zxz(A))
    assert (angles[:, 1] >= 0).all() and (angles[:, 1] <= np.pi).all()
    np.testing.assert_allclose(aj.zxz_to_matrix(angles), A, atol=ROUNDING)
    np.testing.assert_allclose(aj.matrix_to_zxz(aj.zxz_to_matrix(angles)), angles, atol=1e-12)


@pytest.mark.parametrize("theta", [0.0, 1e-15, 1e-10, 1e-6, np.pi - 1e-10, np.pi])
def test_zxz_round_trip_at_the_singularity(theta):
    angles = np.array([0.7, theta, -1.1])
    A = aj.zxz_to_matrix(angles)
    back = np.asarray(aj.matrix_to_zxz(A))
    assert np.isfinite(back).all()
    np.testing.assert_allclose(aj.zxz_to_matrix(back), A, atol=ROUNDING)


def test_zxz_quaternion_round_trip(rng):
    q = random_unit_quaternions(rng, 500)
    angles = aj.quaternion_to_zxz(q)
    np.testing.assert_allclose(
        aj.quaternion_to_matrix(aj.zxz_to_quaternion(angles)), aj.quaternion_to_matrix(q), atol=ROUNDING
    )


def test_quaternion_product_composes_matrices(rng):
    a, b = random_unit_quaternions(rng, 100), random_unit_quaternions(rng, 100)
    np.testing.assert_allclose(
        aj.quaternion_to_matrix(aj.quaternion_multiply(a, b)),
        aj.quaternion_to_matrix(a) @ aj.quaternion_to_matrix(b),
        atol=ROUNDING,
    )


def test_state_conversions_round_trip(rng):
    q = random_unit_quaternions(rng, 50)
    omega = rng.normal(size=(50, 3))
    state = aj.QuaternionState(omega, q)
    euler = aj.to_euler(state)
    assert isinstance(euler, aj.EulerState)
    back = aj.to_quaternion(euler)
    np.testing.assert_array_equal(back.omega, omega)
    np.testing.assert_allclose(aj.attitude_matrix(back), aj.attitude_matrix(state), atol=ROUNDING)
    np.testing.assert_allclose(aj.attitude_matrix(euler), aj.attitude_matrix(state), atol=ROUNDING)
