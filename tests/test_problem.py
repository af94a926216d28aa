"""The public least-squares problem of a fit: a solver of one's own reaches fit's answer, its
Jacobian is the residuals' derivative, and a batch is a loop of single problems."""

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import least_squares

import attjax as aj

T = np.arange(0.0, 400.0, 2.0)
S0 = aj.QuaternionState(jnp.array([[0.0246, 0.01, 0.003], [0.01, 0.03, 0.004]]), jnp.array([0.0, 0, 0, 1]))
J = jnp.array([[0.030, 0.002, -0.001], [0.002, 0.025, 0.0015], [-0.001, 0.0015, 0.012]])


def scipy_fit(problem, b=0):
    one = problem.take([b])
    return least_squares(
        lambda x: np.asarray(one.residuals(x[None]))[0],
        one.start[0],
        jac=lambda x: np.asarray(one.jacobian(x[None]))[0],
        method="lm",
        xtol=1e-15,
        ftol=1e-15,
        gtol=1e-15,
    ).x


def test_scipy_on_the_principal_problem_reaches_the_exact_ratios():
    omega = aj.exact(S0, aj.Inertia(1.0, 0.95, 0.26), T).omega  # noise-free: the optimum is the truth
    problem = aj.least_squares_problem(aj.History(T, omega=omega, sigma=1e-5))
    assert problem.parameters == ("u_1", "u_2", "omega0_x", "omega0_y", "omega0_z")
    for b in range(2):
        ratios = np.asarray(problem.estimates(scipy_fit(problem, b)[None])["ratios"])[0]
        # RK4's own error at the problem's step: below 1% of the noise it is set for
        np.testing.assert_allclose(ratios, [0.95, 0.26], rtol=1e-7)


def test_scipy_on_the_tensor_problem_agrees_with_fit():
    state = aj.QuaternionState(jnp.array([0.004, -0.006, 0.008]), jnp.array([0.0, 0, 0, 1]))
    wheel = np.stack([0 * T, 0 * T, 1e-4 * np.tanh(T / 100 - 2)], -1)
    truth = aj.propagate(state, aj.InertiaTensor(J), dt=1.0, saveat=aj.SaveAt(times=T),
                         rotor_momentum=aj.CubicSpline(T, wheel)).ys  # fmt: skip
    history = aj.History(T, omega=np.asarray(truth.omega) + 1e-4, rotor_momentum=(T, wheel), sigma=1e-6)
    problem = aj.least_squares_problem(history, aj.TensorModel())
    assert problem.parameters[:3] == ("log_trace", "log_L11", "log_L22")  # a wheel: the scale is fitted
    assert problem.parameters[-3:] == ("bias_x", "bias_y", "bias_z")
    found = problem.estimates(scipy_fit(problem)[None])
    fitted = aj.fit(history, aj.TensorModel())
    # both at the same optimum, each to its solver's tolerance on noise-free data
    np.testing.assert_allclose(np.asarray(found["tensor"])[0], fitted.tensor, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(np.asarray(found["tensor"])[0], J, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(np.asarray(found["gyro_bias"])[0], 1e-4, rtol=1e-5)


def test_the_jacobian_is_the_residuals_derivative():
    rng = np.random.default_rng(3)
    omega = np.asarray(aj.exact(S0, aj.Inertia(1.0, 0.95, 0.26), T).omega) + 1e-5 * rng.normal(
        size=(2, len(T), 3)
    )
    problem = aj.least_squares_problem(aj.History(T, omega=omega), aj.TensorModel())
    theta = problem.start
    analytic = np.asarray(problem.jacobian(theta))
    for p in range(theta.shape[1]):
        h = 1e-6 * problem.scale[:, p : p + 1]
        step = np.zeros_like(theta)
        step[:, p : p + 1] = h
        central = (
            np.asarray(problem.residuals(theta + step)) - np.asarray(problem.residuals(theta - step))
        ) / (2 * h)
        # central differences' error h^2 f''' / 6, relative to the column's size
        scale = np.abs(analytic[:, :, p]).max()
        assert np.abs(central - analytic[:, :, p]).max() < 1e-6 * scale, p


def test_a_batch_is_a_loop_of_single_problems():
    omega = aj.exact(S0, aj.Inertia(1.0, 0.95, 0.26), T).omega
    batch = aj.least_squares_problem(aj.History(T, omega=omega, sigma=1e-5))
    for b in range(2):
        single = aj.least_squares_problem(aj.History(T, omega=omega[b], sigma=1e-5))
        np.testing.assert_array_equal(single.start, batch.start[b : b + 1])
        taken = batch.take([b]).residuals(single.start)
        np.testing.assert_allclose(single.residuals(single.start), taken, rtol=1e-14, atol=1e-12)
        np.testing.assert_allclose(batch.residuals(batch.start)[b], taken[0], rtol=1e-14, atol=1e-12)


def test_attitudes_enter_the_principal_problem_with_their_noise():
    clean = aj.exact(S0, aj.Inertia(1.0, 0.95, 0.26), T)
    history = aj.History(T, omega=clean.omega, q=clean.q, sigma=1e-5, sigma_attitude=1e-4)
    problem = aj.least_squares_problem(history, aj.PrincipalModel())
    assert problem.parameters[-3:] == ("delta_x", "delta_y", "delta_z")
    assert problem.residuals(problem.start).shape == (2, 6 * len(T))
    found = problem.estimates(scipy_fit(problem)[None])
    assert float(jnp.abs(aj.attitude_error(found["q0"][0], clean.q[0, 0])).max()) < 1e-7


@pytest.mark.bad_input
def test_bad_problems_are_refused():
    clean = aj.exact(S0, aj.Inertia(1.0, 0.95, 0.26), T)
    with pytest.raises(TypeError, match="takes a History"):
        aj.least_squares_problem(T)
    with pytest.raises(ValueError, match="sigma_attitude"):
        aj.least_squares_problem(aj.History(T, omega=clean.omega, q=clean.q), aj.PrincipalModel())
    with pytest.raises(ValueError, match="needs measured rates"):
        aj.least_squares_problem(aj.History(T, q=clean.q), aj.PrincipalModel())
    with pytest.raises(TypeError, match="PrincipalModel or a TensorModel"):
        aj.least_squares_problem(aj.History(T, omega=clean.omega), aj.LevenbergMarquardt())
