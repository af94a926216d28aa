"""Gyrostats: a rotor momentum h (constant or a function of time) in Euler's equations
J omega' = tau - omega x (J omega + h) - h'; invariants, batches, gradients, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
from conftest import as_state

INERTIA = aj.Inertia(0.9, 1.0, 0.5)
OMEGA0 = np.array([0.01, 0.02, -0.015])
Q0 = np.array([0.1, 0.2, -0.3, 0.9]) / np.linalg.norm([0.1, 0.2, -0.3, 0.9])
H = np.array([0.002, -0.001, 0.01])  # kg m^2 rad/s, comparable to J omega


def drifts(inertia, h, dt, T=4000.0):
    traj = aj.propagate(
        as_state(OMEGA0, Q0),
        inertia,
        dt=dt,
        n_steps=round(T / dt),
        saveat=aj.SaveAt(every=round(100 / dt)),
        rotor_momentum=h,
    ).ys
    M = aj.angular_momentum_inertial(traj, inertia, rotor_momentum=h)
    T_ = aj.kinetic_energy(traj, inertia)
    return np.abs(M - M[0]).max() / np.linalg.norm(M[0]), np.abs(T_ / T_[0] - 1).max()


@pytest.mark.parametrize(
    "inertia", [INERTIA, aj.InertiaTensor(np.diag([0.9, 1.0, 0.5]) + 0.05 * (1 - np.eye(3)))]
)
def test_constant_rotor_conserves_total_momentum_and_energy_at_rk4_order(inertia):
    coarse, fine = drifts(inertia, H, 2.0), drifts(inertia, H, 1.0)
    for a, b in zip(coarse, fine, strict=True):
        # RK4's error: halving the step divides the drift by at least 2^4 (measured 2^4.6 to
        # 2^5.3 here); the drift is RK4's C (w dt)^4 (w T), C = 6e-4 (fit_inertia's constant)
        assert a / b > 2**3.7, (a, b)
        assert b < 6e-4 * 0.026**4 * 0.026 * 4000
    # the rotor changes the motion: without it the body moves otherwise
    with_rotor = aj.propagate(
        as_state(OMEGA0, Q0), inertia, dt=1.0, n_steps=500, saveat=aj.SaveAt(every=500), rotor_momentum=H
    ).ys
    without = aj.propagate(as_state(OMEGA0, Q0), inertia, dt=1.0, n_steps=500, saveat=aj.SaveAt(every=500)).ys
    assert np.abs(with_rotor.omega - without.omega).max() > 1e-3


def test_time_varying_rotor_conserves_total_momentum_not_energy():
    # a wheel spun up about body z: h(t) = h_max tanh(t / 500) e_z; its h' comes from autodiff
    def h(t):
        return jnp.array([0.0, 0.0, 0.02]) * jnp.tanh(t / 500.0)

    def run(dt):
        solution = aj.propagate(
            as_state(OMEGA0, Q0),
            INERTIA,
            dt=dt,
            n_steps=round(4000 / dt),
            saveat=aj.SaveAt(every=round(100 / dt)),
            rotor_momentum=h,
        )
        t, traj = solution.ts, solution.ys
        M_B = np.asarray(aj.angular_momentum_body(traj, INERTIA)) + np.asarray(jax.vmap(h)(t))
        M = np.einsum("tji,tj->ti", aj.quaternion_to_matrix(traj.q), M_B)
        return np.abs(M - M[0]).max() / np.linalg.norm(M[0]), aj.kinetic_energy(traj, INERTIA)

    coarse, _ = run(1.0)
    fine, T = run(0.5)
    # the wheel's torque is internal: the total momentum changes only by RK4's error
    assert coarse / fine > 2**3.7, (coarse, fine)
    # but the motor does work on the body
    assert np.abs(T / T[0] - 1).max() > 1e-2


def test_batched_rotor_momenta_equal_single_runs(rng):
    h = rng.normal(scale=0.005, size=(3, 3))
    kw = dict(dt=1.0, n_steps=300, saveat=aj.SaveAt(every=100))
    batch = aj.propagate(as_state(OMEGA0, Q0), INERTIA, rotor_momentum=h, **kw).ys
    assert batch.omega.shape == (3, 4, 3)
    for i in range(3):
        one = aj.propagate(as_state(OMEGA0, Q0), INERTIA, rotor_momentum=h[i], **kw).ys
        np.testing.assert_allclose(batch.omega[i], one.omega, rtol=0, atol=1e-16)
        np.testing.assert_allclose(batch.q[i], one.q, rtol=0, atol=1e-14)
    # a two-axis batch: the rotor momentum is laid out with the state's batch
    grid = aj.propagate(as_state(OMEGA0, Q0), INERTIA, rotor_momentum=np.stack([h, -h]), **kw).ys
    assert grid.omega.shape == (2, 3, 4, 3)
    np.testing.assert_allclose(grid.omega[0], batch.omega, rtol=0, atol=1e-16)


def _final(h):
    traj = aj.propagate(
        as_state(OMEGA0, Q0), INERTIA, dt=1.0, n_steps=200, saveat=aj.SaveAt(every=200), rotor_momentum=h
    ).ys
    return jnp.concatenate([traj.omega[-1], traj.q[-1]])


def test_gradient_in_rotor_momentum_matches_central_differences():
    h = jnp.asarray(H)
    jac = jax.jacfwd(_final)(h)
    step = 1e-7
    fd = np.stack([(_final(h + step * e) - _final(h - step * e)) / (2 * step) for e in np.eye(3)], -1)
    # central differences: truncation ~ step^2 |f'''|, rounding ~ eps / step: 1e-9 relative
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-9)


def test_rotor_momentum_in_the_right_hand_side():
    s = as_state(OMEGA0, Q0)
    d = aj.quaternion_rhs(s, INERTIA, rotor_momentum=H)
    J = np.diag([0.9, 1.0, 0.5])
    expected = np.linalg.solve(J, -np.cross(OMEGA0, J @ OMEGA0 + H))
    np.testing.assert_allclose(d.omega, expected, rtol=1e-14)


@pytest.mark.parametrize(
    "h, message",
    [
        ([0.0, 1.0], r"rotor_momentum must have shape \(..., 3\), got shape \(2,\)"),
        ([0.0, np.nan, 1.0], r"rotor_momentum must be finite, got nan at index \(1,\)"),
        (
            np.zeros((4, 3)),
            r"batch shapes do not broadcast \(state0: \(2,\), inertia: \(\), rotor_momentum: \(4,\)\)",
        ),
    ],
)
def test_bad_rotor_momentum(h, message):
    state = as_state(np.tile(OMEGA0, (2, 1)), Q0)
    with pytest.raises(ValueError, match=message):
        aj.propagate(state, INERTIA, dt=1.0, n_steps=10, rotor_momentum=h)


def test_rotor_function_with_a_wrong_shape_is_named():
    with pytest.raises(
        ValueError, match=r"rotor_momentum\(t\) must return shape \(..., 3\), got shape \(2,\)"
    ):
        aj.propagate(
            as_state(OMEGA0, Q0), INERTIA, dt=1.0, n_steps=10, rotor_momentum=lambda t: jnp.ones(2) * t
        )


def test_andoyer_refuses_a_rotor_momentum():
    a = aj.to_andoyer(as_state(OMEGA0, Q0), INERTIA)
    with pytest.raises(ValueError, match="AndoyerState does not take a rotor_momentum"):
        aj.propagate(a, INERTIA, dt=1.0, n_steps=10, rotor_momentum=H)
