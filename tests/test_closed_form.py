"""Axisymmetric closed forms against RK4 at a fine step (seed eqs. 4-5, 9-10, quaternion)."""

import numpy as np
import pytest

import attjax as aj
from conftest import SEED_IX, SEED_IZ, as_state, random_unit_quaternions

# RK4's error at dt = 0.1 over 2000 s on these bodies: 6.5e-9 measured at dt = 1, shrinking
# as dt^4, so ~7e-13; the closed forms are exact, so 1e-11 (relative) tests them with margin.
FINE = dict(dt=0.1, n_steps=20_000, saveat=aj.SaveAt(every=500))
RELATIVE = 1e-11


@pytest.mark.parametrize("p0, q0", [(0.0246, 0.01), (-0.0246, 0.01), (-0.0246, -0.01), (0.0246, -0.01)])
def test_omega_matches_rk4_in_every_quadrant(seed_axisymmetric, p0, q0):
    omega0 = np.array([p0, q0, 0.004])
    solution = aj.propagate(as_state(omega0, (0, 0, 0, 1.0)), seed_axisymmetric, **FINE)
    t, traj = solution.ts, solution.ys
    closed = aj.axisymmetric_omega(omega0, seed_axisymmetric, t)
    np.testing.assert_allclose(closed, traj.omega, rtol=0, atol=RELATIVE * np.abs(omega0).max())


def test_quaternion_matches_rk4_from_random_attitudes(seed_axisymmetric, rng):
    omega0 = np.array([0.0246, 0.01, 0.004])
    q0 = random_unit_quaternions(rng, 3)
    solution = aj.propagate(as_state(omega0, q0), seed_axisymmetric, **FINE)
    t, traj = solution.ts, solution.ys
    closed = aj.axisymmetric_quaternion(as_state(omega0, q0), seed_axisymmetric, t)
    assert closed.q.shape == traj.q.shape == (3, 41, 4)
    np.testing.assert_allclose(closed.q, traj.q, rtol=0, atol=RELATIVE)  # sign included
    np.testing.assert_allclose(closed.omega, traj.omega, rtol=0, atol=RELATIVE * 0.0246)


def test_zxz_angles_match_rk4_in_the_momentum_frame(seed_axisymmetric):
    Ix, Iz = SEED_IX, SEED_IZ
    omega0 = np.array([0.0246, 0.01, 0.004])
    G_body = np.array([Ix * omega0[0], Ix * omega0[1], Iz * omega0[2]])
    G = np.linalg.norm(G_body)
    angles0 = np.array([0.3, np.arccos(G_body[2] / G), np.arctan2(G_body[0], G_body[1])])
    state0 = aj.EulerState(omega0, angles0)
    solution = aj.propagate(state0, seed_axisymmetric, **FINE)
    t, traj = solution.ts, solution.ys
    closed = aj.axisymmetric_euler(state0, seed_axisymmetric, t)
    scale = np.abs(traj.angles).max()  # phi grows linearly to ~55 rad
    np.testing.assert_allclose(closed.angles, traj.angles, rtol=0, atol=RELATIVE * scale)
    np.testing.assert_allclose(closed.omega, traj.omega, rtol=0, atol=RELATIVE * 0.0246)
    # eqs. 9-10: phi' = G/Ix, psi' = k, theta constant
    np.testing.assert_allclose(np.diff(closed.angles[:, 0]) / np.diff(t), G / Ix, rtol=1e-12)
    np.testing.assert_allclose(
        np.diff(closed.angles[:, 2]) / np.diff(t), (Ix - Iz) * omega0[2] / Ix, rtol=1e-9
    )
    np.testing.assert_allclose(closed.angles[:, 1], angles0[1], rtol=0, atol=0)


def test_closed_forms_start_at_the_initial_state(seed_axisymmetric, rng):
    q0 = random_unit_quaternions(rng, 1)[0]
    omega0 = np.array([-0.02, 0.013, 0.007])
    closed = aj.axisymmetric_quaternion(as_state(omega0, q0), seed_axisymmetric, 0.0)
    np.testing.assert_allclose(closed.q, q0, atol=1e-16)
    np.testing.assert_allclose(closed.omega, omega0, atol=1e-18)


def test_batched_over_inertia_and_any_time_shape():
    inertia = aj.Inertia(np.array([1.0, 2.0]), np.array([1.0, 2.0]), np.array([0.5, 1.5]))
    omega0 = np.array([0.01, 0.02, 0.03])
    t = np.linspace(0, 100, 6).reshape(2, 3)
    out = aj.axisymmetric_quaternion(as_state(omega0, (0, 0, 0, 1.0)), inertia, t)
    assert out.q.shape == (2, 2, 3, 4) and out.omega.shape == (2, 2, 3, 3)
    single = aj.axisymmetric_quaternion(as_state(omega0, (0, 0, 0, 1.0)), aj.Inertia(2.0, 2.0, 1.5), t)
    np.testing.assert_allclose(out.q[1], single.q, atol=1e-16)


def test_spherical_and_zero_rate_bodies_stay_finite():
    out = aj.axisymmetric_quaternion(
        as_state((0.0, 0.0, 0.0), (0, 0, 0, 1.0)), aj.Inertia(1.0, 1.0, 1.0), [1.0, 2.0]
    )
    np.testing.assert_array_equal(out.q, [[0, 0, 0, 1.0]] * 2)


def test_asymmetric_inertia_is_refused(seed_asymmetric):
    with pytest.raises(ValueError, match="Ix == Iy"):
        aj.axisymmetric_omega([0.01, 0.0, 0.0], seed_asymmetric, [0.0])


def test_zxz_closed_form_refuses_a_frame_not_along_the_momentum(seed_axisymmetric):
    with pytest.raises(ValueError, match="along the angular momentum"):
        aj.axisymmetric_euler(aj.EulerState([0.0246, 0.01, 0.0], [0.0, 1.0, 0.0]), seed_axisymmetric, [0.0])
