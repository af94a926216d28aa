"""Inertia identification: exact recovery without a guess, calibrated uncertainty (coverage),
batch = separate fits, attitudes, degenerate data flagged, bad input refused."""

import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
from conftest import random_unit_quaternions

T = jnp.arange(1000.0)  # a uniform grid: 1,000 samples at 1 s
# Bodies in both regimes: the seed's asymmetric one (with some spin about z), a minor-axis
# rotation, an oblate body and an unsorted, major-axis one with negative rates.
RATIOS = np.array([(0.95, 0.26), (0.8, 0.5), (1.2, 1.9), (1.3, 0.6)])
RATES = np.array([(0.0246, 0.01, 0.003), (0.005, -0.01, 0.02), (0.01, 0.01, -0.02), (0.02, -0.015, 0.001)])


def history(ratios, rates, q0=None, t=T):
    """Exact (elliptic-function) rates and attitudes of bodies ``(n, 2)`` from ``(n, 3)``."""
    q0 = np.tile([0.0, 0.0, 0.0, 1.0], (len(rates), 1)) if q0 is None else q0
    state0 = aj.QuaternionState(jnp.asarray(rates, float), jnp.asarray(q0, float))
    inertia = aj.Inertia(np.ones(len(ratios)), ratios[:, 0], ratios[:, 1])
    return aj.exact(state0, inertia, t)


@pytest.fixture(scope="module")
def clean():
    return history(RATIOS, RATES)


def test_noise_free_histories_are_recovered_without_a_guess(clean):
    fit = aj.fit(aj.History(T, omega=clean.omega))
    assert np.all(np.abs(fit.ratios / RATIOS - 1) < 1e-8), fit.ratios - RATIOS
    assert np.all(np.abs(fit.omega0 - RATES) < 1e-8 * np.abs(RATES).max())
    assert fit.converged.all() and not fit.degenerate.any() and fit.message == ("",) * 4
    assert np.all(fit.residual_rms < 1e-10 * np.abs(RATES).max())


@pytest.mark.parametrize("offset", [(1.2, 0.8), (0.8, 1.2), (1.2, 1.2)])
def test_recovered_from_guesses_20_percent_off(clean, offset):
    guess = RATIOS * np.array(offset)
    # the guess must be a real body: pull it inside the triangle inequality if needed
    guess[:, 1] = np.clip(guess[:, 1], np.abs(1 - guess[:, 0]) + 0.01, 1 + guess[:, 0] - 0.01)
    fit = aj.fit(aj.History(T, omega=clean.omega), aj.PrincipalModel(ratios_guess=guess))
    assert np.all(np.abs(fit.ratios / RATIOS - 1) < 1e-8) and fit.converged.all()


def test_uncertainty_is_calibrated_coverage_over_100_noisy_trials():
    """Gyro noise sigma = 1e-5 rad/s, 100 seeded trials: the true ratios lie within 3
    reported standard errors in at least 95% of them (99.7% expected per ratio)."""
    rng = np.random.default_rng(42)
    n, sigma = 100, 1e-5
    clean = history(np.tile(RATIOS[0], (n, 1)), np.tile(RATES[0], (n, 1)), t=T[:600])
    noisy = np.asarray(clean.omega) + sigma * rng.normal(size=clean.omega.shape)
    fit = aj.fit(aj.History(T[:600], omega=noisy))
    z = (fit.ratios - RATIOS[0]) / fit.ratio_errors
    assert np.mean(np.all(np.abs(z) < 3, axis=1)) >= 0.95
    assert 0.7 < np.std(z) < 1.3  # the errors are the spread, not merely an upper bound
    np.testing.assert_allclose(fit.sigma, sigma, rtol=0.1, atol=0)
    assert fit.converged.all() and not fit.degenerate.any()
    # a known sigma gives the same errors, scaled
    known = aj.fit(aj.History(T[:600], omega=noisy[:3], sigma=sigma))
    np.testing.assert_allclose(
        known.ratio_errors, fit.ratio_errors[:3] * sigma / fit.sigma[:3, None], rtol=1e-6, atol=0
    )


def test_batched_fit_equals_separate_fits(rng):
    clean = history(RATIOS[:3], RATES[:3], t=T[:400])
    noisy = np.asarray(clean.omega) + 1e-5 * rng.normal(size=clean.omega.shape)
    batch = aj.fit(aj.History(T[:400], omega=noisy))
    for b in range(3):
        one = aj.fit(aj.History(T[:400], omega=noisy[b]))
        np.testing.assert_allclose(one.ratios, batch.ratios[b], rtol=1e-10, atol=0)
        # the covariances' entries are below 1e-10: compared as standard errors and correlations
        scale = np.sqrt(np.diagonal(batch.covariance[b]))
        np.testing.assert_allclose(np.sqrt(np.diagonal(one.covariance)), scale, rtol=1e-6, atol=0)
        correlation = [c / np.outer(scale, scale) for c in (one.covariance, batch.covariance[b])]
        np.testing.assert_allclose(*correlation, rtol=0, atol=1e-6)
        assert one.converged == batch.converged[b] and one.message == batch.message[b]


def test_attitudes_add_q0_and_tighten_the_fit(rng):
    q0 = random_unit_quaternions(rng, 2)
    clean = history(RATIOS[:2], RATES[:2], q0=q0, t=T[:500])
    fit = aj.fit(aj.History(T[:500], omega=clean.omega, q=clean.q))
    assert np.all(np.abs(fit.ratios / RATIOS[:2] - 1) < 1e-8)
    assert np.all(np.abs(np.abs(np.sum(fit.q0 * q0, axis=1)) - 1) < 1e-12)  # same rotation
    assert fit.parameters[-3:] == ("delta_x", "delta_y", "delta_z") and fit.covariance.shape == (2, 8, 8)
    assert fit.parameters[:5] == ("Iy/Ix", "Iz/Ix", "omega0_x", "omega0_y", "omega0_z")  # q0: the attitude
    # noisy rates and attitudes (1e-4 rad): both noise levels are estimated, and the
    # attitudes shrink the ratios' errors against a rates-only fit
    noisy_w = np.asarray(clean.omega) + 1e-5 * rng.normal(size=clean.omega.shape)
    noisy_q = np.asarray(clean.q) + 0.5e-4 * rng.normal(size=clean.q.shape)
    noisy_q /= np.linalg.norm(noisy_q, axis=-1, keepdims=True)
    both = aj.fit(aj.History(T[:500], omega=noisy_w, q=noisy_q))
    rates_only = aj.fit(aj.History(T[:500], omega=noisy_w))
    np.testing.assert_allclose(both.sigma, 1e-5, rtol=0.15, atol=0)
    np.testing.assert_allclose(both.sigma_attitude, 1e-4, rtol=0.15, atol=0)
    assert np.all(both.ratio_errors < rates_only.ratio_errors)
    assert np.all(np.abs(both.ratios - RATIOS[:2]) < 4 * both.ratio_errors)


def test_exact_model_and_adam_agree_with_the_default(clean):
    omega = np.asarray(clean.omega)[:1, :200]
    with_exact = aj.fit(aj.History(T[:200], omega=omega), aj.PrincipalModel(propagator="exact"))
    np.testing.assert_allclose(with_exact.ratios, RATIOS[:1], rtol=1e-9, atol=0)
    assert with_exact.converged.all()
    # Adam from the same start: slower to settle than Levenberg-Marquardt (4e-7 measured
    # after 2 x 500 steps), so only a looser recovery is asked of it; the start explains the
    # data already, so one pass over the whole history is taken
    adam = aj.fit(aj.History(T[:200], omega=omega), solver=aj.Adam(steps=400))
    np.testing.assert_allclose(adam.ratios, RATIOS[:1], rtol=1e-5, atol=0)
    assert adam.iterations.item() == 400


def test_degenerate_data_is_flagged_with_the_reason(rng):
    n = 400
    noise = 1e-5 * rng.normal(size=(3, n, 3))
    spin = np.tile([0.02, 0.0, 0.0], (n, 1)) + noise[0]
    # the seed's axisymmetric case: Ix = Iy and r0 = 0, a uniform rotation about a transverse axis
    axisymmetric = np.asarray(
        history(np.array([(1.0, 0.26)]), np.array([(0.0246, 0.01, 0.0)]), t=T[:n]).omega[0]
    )
    fit = aj.fit(aj.History(T[:n], omega=np.stack([spin, axisymmetric + noise[1]])))
    assert fit.degenerate.all()
    assert "pure spin about the body x axis" in fit.message[0] and not fit.identifiable[0].any()
    assert np.all(fit.ratio_errors[0] > 0.5 * fit.ratios[0])  # noise-level information only (or none)
    assert "axisymmetric body (Ix = Iy)" in fit.message[1] and "Iz/Ix cannot be identified" in fit.message[1]
    assert fit.identifiable[1].tolist() == [True, False]
    assert fit.ratio_errors[1, 1] > fit.ratios[1, 1]  # noise-level information only (or none)
    assert abs(fit.ratios[1, 0] - 1) < 3 * fit.ratio_errors[1, 0]  # Iy/Ix = 1 is still seen
    # too short a history: 5 samples (4 s) of the seed's asymmetric body, with 1e-4 rad/s noise
    short = np.asarray(history(RATIOS[:1], RATES[:1], t=T[:5]).omega[0]) + 10 * noise[2, :5]
    fit = aj.fit(aj.History(T[:5], omega=short))
    assert fit.degenerate and fit.message.startswith("too short a history: 5 samples over 4 s")


UNIT_Q = np.tile([0.0, 0.0, 0.0, 1.0], (5, 1))


FIVE, RATES5 = np.arange(5.0), np.ones((5, 3))
GRAVITY = aj.GravityGradient(aj.CircularOrbit(7e6))
BAD_HISTORIES = [
    (dict(t=np.arange(2.0), omega=np.zeros((2, 3))), "at least 3"),
    (dict(t=np.array([0.0, 1.0, 1.0, 2.0]), omega=np.ones((4, 3))), r"t must increase, but t\[2\] = 1.0"),
    (dict(t=np.zeros((4, 2)), omega=np.ones((4, 3))), r"t must be a 1-D array of times, got shape \(4, 2\)"),
    (dict(t=FIVE, omega=np.ones((5, 2))), r"omega must have shape \(5, 3\) or \(n, 5, 3\), got \(5, 2\)"),
    (dict(t=FIVE, omega=np.full((5, 3), np.nan)), "omega must be finite"),
    (dict(t=FIVE, omega=RATES5, sigma=-1.0), "sigma must be positive, got -1.0"),
    (
        dict(t=FIVE, omega=np.ones((2, 5, 3)), sigma=[1e-5, 1e-5, 1e-5]),
        r"one per spacecraft \(2,\), got \(3,\)",
    ),
    (dict(t=FIVE, omega=RATES5, q=np.ones((5, 4))), "q must be a unit quaternion"),
    (dict(t=FIVE, omega=RATES5, q=UNIT_Q[:4]), r"q must have shape \(5, 4\), like omega's, got \(4, 4\)"),
    (dict(t=FIVE, q=UNIT_Q[:4]), r"q must have shape \(5, 4\) or \(n, 5, 4\)"),
    (dict(t=FIVE), "a History needs rates \\(omega\\), attitudes \\(q\\) or both"),
    (dict(t=FIVE, q=UNIT_Q, sigma=1e-5), "sigma is the gyro's noise and needs measured rates"),
    (dict(t=FIVE, omega=RATES5, sigma_attitude=1e-5), "sigma_attitude needs measured attitudes"),
    (dict(t=FIVE, omega=RATES5, rotor_momentum=np.ones(3)), "rotor_momentum must be samples"),
    (
        dict(t=FIVE, omega=RATES5, rotor_momentum=(np.arange(4.0), np.ones((4, 2)))),
        r"rotor_momentum's momenta must have shape \(4, 3\) or \(1, 4, 3\), got \(4, 2\)",
    ),
    (
        dict(t=FIVE, omega=RATES5, rotor_momentum=(np.array([0.0, 2.0, 1.0]), np.ones((3, 3)))),
        r"rotor_momentum's times must increase, but t_h\[2\] = 1.0",
    ),
    (
        dict(t=FIVE, omega=RATES5, torque=(np.arange(4.0), np.ones((3, 3)))),
        r"torque's torques must have shape \(4, 3\) or \(1, 4, 3\), got \(3, 3\)",
    ),
]


@pytest.mark.bad_input
@pytest.mark.parametrize("fields, message", BAD_HISTORIES)
def test_a_bad_history_is_refused_naming_the_value(fields, message):
    with pytest.raises(ValueError, match=message):
        aj.History(**fields)


BAD_OPTIONS = [
    (lambda: aj.PrincipalModel(ratios_guess=(1.0, 3.0)), r"ratios_guess \[1.0, 3.0\] is not a physical body"),
    (lambda: aj.PrincipalModel(ratios_guess=[(0.9, 0.6), (1.0, 3.0)]), r"physical body \(spacecraft 1\)"),
    (lambda: aj.PrincipalModel(propagator="euler"), "propagator must be 'rk4' or 'exact', got 'euler'"),
    (lambda: aj.PrincipalModel(substeps=0), "substeps must be at least 1"),
    (lambda: aj.Huber(-1.0), "Huber's threshold must be a positive number of standard deviations, got -1.0"),
    (lambda: aj.TensorModel(loss="huber"), r"loss must be None \(least squares\) or Huber"),
    (
        lambda: aj.TensorModel(torque_model=aj.GravityGradient(aj.CircularOrbit([7e6, 8e6]))),
        r"torque_model must be one model for all bodies of the fit, got batch shape \(2,\)",
    ),
    (lambda: aj.LevenbergMarquardt(max_iterations=0), "max_iterations must be at least 1"),
    (lambda: aj.Adam(learning_rate=-1.0), "learning_rate must be positive, got -1.0"),
]


@pytest.mark.bad_input
@pytest.mark.parametrize("build, message", BAD_OPTIONS)
def test_bad_options_are_refused_naming_the_value(build, message):
    with pytest.raises(ValueError, match=message):
        build()


BAD_FITS = [
    (dict(t=FIVE, q=UNIT_Q), dict(model=aj.PrincipalModel()), "the principal model needs measured rates"),
    (
        dict(t=FIVE, omega=RATES5, torque=(FIVE, RATES5)),
        dict(model=aj.PrincipalModel()),
        r"the history's torque needs TensorModel\(\)",
    ),
    (
        dict(t=FIVE, q=UNIT_Q),
        dict(model=aj.TensorModel(gyro_bias=True)),
        "TensorModel's gyro_bias needs measured rates",
    ),
    (
        dict(t=FIVE, q=UNIT_Q),
        dict(model=aj.TensorModel(scale_factors=True)),
        "TensorModel's scale_factors needs measured rates",
    ),
    (
        dict(t=FIVE, omega=RATES5),
        dict(model=aj.TensorModel(), solver=aj.Adam()),
        "fitted by LevenbergMarquardt",
    ),
    (
        dict(t=FIVE, omega=RATES5),
        dict(model=aj.TensorModel(torque_model=GRAVITY)),
        "the torque_model needs the attitude: give the History's q",
    ),
    (
        dict(t=np.arange(4.0), omega=np.ones((4, 3))),
        dict(model=aj.TensorModel()),
        "the tensor fit needs at least 5",
    ),
]


@pytest.mark.bad_input
@pytest.mark.parametrize("fields, options, message", BAD_FITS)
def test_a_model_that_the_history_cannot_feed_is_refused(fields, options, message):
    with pytest.raises(ValueError, match=message):
        aj.fit(aj.History(**fields), **options)


@pytest.mark.bad_input
def test_fit_takes_objects_of_its_types():
    history = aj.History(FIVE, omega=RATES5)
    with pytest.raises(TypeError, match="fit takes a History"):
        aj.fit((FIVE, RATES5))
    with pytest.raises(TypeError, match="model must be a PrincipalModel or a TensorModel, got 'tensor'"):
        aj.fit(history, "tensor")
    with pytest.raises(TypeError, match="solver must be LevenbergMarquardt or Adam"):
        aj.fit(history, solver="lm")


def test_long_noisy_histories_of_unseen_bodies_need_no_guess():
    """Random bodies in both regimes over 8,000 s (10 to 60 oscillations, a rugged misfit):
    the default finds every one, with the truth inside 4 standard errors."""
    rng = np.random.default_rng(8000)
    n = 6
    y = rng.uniform(0.6, 1.4, n)
    z = rng.uniform(np.abs(1 - y) + 0.05, np.minimum(1 + y, 2.0) - 0.05)
    ratios = np.stack([y, z], -1)
    rates, q0 = aj.random_initial_conditions(n, seed=9, rate=(0.01, 0.03))
    t = jnp.arange(8000.0)
    noisy = np.asarray(history(ratios, rates, q0, t=t).omega) + 1e-5 * rng.normal(size=(n, 8000, 3))
    fit = aj.fit(aj.History(t, omega=noisy))
    assert fit.converged.all() and not fit.degenerate.any()
    assert np.all(np.abs(fit.ratios - ratios) < 4 * fit.ratio_errors)
    np.testing.assert_allclose(fit.residual_rms, 1e-5, rtol=0.05, atol=0)


def test_near_separatrix_local_minima_are_left_by_multiple_shooting():
    """The flat body I = (1, 2, 3) a hair below and a hair above its separatrix (r0 = 0.01732
    and 0.017321 against 0.0173205), 3,000 s at 1 s, noise 1e-5 rad/s: one long shot stops in
    a local minimum 20-50 standard errors off (residuals 6-40% above the noise); multiple
    shooting finds the answer on both sides with no guess, and says it did."""
    rng = np.random.default_rng(3)
    t = jnp.arange(3000.0)
    rates = np.array([(0.03, 0.001, 0.01732), (0.03, 0.001, 0.017321)])
    clean = history(np.array([(2.0, 3.0)] * 2), rates, t=t)
    sigma = 1e-5
    fit = aj.fit(aj.History(t, omega=np.asarray(clean.omega) + sigma * rng.normal(size=clean.omega.shape)))
    assert fit.recovered.all() and fit.converged.all() and fit.message == ("", "")
    assert np.all(np.abs(fit.ratios - (2.0, 3.0)) < 3 * fit.ratio_errors), (fit.ratios, fit.ratio_errors)
    np.testing.assert_allclose(fit.residual_rms, sigma, rtol=0.03, atol=0)


# uneven times, like telemetry: spacings of 0.5-1.5 s and a 40 s gap after sample 500
UNEVEN = np.cumsum(np.r_[0.0, np.random.default_rng(11).uniform(0.5, 1.5, 999)])
UNEVEN += 40.0 * (np.arange(1000) > 500)


def test_uneven_times_with_a_gap_are_fitted_without_a_guess():
    """Noise-free rates (and attitudes) at UNEVEN times: the model steps each interval in equal
    RK4 steps (the gap in more), the start's local fits take any spacing, and the fit recovers
    the ratios, omega0 and q0 to 1e-8 as on a uniform grid."""
    q0 = random_unit_quaternions(np.random.default_rng(12), len(RATIOS))
    clean = history(RATIOS, RATES, q0, t=jnp.asarray(UNEVEN))
    fit = aj.fit(aj.History(UNEVEN, omega=clean.omega))
    assert np.all(np.abs(fit.ratios / RATIOS - 1) < 1e-8), fit.ratios - RATIOS
    assert np.all(np.abs(fit.omega0 - RATES) < 1e-8 * np.abs(RATES).max())
    assert fit.converged.all() and not fit.degenerate.any() and fit.message == ("",) * 4
    both = aj.fit(aj.History(UNEVEN, omega=clean.omega, q=clean.q))
    assert np.all(np.abs(both.ratios / RATIOS - 1) < 1e-8) and both.converged.all()
    a, b = both.q0, q0  # the rotation between them, from the relative quaternion's vector part
    vector = a[:, 3:] * b[:, :3] - b[:, 3:] * a[:, :3] - np.cross(a[:, :3], b[:, :3])
    sin_half = np.linalg.norm(vector, axis=1)
    assert np.all(2 * np.arcsin(sin_half) < 1e-8), 2 * np.arcsin(sin_half)


def test_near_separatrix_local_minima_at_uneven_times_are_left_by_multiple_shooting():
    """The near-separatrix bodies of the test above at uneven times (0.5-1.5 s, a 40 s gap,
    3,000 s): the segments take the history's own steps, and multiple shooting still finds
    the answer on both sides of the separatrix."""
    rng = np.random.default_rng(4)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.5, 1.5, 2999)]) + 40.0 * (np.arange(3000) > 1500)
    rates = np.array([(0.03, 0.001, 0.01732), (0.03, 0.001, 0.017321)])
    clean = history(np.array([(2.0, 3.0)] * 2), rates, t=jnp.asarray(t))
    sigma = 1e-5
    fit = aj.fit(aj.History(t, omega=np.asarray(clean.omega) + sigma * rng.normal(size=clean.omega.shape)))
    assert fit.recovered.all() and fit.converged.all() and fit.message == ("", "")
    assert np.all(np.abs(fit.ratios - (2.0, 3.0)) < 3 * fit.ratio_errors), (fit.ratios, fit.ratio_errors)
    np.testing.assert_allclose(fit.residual_rms, sigma, rtol=0.03, atol=0)


def test_a_fit_at_other_times_of_one_layout_runs_the_compiled_programs_of_the_first(clean):
    """The sample times are data, not part of the compiled model: histories sampled at another
    spacing, with as many samples and RK4 steps per spacing, are fitted by the first fit's
    compiled programs, and both recover their bodies (noise-free) to the RK4 model's error."""
    from attjax.identification import _identify, _least_squares

    programs = (_least_squares._normal_equations, _least_squares.residuals, _identify._information)
    first = aj.fit(aj.History(T[:200], omega=clean.omega[:2, :200]), aj.PrincipalModel(substeps=4))
    compiled = [f._cache_size() for f in programs]
    slower = 1.5 * T[:200]
    second = aj.fit(
        aj.History(slower, omega=history(RATIOS[:2], RATES[:2], t=slower).omega),
        aj.PrincipalModel(substeps=4),
    )
    assert [f._cache_size() for f in programs] == compiled
    # the RK4 model's error in the ratios, as the fourth power of the step: measured 1.1e-12 at
    # 0.25 s steps and 5.1e-12 at 0.375 s
    for fit in (first, second):
        assert np.all(np.abs(fit.ratios / RATIOS[:2] - 1) < 2e-11) and fit.converged.all()
