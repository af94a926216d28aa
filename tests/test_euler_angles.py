"""ZXZ Euler-angle representation: agreement with quaternions, kinematics, the singularity."""

import warnings

import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
from conftest import as_state, random_bodies, random_unit_quaternions


def cross_matrix(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def test_zxz_and_quaternion_runs_converge_to_each_other_at_order_4():
    rng = np.random.default_rng(1)  # three bodies whose sin(theta) stays above 0.35
    inertia = random_bodies(rng, 3)
    q0 = random_unit_quaternions(rng, 3)
    omega0 = rng.normal(scale=0.03, size=(3, 3))
    quat, euler = as_state(omega0, q0), aj.to_euler(as_state(omega0, q0))
    gaps = []
    for dt in (0.1, 0.05):
        n = round(1000 / dt)
        a = aj.propagate(quat, inertia, dt=dt, n_steps=n, saveat=aj.SaveAt(every=n // 10)).ys
        b = aj.propagate(euler, inertia, dt=dt, n_steps=n, saveat=aj.SaveAt(every=n // 10)).ys
        np.testing.assert_array_equal(a.omega, b.omega)  # same Euler equations, same steps
        gaps.append(np.abs(aj.attitude_matrix(a) - aj.attitude_matrix(b)).max())
    # Both are RK4 solutions of one motion: their gap is truncation error, ~dt^4
    # (1.3e-8 measured at dt = 0.1), so halving dt divides it by ~16.
    assert 12 < gaps[0] / gaps[1] < 20, gaps
    assert gaps[1] < 2e-9


def test_zxz_rates_invert_the_omega_relation(rng):
    """conventions.md: p = phi' s(theta) s(psi) + theta' c(psi), q = ..., r = phi' c(theta) + psi'."""
    for _ in range(10):
        omega = rng.normal(size=3)
        angles = np.array([rng.uniform(-3, 3), rng.uniform(0.2, 2.9), rng.uniform(-3, 3)])
        d = aj.euler_rhs(aj.EulerState(omega, angles), aj.Inertia(1.0, 0.8, 0.5)).angles
        _, th, ps = angles
        rebuilt = [
            d[0] * np.sin(th) * np.sin(ps) + d[1] * np.cos(ps),
            d[0] * np.sin(th) * np.cos(ps) - d[1] * np.sin(ps),
            d[0] * np.cos(th) + d[2],
        ]
        np.testing.assert_allclose(rebuilt, omega, atol=1e-14)


@pytest.mark.parametrize("kind", ["quaternion", "zxz"])
def test_kinematics_give_the_attitude_matrix_rate(rng, kind):
    """dA/dt = -[omega x] A for v_B = A v_I: both kinematic equations agree with the matrix convention."""
    inertia = aj.Inertia(1.0, 0.8, 0.5)
    omega = rng.normal(size=3)
    q = random_unit_quaternions(rng, 1)[0]
    if kind == "quaternion":
        state = aj.QuaternionState(omega, q)
        rate = aj.quaternion_rhs(state, inertia).q
        A = lambda h: np.asarray(aj.quaternion_to_matrix(q + h * rate))  # noqa: E731
    else:
        angles = np.asarray(aj.quaternion_to_zxz(q))
        rate = aj.euler_rhs(aj.EulerState(omega, angles), inertia).angles
        A = lambda h: np.asarray(aj.zxz_to_matrix(angles + h * rate))  # noqa: E731
    h = 1e-6
    dA = (A(h) - A(-h)) / (2 * h)
    np.testing.assert_allclose(dA, -cross_matrix(omega) @ A(0.0), atol=1e-8)


def _through_the_singularity():
    """An asymmetric body whose z-axis sweeps through the inertial Z-axis at t ~ 10 s."""
    return aj.EulerState(jnp.array([0.3, 0.0, 0.05]), jnp.array([0.0, 0.2, 0.0])), aj.Inertia(1.0, 0.8, 0.5)


def test_singular_passage_is_flagged_not_silent():
    state0, inertia = _through_the_singularity()
    with pytest.warns(aj.EulerSingularityWarning, match="1 of 1 bodies"):
        traj = aj.propagate(state0, inertia, dt=0.5, n_steps=100).ys
    bad = np.isnan(traj.angles).any(axis=-1)
    first = np.argmax(bad)
    assert bad.any() and bad[first:].all() and not bad[:first].any()
    quat = aj.propagate(aj.to_quaternion(state0), inertia, dt=0.5, n_steps=100).ys
    fine = aj.propagate(
        aj.to_quaternion(state0), inertia, dt=0.01, n_steps=5000, saveat=aj.SaveAt(every=50)
    ).ys
    A_fine = np.asarray(aj.attitude_matrix(fine))[:first]
    zxz_error = np.abs(aj.zxz_to_matrix(traj.angles[:first]) - A_fine).max()
    quat_error = np.abs(aj.attitude_matrix(quat)[:first] - A_fine).max()
    # Up to the flag a ZXZ step is at most SINGULAR_AMPLIFICATION^5 = 32 times worse than the
    # quaternion step (local errors ~ (dt |phi'|)^5 vs (dt |omega|)^5); measured: 15 times.
    assert zxz_error <= aj.SINGULAR_AMPLIFICATION**5 * quat_error, (zxz_error, quat_error)
    # The quaternion run passes the same instant without trouble: its norm drifts only by
    # RK4's truncation at h*|omega| = 0.15 (1.3e-9 per step measured, 100 steps).
    assert np.isfinite(quat.q).all() and np.abs(aj.quaternion_norm(quat) - 1).max() < 3e-7
    sin_theta = np.hypot(*np.asarray(aj.attitude_matrix(fine))[:, 2, :2].T)
    assert sin_theta.min() < 0.03  # it really passed close to it (0.021 at the saved samples)


def test_coarse_steps_away_from_the_singularity_are_not_flagged():
    """dt * |phi'| above MAX_STEP_ANGLE alone is the user's choice of step, not a singularity."""
    inertia = aj.Inertia(1.0, 1.3, 1.8)
    state0 = aj.to_euler(aj.AndoyerState(G=0.05, L=0.04, H=0.005, g=0.3, l=1.0, h=-0.5), inertia)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        traj = aj.propagate(state0, inertia, dt=1.0, n_steps=3000, saveat=aj.SaveAt(every=100)).ys
    assert np.isfinite(traj.angles).all()
    assert np.abs(np.sin(traj.angles[:, 1])).min() > 0.5


def test_only_the_singular_body_of_a_batch_is_flagged():
    state0, inertia = _through_the_singularity()
    regular = aj.EulerState(
        jnp.array([0.01, 0.0, 0.3]), jnp.array([0.0, 1.2, 0.0])
    )  # spin near z, far from Z
    batch = aj.EulerState(
        jnp.stack([state0.omega, regular.omega]), jnp.stack([state0.angles, regular.angles])
    )
    with pytest.warns(aj.EulerSingularityWarning, match="1 of 2 bodies"):
        traj = aj.propagate(batch, inertia, dt=0.5, n_steps=100).ys
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        alone = aj.propagate(regular, inertia, dt=0.5, n_steps=100).ys
    np.testing.assert_allclose(traj.angles[1], alone.angles, atol=1e-15)
    assert np.isnan(traj.angles[0, -1]).all()


def test_singular_initial_angles_raise():
    with pytest.raises(ValueError, match=r"ZXZ singularity: theta=0\.0"):
        aj.propagate(
            aj.EulerState([0.3, 0.0, 0.05], [0.0, 0.0, 0.0]), aj.Inertia(1.0, 0.8, 0.5), dt=0.5, n_steps=10
        )


def test_singular_angles_of_a_batch_of_rates_raise_naming_the_body():
    """One set of angles shared by a batch of rates (broadcast): the error names the first body."""
    omega = [[0.3, 0.0, 0.05], [0.2, 0.1, 0.0]]
    with pytest.raises(ValueError, match=r"ZXZ singularity: theta=0\.0 .* at index \(0,\)"):
        aj.propagate(aj.EulerState(omega, [0.0, 0.0, 0.0]), aj.Inertia(1.0, 0.8, 0.5), dt=0.5, n_steps=10)
