"""Tensor identification from telemetry: uneven samples with gaps, gyro bias, wheel momentum,
known torques and an unknown disturbance torque."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
from attjax.base._spline import CubicSpline
from attjax.identification import _telemetry as telemetry
from conftest import as_state, dop853_reference, random_unit_quaternions, z_band

EPS = float(np.finfo(float).eps)


def turned(moments, axis, angle):
    """``R^T diag(moments) R`` for the rotation ``R`` by ``angle`` about ``axis``."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    return R.T @ np.diag(moments) @ R


J_TRUE = turned([0.010, 0.020, 0.026], [0.3, -0.5, 0.8], 0.5)  # kg m^2: products of inertia ~3e-3
OMEGA0 = np.array([0.02, 0.03, 0.01])
BIAS = np.array([1e-4, -2e-4, 5e-5])  # rad/s


def uneven_times(seed, n, gap=(300.0, 330.0)):
    """Spacings of 1, 1.3, 1.7 and 3 s, and a gap."""
    t = np.cumsum(np.r_[0.0, np.random.default_rng(seed).choice([1.0, 1.3, 1.7, 3.0], n)])
    return t[(t < gap[0]) | (t > gap[1])]


def wheel(t):
    """A wheel-momentum profile (N m s), about a tenth of the body's own momentum."""
    return 1e-4 * jnp.stack([jnp.sin(0.01 * t), 0.5 * jnp.cos(0.013 * t), 0.3 + 0 * t], -1)


def test_local_polynomial_noise_estimate_is_calibrated_on_uneven_samples():
    """White noise of sigma 1e-5 on cubics (which the local fits represent exactly): their
    residuals, corrected for their leverage, give sigma back (to the 3% that 3,000 values
    allow); and on a sine sampled at uneven times the slope is the derivative's."""
    t = uneven_times(0, 1000, gap=(0, 0))
    x = t / t[-1]
    y = np.stack([x**3 - x, 2 * x**2, 0 * x], -1)
    noisy = y + 1e-5 * np.random.default_rng(1).normal(size=y.shape)
    smooth, _, leverage = telemetry.local_polynomial(t, noisy, 25)
    noise = np.sqrt(np.mean((noisy - smooth) ** 2) / (1 - np.mean(leverage)))
    assert abs(noise / 1e-5 - 1) < 0.03
    _, slope, _ = telemetry.local_polynomial(t, np.sin(0.01 * t)[:, None], 25)
    # the cubic's truncation error over windows of 25 samples (25-75 s): measured 1.4e-6 inside
    # and 7.2e-6 at the ends, where the windows are one-sided, of a slope of 0.01
    error = np.abs(slope[:, 0] - 0.01 * np.cos(0.01 * t))
    assert error[12:-12].max() < 2e-6 and error.max() < 1e-5


def test_spline_is_exact_for_cubics_and_keeps_its_slope_at_the_first_knot():
    t = np.cumsum(np.r_[0.0, np.random.default_rng(2).uniform(0.5, 3.0, 30)])
    y = np.stack([t**3 - 2 * t, 0.5 * t**2, np.ones_like(t)], -1)
    spline = CubicSpline(t, y)
    s = jnp.concatenate([jnp.asarray(t[:1]), jnp.linspace(t[0], t[-1], 301)])
    value, slope = jax.vmap(lambda x: jax.jvp(spline, (x,), (1.0,)))(s)
    s = np.asarray(s)
    exact = np.stack([s**3 - 2 * s, 0.5 * s**2, np.ones_like(s)], -1)
    np.testing.assert_allclose(value, exact, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(slope, np.stack([3 * s**2 - 2, s, 0 * s], -1), rtol=1e-10, atol=1e-12)
    outside = spline(jnp.asarray(t[-1] + 5.0))  # held at the end
    np.testing.assert_allclose(outside, y[-1], rtol=1e-12)


@pytest.mark.parametrize("n_parameters", [5, 6])
def test_every_parameter_vector_is_a_physical_body(n_parameters):
    theta = np.random.default_rng(3).normal(size=(200, n_parameters))  # up to 30:1 moments
    J = np.asarray(telemetry.theta_to_tensor(jnp.asarray(theta)))
    aj.InertiaTensor(J)  # validates: symmetric, positive definite, triangle inequality
    if n_parameters == 5:
        np.testing.assert_allclose(np.trace(J, axis1=1, axis2=2), 1.0, rtol=1e-14)
    back = np.stack([telemetry.tensor_to_theta(j, n_parameters == 6) for j in J])
    np.testing.assert_allclose(back, theta, rtol=1e-9, atol=1e-9)


def test_the_uncertaintys_coordinates_are_data_that_select_the_tensor_in_one_program():
    """Whether the parameters are the fit's or the uncertainty's (``components_to_tensor``'s) is
    a boolean of the data, selected at run time: each gives its own tensor and derivatives, and
    both run one compiled program (so a fit's information runs its normal equations' program)."""
    model = telemetry.TensorProblem(n_t=2, n_tensor=6, bias=True, every=1)
    theta = jnp.asarray(np.random.default_rng(4).normal(size=(3, 12)))

    def tensor(theta, components):
        return jax.jvp(lambda x: model.parts(x, components)[0], (theta,), (jnp.ones_like(theta),))

    selected = jax.jit(tensor)
    for components, parametrisation in (
        (False, telemetry.theta_to_tensor),
        (True, telemetry.components_to_tensor),
    ):
        value, derivative = selected(theta, np.array(components))
        expected = jax.jvp(parametrisation, (theta[:, :6],), (jnp.ones((3, 6)),))
        np.testing.assert_allclose(value, expected[0], rtol=1e-15, atol=0)
        np.testing.assert_allclose(derivative, expected[1], rtol=1e-15, atol=1e-300)
    assert selected._cache_size() == 1


GRAVITY = aj.GravityGradient(aj.CircularOrbit(7.0e6, inclination=np.radians(51.6), raan=0.3, arg_lat0=0.2))


@pytest.mark.parametrize(
    "inputs",
    ["none", "wheel", "torque and disturbance", "disturbance", "gravity gradient", "gravity and torque"],
)
def test_linear_estimate_is_exact_on_exact_derivatives(inputs):
    """Euler's equations are linear in the tensor's components (and in a constant disturbance
    torque, and gravity gradient's torque is linear in the tensor): with the exact rates and
    rate derivatives the least squares recover them, shape only (unit trace) with neither a
    wheel nor a torque independent of the tensor."""
    rng = np.random.default_rng(4)
    omega = rng.normal(scale=0.03, size=(40, 3))
    q = random_unit_quaternions(rng, 40)
    h = np.asarray(wheel(jnp.arange(40.0))) if inputs == "wheel" else None
    tau = rng.normal(scale=1e-5, size=(40, 3)) if "torque" in inputs else None
    d = np.array([2e-6, -1e-6, 3e-6]) if "disturbance" in inputs else None
    gravity = "gravity" in inputs
    known = [x for x in (d, tau) if x is not None]
    total = [GRAVITY] * gravity + ([aj.ConstantTorque(body=sum(known))] if known else [])
    args = aj.Dynamics(aj.InertiaTensor(J_TRUE), torque=total or None, rotor_momentum=h)
    rates = aj.vector_field(aj.QuaternionState)(0.0, as_state(omega, q), args)
    slope = None
    if gravity:  # zero at J = 0, so the tensor's scale stays unseen with gravity alone
        value, slope = telemetry.torque_model_terms(aj.dynamics._torques.as_torque(GRAVITY), jnp.zeros(40),
                                                    jnp.asarray(omega), jnp.asarray(q))  # fmt: skip
        assert np.all(np.asarray(value) == 0)
    j, d_fit, _ = telemetry.linear_tensor_estimate(
        omega, np.asarray(rates.omega), h, tau=tau, disturbance=d is not None,
        tau_matrix=None if slope is None else np.asarray(slope),
    )  # fmt: skip
    truth = np.asarray(telemetry.tensor_components(J_TRUE))
    scale = 1 if inputs in ("wheel", "torque and disturbance", "gravity and torque") else np.trace(J_TRUE)
    np.testing.assert_allclose(j, truth / scale, rtol=1e-10, atol=1e-14)
    assert (d_fit is None) == (d is None)
    if d is not None:
        np.testing.assert_allclose(d_fit, d / scale, rtol=1e-9, atol=1e-16)


def test_noise_free_tensor_shape_from_uneven_samples_with_gaps_and_bias_needs_no_guess():
    """Torque-free and rotor-free only the shape is observable: five parameters, unit trace."""
    t = uneven_times(5, 400)
    clean = aj.exact(as_state(OMEGA0, [0, 0, 0, 1.0]), aj.InertiaTensor(J_TRUE), t)
    fit = aj.fit(aj.History(t, omega=np.asarray(clean.omega) + BIAS), aj.TensorModel())
    assert fit.converged and not fit.degenerate and not fit.scale_observable
    np.testing.assert_allclose(np.trace(fit.tensor), 1.0, rtol=1e-14)
    # noise-free data from the exact solution: the fit stops at rounding, measured 8.0e-14 in the
    # shape, 1.7e-13 in the bias (of |omega|), 4.9e-13 in omega0, 2.4e-13 in the moments and
    # 4.1e-14 rad in the axes; each bound about 10x its measure
    shape = J_TRUE / np.trace(J_TRUE)
    assert np.abs(fit.tensor - shape).max() < 1e-12 * np.abs(shape).max()
    np.testing.assert_allclose(fit.gyro_bias, BIAS, rtol=0, atol=2e-12 * np.abs(clean.omega).max())
    np.testing.assert_allclose(fit.omega0, OMEGA0, rtol=5e-12, atol=0)
    moments, frame = aj.principal_axes(aj.InertiaTensor(shape))
    np.testing.assert_allclose(fit.principal_moments, moments.moments, rtol=3e-12, atol=0)
    assert np.abs(np.asarray(aj.attitude_error(jnp.asarray(fit.principal_axes), frame))).max() < 5e-13


def test_sample_and_body_counts_within_a_bucket_share_the_fits_programs_and_padding_changes_nothing(
    monkeypatch,
):
    """A history of 378 samples is padded to 384 (zero weights, after empty blocks), and 9
    bodies to 10 (the last again): with a fit of 384 samples and 10 bodies first, neither
    compiles a new program of the fit's model. Unpadded, the same fits agree to rounding: the
    padding's zeros change the sums' blocking, measured 2 ulp in the estimates (of their own size;
    the bias of the rates') and 1e-12 in the standard errors (through the information's inverse)."""
    from attjax.identification import _least_squares as least_squares

    t = uneven_times(5, 400)  # 384 samples outside the gap
    clean = aj.exact(as_state(np.tile(OMEGA0, (10, 1)), [0, 0, 0, 1.0]), aj.InertiaTensor(J_TRUE), t)
    noisy = np.asarray(clean.omega) + BIAS + 1e-5 * np.random.default_rng(9).normal(size=clean.omega.shape)
    programs = (
        least_squares.residuals,
        least_squares._normal_equations,
        least_squares._mask,
        telemetry._linearised,
    )

    def compiled():
        return [p._fast._cache_size() for p in programs]

    aj.fit(aj.History(t, omega=noisy), aj.TensorModel())
    before = compiled()
    fits = {"padded": aj.fit(aj.History(t[:378], omega=noisy[:9, :378]), aj.TensorModel())}
    assert compiled() == before and len(t) == 384
    monkeypatch.setattr(telemetry, "bucket", lambda n: n)
    monkeypatch.setattr(aj.identification._identify, "bucket", lambda n: n)
    fits["unpadded"] = aj.fit(aj.History(t[:378], omega=noisy[:9, :378]), aj.TensorModel())
    padded, unpadded = fits.values()
    np.testing.assert_array_equal(padded.iterations, unpadded.iterations)
    rates = np.abs(noisy).max()  # the bias is an offset of the rates: rounding of their size
    for name, size in (("tensor", 0.5), ("omega0", rates), ("gyro_bias", rates), ("principal_moments", 0.5)):
        a, b = getattr(padded, name), getattr(unpadded, name)
        assert a.shape == b.shape and a.shape[0] == 9, name
        np.testing.assert_allclose(a, b, rtol=0, atol=16 * EPS * size, err_msg=name)
    for name in ("sigma", "ratio_errors", "principal_axis_errors", "gyro_bias_errors"):
        np.testing.assert_allclose(
            getattr(padded, name), getattr(unpadded, name), rtol=1e-11, atol=0, err_msg=name
        )


Q0 = np.array([0.3, -0.2, 0.1, 0.9]) / np.linalg.norm([0.3, -0.2, 0.1, 0.9])


def test_noise_free_tensor_shape_from_attitudes_alone_needs_no_guess():
    """Star-tracker quaternions only (no gyro), at uneven times with a gap and with either sign
    (``q`` and ``-q`` are one attitude): the shape, ``omega0`` and ``q0`` to 1e-8."""
    t = uneven_times(5, 400)
    clean = aj.exact(as_state(OMEGA0, Q0), aj.InertiaTensor(J_TRUE), t)
    q = np.array(clean.q)
    q[1::3] *= -1
    fit = aj.fit(aj.History(t, q=q), aj.TensorModel())
    assert fit.converged and not fit.degenerate and not fit.scale_observable, fit.message
    # noise-free, exact data: measured 1.5e-13 in the shape, 6.5e-13 in omega0, 2.7e-13 rad in
    # q0; each bound about 10x its measure
    shape = J_TRUE / np.trace(J_TRUE)
    assert np.abs(fit.tensor - shape).max() < 2e-12 * np.abs(shape).max()
    np.testing.assert_allclose(fit.omega0, OMEGA0, rtol=7e-12, atol=0)
    assert np.abs(np.asarray(aj.attitude_error(jnp.asarray(fit.q0), Q0))).max() < 3e-12
    assert fit.gyro_bias is None and fit.sigma is None and fit.residual_rms is None
    assert fit.parameters[11:] == ("delta_x", "delta_y", "delta_z")


def test_noise_free_tensor_with_a_wheel_profile_is_absolute_with_gyro_scale_factors():
    """A known wheel-momentum history (sampled every 2 s, interpolated by the spline) makes the
    scale observable: all six components, beside the gyro's bias and scale factors
    (``gyro_scale_factors=True``: measured rates ``(1 + s) omega + bias``)."""
    t = uneven_times(6, 400)
    clean = aj.propagate(
        as_state(OMEGA0, [0, 0, 0, 1.0]),
        aj.InertiaTensor(J_TRUE),
        dt=0.05,
        saveat=aj.SaveAt(times=t),
        rotor_momentum=wheel,
    ).ys
    t_wheel = np.arange(0.0, t[-1] + 2.0, 2.0)
    samples = (t_wheel, np.asarray(wheel(jnp.asarray(t_wheel))))
    scale_factors = np.array([2e-3, -1e-3, 5e-4])
    measured = (1 + scale_factors) * np.asarray(clean.omega) + BIAS
    fit = aj.fit(aj.History(t, omega=measured, rotor_momentum=samples), aj.TensorModel(scale_factors=True))
    assert fit.converged and not fit.degenerate and fit.scale_observable
    # the fit's wheel is a spline through 2 s samples of the data's: its interpolation error
    # sets the recovery, measured 2.7e-10 in the tensor, 2.1e-10 in the bias (of |omega|) and
    # 1.7e-10 in the scale factors; each bound about 10x its measure
    assert np.abs(fit.tensor - J_TRUE).max() < 3e-9 * np.abs(J_TRUE).max()
    np.testing.assert_allclose(fit.gyro_bias, BIAS, rtol=0, atol=3e-9 * np.abs(clean.omega).max())
    np.testing.assert_allclose(fit.gyro_scale_factors, scale_factors, rtol=0, atol=2e-9)
    assert fit.parameters[11:17] == ("bias_x", "bias_y", "bias_z", "scale_x", "scale_y", "scale_z")


def torque_history(t):
    """A known body torque (N m): thrusters or magnetorquers, a few percent of the gyroscopic one."""
    return np.stack([2e-6 * np.sin(t / 40), 1e-6 * np.cos(t / 70), 5e-7 * np.sin(t / 25 + 1)], -1)


DISTURBANCE = np.array([3e-7, -2e-7, 1e-7])  # N m, body frame


def test_noise_free_tensor_with_a_known_torque_and_an_unknown_disturbance_is_absolute():
    """A known torque history (sampled every 2 s) makes the scale observable; an unknown
    constant disturbance torque and the gyro bias are fitted beside the six components."""
    t = uneven_times(6, 400)
    t_tau = np.arange(0.0, t[-1] + 2.0, 2.0)
    known = aj.TorqueHistory(t_tau, torque_history(t_tau))
    clean = aj.propagate(
        as_state(OMEGA0, [0, 0, 0, 1.0]), aj.InertiaTensor(J_TRUE), dt=0.05, saveat=aj.SaveAt(times=t),
        torque=[known, aj.ConstantTorque(body=DISTURBANCE)],
    ).ys  # fmt: skip
    history = aj.History(t, omega=np.asarray(clean.omega) + BIAS, torque=(t_tau, torque_history(t_tau)))
    fit = aj.fit(history, aj.TensorModel(disturbance=True))
    assert fit.converged and not fit.degenerate and fit.scale_observable
    # the data's torque is the fit's own spline: measured 6.4e-14 in the tensor, 2.1e-12 in the
    # disturbance and 3.8e-14 in the bias (of |omega|); each bound about 10x its measure
    assert np.abs(fit.tensor - J_TRUE).max() < 1e-12 * np.abs(J_TRUE).max()
    np.testing.assert_allclose(fit.disturbance_torque, DISTURBANCE, rtol=2e-11, atol=0)
    np.testing.assert_allclose(fit.gyro_bias, BIAS, rtol=0, atol=1e-12 * np.abs(clean.omega).max())
    assert fit.parameters[-3:] == ("torque_x", "torque_y", "torque_z")


def test_an_unknown_disturbance_torque_is_estimated_calibrated_and_ignoring_it_biases():
    """El Hariry et al.'s finding, measured: 40 noisy trials (1e-5 rad/s, bias, gaps) of a body
    under a small constant torque (3e-9 N m, about 1e-4 of the gyroscopic one). Fitted, the
    torque (at the unit-trace scale) and the ratios are within their errors (z spreads 0.79-0.96
    measured) and unbiased; ignored, the fit still looks converged, but the ratios' mean error
    doubles and is 9-10 of its standard errors off zero (t-statistic 0.1 fitted)."""
    n, disturbance = 40, 0.01 * DISTURBANCE
    t = uneven_times(7, 300)
    clean = aj.propagate(
        as_state(np.tile(OMEGA0, (n, 1)), [0, 0, 0, 1.0]), aj.InertiaTensor(J_TRUE), dt=0.05,
        saveat=aj.SaveAt(times=t), torque=aj.ConstantTorque(body=disturbance),
    ).ys  # fmt: skip
    noisy = np.asarray(clean.omega) + BIAS + 1e-5 * np.random.default_rng(8).normal(size=clean.omega.shape)
    moments, _ = aj.principal_axes(aj.InertiaTensor(J_TRUE))
    truth = np.asarray(moments.moments[1:] / moments.moments[0])
    fitted = aj.fit(aj.History(t, omega=noisy), aj.TensorModel(disturbance=True))
    ignored = aj.fit(aj.History(t, omega=noisy), aj.TensorModel())
    assert fitted.converged.all() and ignored.converged.all() and ignored.disturbance_torque is None
    z = np.concatenate(
        [
            (fitted.ratios - truth) / fitted.ratio_errors,
            (fitted.disturbance_torque - disturbance / np.trace(J_TRUE)) / fitted.disturbance_torque_errors,
        ],
        1,
    )
    assert np.mean(np.abs(z) < 3) >= 0.95 and np.all((0.7 < z.std(0)) & (z.std(0) < 1.3)), z.std(0)
    t_stat = {}
    for name, f in (("fitted", fitted), ("ignored", ignored)):
        error = f.ratios - truth
        t_stat[name] = np.abs(error.mean(0)) / (error.std(0) / np.sqrt(n))
    assert t_stat["fitted"].max() < 3 and t_stat["ignored"].min() > 5, t_stat
    assert np.abs(ignored.ratios - truth).mean() > 1.5 * np.abs(fitted.ratios - truth).mean()


SLOW = np.array([0.002, -0.003, 0.0025])  # rad/s: a slow tumble, gravity gradient 20% of the torques
WHEEL = np.array([2e-5, -1e-5, 3e-5])  # N m s: a constant wheel momentum, a third of the body's


def gravity_times():
    """3,500 s (0.6 orbits) at spacings of 5 to 13 s, with a gap of 300 s."""
    t = np.cumsum(np.r_[0.0, np.random.default_rng(0).choice([5.0, 7.0, 11.0, 13.0], 700)])
    return t[((t < 2000) | (t > 2300)) & (t < 3500)]


def under_gravity(rotor=None):
    """``(t, omega, q)`` of the slow tumbler under gravity gradient on ``GRAVITY``'s orbit, from
    scipy's DOP853 at rtol 2.5e-14 (an independent reference)."""
    t = gravity_times()
    omega, A = dop853_reference(as_state(SLOW, Q0), J_TRUE, GRAVITY.orbit, t, rotor=rotor)
    return t, omega, np.asarray(aj.dynamics._rotations.matrix_to_quaternion(jnp.asarray(A)))


def test_noise_free_tensor_shape_under_gravity_gradient_from_rates_and_attitudes():
    """Gravity gradient (``torque_model``, on its orbit) scales with the tensor, so only the
    shape is seen: from rates with a bias and attitudes at uneven times with a gap, no guess."""
    t, omega, q = under_gravity()
    fit = aj.fit(aj.History(t, omega=omega + BIAS, q=q), aj.TensorModel(torque_model=GRAVITY))
    assert fit.converged and not fit.degenerate and not fit.scale_observable, fit.message
    # against DOP853 at rtol 2.5e-14: measured 2.0e-13 in the shape, 1.8e-13 in the bias (of
    # |omega|), 8.6e-13 rad in q0; each bound about 10x its measure
    shape = J_TRUE / np.trace(J_TRUE)
    assert np.abs(fit.tensor - shape).max() < 2e-12 * np.abs(shape).max()
    np.testing.assert_allclose(fit.gyro_bias, BIAS, rtol=0, atol=2e-12 * np.abs(omega).max())
    assert np.abs(np.asarray(aj.attitude_error(jnp.asarray(fit.q0), Q0))).max() < 9e-12


def test_noise_free_tensor_under_gravity_gradient_with_a_wheel_from_attitudes_alone_is_absolute():
    """A constant wheel momentum beside gravity gradient makes the scale observable: all six
    components from star-tracker attitudes alone."""
    t, _, q = under_gravity(rotor=WHEEL)
    wheel_samples = (t[[0, -1]], np.stack([WHEEL, WHEEL]))
    fit = aj.fit(aj.History(t, q=q, rotor_momentum=wheel_samples), aj.TensorModel(torque_model=GRAVITY))
    assert fit.converged and not fit.degenerate and fit.scale_observable, fit.message
    # against DOP853 at rtol 2.5e-14, from attitudes alone: measured 6.7e-12 in the tensor and
    # 1.3e-12 in omega0; each bound about 10x its measure
    assert np.abs(fit.tensor - J_TRUE).max() < 7e-11 * np.abs(J_TRUE).max()
    np.testing.assert_allclose(fit.omega0, SLOW, rtol=1.3e-11, atol=0)


def test_gravity_gradient_fit_is_calibrated_and_ignoring_it_is_flagged():
    """40 noisy trials of the slow tumbler (rates 1e-5 rad/s with a bias, attitudes 1e-4 rad):
    with gravity gradient in the model the ratios, principal-axis angles and biases lie within
    3 standard errors (z spreads measured 0.72-1.12), unbiased, and the noise comes back;
    without it, no fit explains the data, and each says so (its ratios are 5-7% off, 13-24 of
    their standard errors, inflated as they are by the misfit)."""
    n = 40
    t, omega, q = under_gravity()
    rng = np.random.default_rng(9)
    rates = omega + BIAS + 1e-5 * rng.normal(size=(n, *omega.shape))
    turn = aj.dynamics._rotations.small_rotation(jnp.asarray(1e-4 * rng.normal(size=(n, len(t), 3))))
    attitudes = np.asarray(aj.dynamics._rotations.quaternion_multiply(turn, jnp.asarray(q)))
    fit = aj.fit(aj.History(t, omega=rates, q=attitudes), aj.TensorModel(torque_model=GRAVITY))
    moments, frame = aj.principal_axes(aj.InertiaTensor(J_TRUE))
    truth = np.asarray(moments.moments[1:] / moments.moments[0])
    axes = np.asarray(aj.attitude_error(jnp.asarray(fit.principal_axes), frame))
    z = np.concatenate([(fit.ratios - truth) / fit.ratio_errors, axes / fit.principal_axis_errors,
                        (fit.gyro_bias - BIAS) / fit.gyro_bias_errors], 1)  # fmt: skip
    assert fit.converged.all()
    assert np.mean(np.abs(z) < 3) >= 0.95 and np.all((0.7 < z.std(0)) & (z.std(0) < 1.3)), z.std(0)
    error = fit.ratios - truth
    assert np.all(np.abs(error.mean(0)) < 3 * error.std(0) / np.sqrt(n))  # measured t: 0.7, 0.9
    assert abs(np.mean(fit.sigma) / 1e-5 - 1) < 0.05 and abs(np.mean(fit.sigma_attitude) / 1e-4 - 1) < 0.05
    ignored = aj.fit(aj.History(t, omega=rates[:8], q=attitudes[:8]), aj.TensorModel())
    assert not ignored.converged.any()
    assert all(m.startswith("the fit does not explain the data") for m in ignored.message)
    assert np.all(np.abs(ignored.ratios - truth) > 10 * ignored.ratio_errors)  # measured 13-24


def test_a_wheel_too_weak_to_fix_the_scale_is_flagged_never_confidently_wrong():
    """A wheel profile at 1e-3 of the tests' (1e-7 N m s, about 1e-4 of the body's momentum) over
    20 noisy trials (1e-5 rad/s, a bias): its effect on the rates is at the noise. Each fit
    either gives the trace within 3 of its standard errors (13 of 20 measured, errors about 5%)
    and the ratios within 3 of theirs, or it is degenerate and says that the wheel is too weak
    to fix the scale (the other 7: the fit drifts along the scale to where the wheel has no
    effect, and 4 of them also say they do not explain the data, residuals 86x the noise: a
    local minimum there). None is a confident wrong answer."""
    n, weak = 20, lambda s: 1e-3 * wheel(s)
    t = uneven_times(7, 300)
    clean = aj.propagate(as_state(np.tile(OMEGA0, (n, 1)), [0, 0, 0, 1.0]), aj.InertiaTensor(J_TRUE),
                            dt=0.05, saveat=aj.SaveAt(times=t), rotor_momentum=weak).ys  # fmt: skip
    noisy = np.asarray(clean.omega) + BIAS + 1e-5 * np.random.default_rng(8).normal(size=clean.omega.shape)
    t_wheel = np.arange(0.0, t[-1] + 2.0, 2.0)
    fit = aj.fit(
        aj.History(t, omega=noisy, rotor_momentum=(t_wheel, np.asarray(weak(jnp.asarray(t_wheel))))),
        aj.TensorModel(),
    )
    moments, _ = aj.principal_axes(aj.InertiaTensor(J_TRUE))
    truth = np.asarray(moments.moments[1:] / moments.moments[0])
    trace = np.trace(fit.tensor, axis1=1, axis2=2)
    with np.errstate(invalid="ignore"):
        trace_variance = fit.tensor_covariance[:, :3, :3].sum(axis=(1, 2))
        trace_z = (trace - np.trace(J_TRUE)) / np.sqrt(trace_variance)
    ratio_z = np.abs(fit.ratios - truth) / fit.ratio_errors
    weak_message = "the wheel momentum and the known torques are too weak to fix the tensor's scale"
    flagged = np.array([weak_message in m for m in fit.message])
    assert np.all(flagged == fit.degenerate)
    lost = np.array(["(relative standard error inf of its trace)" in m for m in fit.message])
    assert np.all(~np.isfinite(trace_variance[lost])) and np.all(np.isfinite(trace_variance[~flagged]))
    assert np.all(flagged | ((np.abs(trace_z) < 3) & (ratio_z.max(axis=1) < 3))), (trace_z, ratio_z)
    # the flag is not an escape hatch: near as many flagged as measured (6 of 20), and the
    # others' scale calibrated (the rms of their trace's z-scores within its chi-square band, z_band)
    assert 3 <= flagged.sum() <= 10, flagged.sum()
    low, high = z_band((~flagged).sum())
    assert low < np.sqrt(np.mean(trace_z[~flagged] ** 2)) < high, trace_z[~flagged]


@pytest.fixture(scope="module")
def noisy_trials():
    """100 seeded trials of one tensor body with gaps, bias and noise 1e-5 rad/s, and their fits
    with and without the bias estimated."""
    n, sigma = 100, 1e-5
    t = uneven_times(7, 300)
    clean = aj.exact(as_state(np.tile(OMEGA0, (n, 1)), [0, 0, 0, 1.0]), aj.InertiaTensor(J_TRUE), t)
    noisy = np.asarray(clean.omega) + BIAS + sigma * np.random.default_rng(8).normal(size=clean.omega.shape)
    return (
        t,
        noisy,
        aj.fit(aj.History(t, omega=noisy), aj.TensorModel()),
        aj.fit(aj.History(t, omega=noisy), aj.TensorModel(gyro_bias=False)),
    )


@pytest.mark.xdist_group("noisy_trials")
def test_tensor_uncertainty_is_calibrated_over_100_noisy_trials(noisy_trials):
    """The principal-moment ratios and the principal axes' angles lie within 3 reported standard
    errors in at least 95% of the trials, and their z-scores spread as a unit normal."""
    _, _, fit, _ = noisy_trials
    moments, frame = aj.principal_axes(aj.InertiaTensor(J_TRUE))
    truth = np.asarray(moments.moments[1:] / moments.moments[0])
    angles = np.asarray(aj.attitude_error(jnp.asarray(fit.principal_axes), frame))
    z = np.concatenate([(fit.ratios - truth) / fit.ratio_errors, angles / fit.principal_axis_errors], 1)
    assert np.mean(np.abs(z) < 3) >= 0.95  # measured 99.8%
    low, high = z_band(len(z), about_mean=True)  # (0.78, 1.22): errors 1.3x too small or large fail it
    assert np.all((low < np.std(z, axis=0)) & (np.std(z, axis=0) < high)), np.std(z, axis=0)  # 0.93-1.02
    assert fit.converged.all() and not fit.degenerate.any()
    np.testing.assert_allclose(fit.sigma, 1e-5, rtol=0.1)
    z_bias = (fit.gyro_bias - BIAS) / fit.gyro_bias_errors
    assert np.mean(np.abs(z_bias) < 3) >= 0.95


@pytest.mark.xdist_group("noisy_trials")
def test_ignoring_a_real_bias_biases_the_estimate(noisy_trials):
    """Measured over the trials: with the bias estimated, the ratios' mean error is within
    three standard errors of the mean; with it ignored, the mean error is many times that."""
    _, _, fit, ignored = noisy_trials
    moments, _ = aj.principal_axes(aj.InertiaTensor(J_TRUE))
    truth = np.asarray(moments.moments[1:] / moments.moments[0])
    for f, biased in ((fit, False), (ignored, True)):
        error = f.ratios - truth
        t_stat = np.abs(error.mean(0)) / (error.std(0) / np.sqrt(len(error)))
        assert (t_stat.max() > 10) if biased else (t_stat.max() < 3), t_stat
    assert np.abs(ignored.ratios - truth).mean() > 5 * np.abs(fit.ratios - truth).mean()
    assert ignored.gyro_bias is None and "bias_x" not in ignored.parameters


@pytest.mark.xdist_group("noisy_trials")
def test_huber_loss_finds_the_outliers_and_keeps_the_errors_calibrated(noisy_trials):
    """The 100 noisy trials with 2% of their samples hit by spikes of 20-100 sigma on one axis:
    Huber's loss finds every spike (570 of 570, no false alarm measured over 30,000 samples),
    keeps 95% of the ratios and axis angles within 3 standard errors with z spreads of
    0.94-1.03 and recovers sigma (1.0015e-5 on average); the squared loss on the same data
    reports an inflated noise (5x) and errors 5x larger (measured)."""
    t, noisy, _, _ = noisy_trials
    rng = np.random.default_rng(12)
    hit = rng.random(noisy.shape[:2]) < 0.02
    axis = rng.integers(0, 3, noisy.shape[:2])
    spiked = noisy.copy()
    spiked[hit, axis[hit]] += rng.choice([-1, 1], hit.sum()) * rng.uniform(20, 100, hit.sum()) * 1e-5
    moments, frame = aj.principal_axes(aj.InertiaTensor(J_TRUE))
    truth = np.asarray(moments.moments[1:] / moments.moments[0])
    robust = aj.fit(aj.History(t, omega=spiked), aj.TensorModel(loss=aj.Huber()))
    angles = np.asarray(aj.attitude_error(jnp.asarray(robust.principal_axes), frame))
    z = np.concatenate(
        [(robust.ratios - truth) / robust.ratio_errors, angles / robust.principal_axis_errors], 1
    )
    low, high = z_band(len(z), about_mean=True)  # 100 trials: (0.78, 1.22)
    assert np.mean(np.abs(z) < 3) >= 0.95 and np.all((low < z.std(0)) & (z.std(0) < high)), z.std(0)
    assert robust.outliers.shape == hit.shape and (robust.outliers | ~hit).all()  # every spike found
    assert (robust.outliers & ~hit).sum() <= 3 and robust.converged.all()
    np.testing.assert_allclose(robust.sigma, 1e-5, rtol=0.1)
    squared = aj.fit(aj.History(t, omega=spiked), aj.TensorModel())
    assert squared.outliers is None
    assert np.abs(squared.ratios - truth).mean() > 3 * np.abs(robust.ratios - truth).mean()


@pytest.mark.xdist_group("noisy_trials")
def test_batched_tensor_fit_equals_single_fits(noisy_trials):
    t, noisy, fit, _ = noisy_trials
    one = aj.fit(aj.History(t, omega=noisy[3]), aj.TensorModel())
    # the batch shares its model's step (chosen from all its bodies), here the single fit's too:
    # measured 1.0e-11 of the largest standard error apart, the errors 6.8e-13 (relative); each
    # bound about 10x its measure
    assert np.all(
        np.abs(one.tensor - fit.tensor[3]) < 1e-10 * np.sqrt(np.diagonal(one.tensor_covariance)).max()
    )
    np.testing.assert_allclose(one.standard_errors, fit.standard_errors[3], rtol=7e-12, atol=0)
    assert one.converged == fit.converged[3] and one.message == fit.message[3]


@pytest.fixture(scope="module")
def attitude_trials():
    """40 seeded trials with star-tracker noise 1e-4 rad per axis and gyro noise 1e-5 rad/s (with
    a bias), at uneven times with a gap: fits of the attitudes alone and of both together."""
    n, sigma, sigma_attitude = 40, 1e-5, 1e-4
    t = uneven_times(7, 300)
    clean = aj.exact(as_state(np.tile(OMEGA0, (n, 1)), Q0), aj.InertiaTensor(J_TRUE), t)
    rng = np.random.default_rng(9)
    turn = aj.dynamics._rotations.small_rotation(
        jnp.asarray(sigma_attitude * rng.normal(size=(n, len(t), 3)))
    )
    q = np.asarray(aj.dynamics._rotations.quaternion_multiply(turn, clean.q))
    omega = np.asarray(clean.omega) + BIAS + sigma * rng.normal(size=clean.omega.shape)
    attitudes_only = aj.fit(aj.History(t, q=q), aj.TensorModel())
    return attitudes_only, aj.fit(aj.History(t, omega=omega, q=q), aj.TensorModel())


def _attitude_z_scores(fit):
    """z-scores of the principal-moment ratios, the principal axes' angles and ``q0``'s."""
    moments, frame = aj.principal_axes(aj.InertiaTensor(J_TRUE))
    truth = np.asarray(moments.moments[1:] / moments.moments[0])
    angles = np.asarray(aj.attitude_error(jnp.asarray(fit.principal_axes), frame))
    turned = np.asarray(aj.attitude_error(jnp.asarray(fit.q0), Q0))
    at = fit.parameters.index("delta_x")
    errors = (fit.ratio_errors, fit.principal_axis_errors, fit.standard_errors[:, at : at + 3])
    return np.concatenate(
        [x / e for x, e in zip((fit.ratios - truth, angles, turned), errors, strict=True)], 1
    )


@pytest.mark.xdist_group("attitude_trials")
def test_attitude_only_fits_recover_the_shape_within_their_errors(attitude_trials):
    fit, _ = attitude_trials
    z = _attitude_z_scores(fit)
    assert np.mean(np.abs(z) < 3) >= 0.95  # measured 100%
    assert np.all((0.7 < np.std(z, axis=0)) & (np.std(z, axis=0) < 1.3)), np.std(z, axis=0)  # 0.78-1.14
    assert fit.converged.all() and not fit.degenerate.any()
    # the residuals' own noise: each from ~870 residuals (2.4% standard deviation), 4 of those
    np.testing.assert_allclose(fit.sigma_attitude, 1e-4, rtol=0.1)
    assert abs(fit.sigma_attitude.mean() / 1e-4 - 1) < 0.015  # and their mean (0.4%): measured 4e-4


@pytest.mark.xdist_group("attitude_trials")
def test_rates_and_attitudes_fitted_together_are_calibrated_and_beat_attitudes_alone(attitude_trials):
    alone, both = attitude_trials
    z = _attitude_z_scores(both)
    assert np.mean(np.abs(z) < 3) >= 0.95
    assert np.all((0.7 < np.std(z, axis=0)) & (np.std(z, axis=0) < 1.3)), np.std(z, axis=0)
    assert both.converged.all() and not both.degenerate.any()
    np.testing.assert_allclose(both.sigma, 1e-5, rtol=0.1)  # each group's noise, from its residuals
    np.testing.assert_allclose(both.sigma_attitude, 1e-4, rtol=0.1)
    assert (both.ratio_errors < alone.ratio_errors).all()  # the gyro adds information
    assert (np.abs(both.gyro_bias - BIAS) < 4 * both.gyro_bias_errors).all()


def test_degenerate_tensor_fits_say_why():
    t = uneven_times(9, 300)
    spin = np.tile([0.0, 0.0, 0.05], (len(t), 1))  # a pure spin: no ratio is identifiable
    axisymmetric = turned([0.010, 0.020, 0.020], [0.3, -0.5, 0.8], 0.5)
    clean = aj.exact(as_state(OMEGA0, [0, 0, 0, 1.0]), aj.InertiaTensor(axisymmetric), t)
    noise = 1e-6 * np.random.default_rng(10).normal(size=(2, len(t), 3))
    fit = aj.fit(aj.History(t, omega=np.stack([spin, np.asarray(clean.omega)]) + noise), aj.TensorModel())
    assert fit.degenerate.all()
    assert "pure spin" in fit.message[0]
    assert fit.message[1].startswith("an axisymmetric body: principal moments 0.39"), fit.message[1]
    assert "the principal frame is not determined about the axis of the third, 0.20" in fit.message[1]


def near_separatrix(q0=(0.0, 0.0, 0.0, 1.0)):
    """The flat body I = (1, 2, 3) a hair to either side of its separatrix (r0 = 0.01732 and
    0.017321 against 0.0173205; the principal fit's multiple-shooting case), 3,000 s at 1 s."""
    t = np.arange(3000.0)
    rates = np.array([(0.03, 0.001, 0.01732), (0.03, 0.001, 0.017321)])
    return t, aj.exact(as_state(rates, q0), aj.Inertia(1.0, 2.0, 3.0), jnp.asarray(t))


def test_tensor_local_minima_near_the_separatrix_are_left_by_multiple_shooting():
    """Rates with noise 1e-5 rad/s of the bodies near their separatrix, fitted as tensors: one
    long shot stops at residuals 6x the noise (measured), multiple shooting finds the answer on
    both sides with no guess, and says it did. The flat body lies on the edge of the physical
    region, where the Cholesky factor's log diagonal runs off: its errors, taken in the
    tensor's components, agree with the principal fit's (measured: to 0.4%)."""
    t, clean = near_separatrix()
    noisy = np.asarray(clean.omega) + 1e-5 * np.random.default_rng(3).normal(size=clean.omega.shape)
    fit = aj.fit(aj.History(t, omega=noisy), aj.TensorModel(gyro_bias=False))
    assert fit.recovered.all() and fit.converged.all() and fit.message == ("", ""), fit.message
    assert np.all(np.abs(fit.ratios - (2.0, 3.0)) < 3 * fit.ratio_errors), (fit.ratios, fit.ratio_errors)
    np.testing.assert_allclose(fit.residual_rms, 1e-5, rtol=0.03, atol=0)
    principal = aj.fit(aj.History(t, omega=noisy))
    np.testing.assert_allclose(fit.ratio_errors, principal.ratio_errors, rtol=0.02)


def test_tensor_local_minima_with_a_bias_and_attitudes_are_left_by_multiple_shooting():
    """The same bodies measured by a biased gyro (1e-5 rad/s) and a star tracker (1e-4 rad),
    from random attitudes: the segments start from attitudes of their own too, and the rates
    and attitudes jump between them; the bias is shared. Both sides are recovered within 3
    standard errors, ratios and bias (measured: |z| <= 1.6), each noise estimated."""
    rng = np.random.default_rng(5)
    t, clean = near_separatrix(random_unit_quaternions(rng, 2))
    bias = np.array([2e-4, -1e-4, 5e-5])
    omega = np.asarray(clean.omega) + bias + 1e-5 * rng.normal(size=clean.omega.shape)
    q = np.asarray(clean.q) + 0.5e-4 * rng.normal(size=clean.q.shape)
    fit = aj.fit(
        aj.History(t, omega=omega, q=q / np.linalg.norm(q, axis=-1, keepdims=True)), aj.TensorModel()
    )
    assert fit.recovered.all() and fit.converged.all() and fit.message == ("", ""), fit.message
    assert np.all(np.abs(fit.ratios - (2.0, 3.0)) < 3 * fit.ratio_errors), (fit.ratios, fit.ratio_errors)
    assert np.all(np.abs(fit.gyro_bias - bias) < 3 * fit.gyro_bias_errors)
    np.testing.assert_allclose(fit.sigma, 1e-5, rtol=0.03, atol=0)
    np.testing.assert_allclose(fit.sigma_attitude, 1e-4, rtol=0.03, atol=0)


def test_tensor_data_of_some_bodies_slices_what_is_per_body_and_keeps_what_is_shared():
    """The growing horizon refits the bodies the whole history did not explain on their own
    batch: their data are the per-body fields' rows, with the blocks and shared splines kept."""
    B, n_t = 3, 5
    omega = np.arange(B * n_t * 3.0).reshape(B, n_t, 3)
    t_k, shared, own = np.arange(4.0), np.ones((4, 3)), np.arange(B * 12.0).reshape(B, 4, 3)
    data = telemetry.TensorData(
        omega, 2 * omega, ("starts", "ends"), (t_k, shared, shared), (t_k, own, 2 * own)
    )
    some = data.take(np.array([2, 0]))
    np.testing.assert_array_equal(some.omega, omega[[2, 0]])
    np.testing.assert_array_equal(some.weights, 2 * omega[[2, 0]])
    assert some.grid == data.grid and some.rotor is data.rotor and some.q_obs is None
    np.testing.assert_array_equal(some.torque[1], own[[2, 0]])
    np.testing.assert_array_equal(some.torque[2], 2 * own[[2, 0]])
