"""Fitting a residual magnetic dipole beside the tensor: a LEO CubeSat under gravity gradient
and ``m x B`` in a field model along a J2 orbit, from rates (with a gyro bias) and attitudes."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
from attjax.dynamics._rotations import matrix_to_quaternion, quaternion_multiply, small_rotation
from conftest import as_state, dop853_reference, z_band

# a 3U CubeSat's tensor, kg m^2, with small products of inertia
J_CUBESAT = np.array([[0.0350, 0.0004, -0.0002], [0.0004, 0.0360, 0.0003], [-0.0002, 0.0003, 0.0080]])
ORBIT = aj.KeplerOrbit(aj.EARTH_RADIUS + 5e5, 0.001, np.radians(97.4), 0.3, 0.2, 0.1, j2=aj.EARTH_J2)
FIELD = aj.DipoleField("2025-01-01")  # the fit is the field's client: any field(t, r) will do
GRAVITY = aj.GravityGradient(ORBIT)
OMEGA0 = np.array([0.02, -0.015, 0.03])  # rad/s: a tumble of 2.3 deg/s
Q0 = np.array([0.1, 0.2, -0.3, 0.9]) / np.linalg.norm([0.1, 0.2, -0.3, 0.9])
DIPOLE = np.array([0.01, -0.005, 0.008])  # A m^2
BIAS = np.array([1e-4, -5e-5, 8e-5])  # rad/s
MODEL = aj.TensorModel(torque_model=GRAVITY, dipole_field=FIELD, orbit=ORBIT)


def reference(t, moment, rotor=None):
    """``(omega, q)`` at ``t`` from scipy's DOP853 at rtol 2.5e-14 (conftest's): gravity
    gradient on ``ORBIT`` and the dipole's torque, the field evaluated by attjax."""
    field_along = jax.jit(lambda s: FIELD(s, ORBIT.position(s)))

    def dipole_torque(s, w, A):
        return np.cross(moment, A @ np.asarray(field_along(s)))

    omega, A = dop853_reference(as_state(OMEGA0, Q0), J_CUBESAT, ORBIT, t, rotor=rotor, torque=dipole_torque)
    return omega, np.asarray(matrix_to_quaternion(jnp.asarray(A)))


WHEEL = np.array([2e-4, -1e-4, 1.5e-4])  # N m s: a constant wheel momentum, a fifth of the body's


def test_noise_free_tensor_and_dipole_with_a_wheel_are_absolute():
    """A wheel fixes the common scale of the tensor and the dipole: all six components in kg m^2
    and the dipole in A m^2, with the bias and the initial state, against DOP853, no guess."""
    t = np.arange(0.0, 400.0, 4.0)
    omega, q = reference(t, DIPOLE, rotor=WHEEL)
    wheel = (t[[0, -1]], np.stack([WHEEL, WHEEL]))
    fit = aj.fit(aj.History(t, omega=omega + BIAS, q=q, rotor_momentum=wheel), MODEL)
    assert fit.converged and not fit.degenerate and fit.scale_observable, fit.message
    # measured: 1.5e-12 in the tensor, 2.2e-11 in the dipole, 7.3e-13 in omega0, 5.9e-13 in the
    # bias (of |omega|); each bound about 10x its measure
    assert np.abs(fit.tensor - J_CUBESAT).max() < 2e-11 * np.abs(J_CUBESAT).max()
    np.testing.assert_allclose(fit.residual_dipole, DIPOLE, rtol=0, atol=2e-10 * np.abs(DIPOLE).max())
    np.testing.assert_allclose(fit.omega0, OMEGA0, rtol=0, atol=1e-11 * np.abs(OMEGA0).max())
    np.testing.assert_allclose(fit.gyro_bias, BIAS, rtol=0, atol=6e-12 * np.abs(omega).max())
    assert fit.parameters[-3:] == ("dipole_x", "dipole_y", "dipole_z")


N_TRIALS, GYRO_NOISE, STAR_TRACKER_NOISE = 100, 2e-5, 1e-4  # rad/s, rad


@pytest.fixture(scope="module")
def dipole_trials():
    """100 noisy trials of the CubeSat over 1,000 s at 2 s: residual dipoles of 0.005-0.05 A m^2
    (log-uniform, random directions), gravity gradient, a gyro bias, rates with noise 2e-5
    rad/s and attitudes with 1e-4 rad; the truth by RK4 at 0.1 s (its error 1e-10 rad/s, 5e-6 of
    the noise), and the fits with the dipole."""
    rng = np.random.default_rng(38)
    sizes = np.exp(rng.uniform(np.log(0.005), np.log(0.05), N_TRIALS))
    directions = rng.normal(size=(N_TRIALS, 3))
    dipoles = sizes[:, None] * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    t = np.arange(0.0, 1000.0, 2.0)
    truth = aj.propagate(
        as_state(np.tile(OMEGA0, (N_TRIALS, 1)), np.tile(Q0, (N_TRIALS, 1))), aj.InertiaTensor(J_CUBESAT),
        dt=0.1, saveat=aj.SaveAt(times=t), torque=[GRAVITY, aj.MagneticDipole(FIELD, ORBIT, dipoles)],
    ).ys  # fmt: skip
    rates = np.asarray(truth.omega) + BIAS + GYRO_NOISE * rng.normal(size=truth.omega.shape)
    turn = small_rotation(jnp.asarray(STAR_TRACKER_NOISE * rng.normal(size=(N_TRIALS, len(t), 3))))
    history = aj.History(t, omega=rates, q=np.asarray(quaternion_multiply(turn, truth.q)))
    return history, dipoles, aj.fit(history, MODEL)


def truth_of(fit):
    """The ratios' and the principal axes' errors of ``fit`` against ``J_CUBESAT``."""
    moments, frame = aj.principal_axes(aj.InertiaTensor(J_CUBESAT))
    ratios = np.asarray(moments.moments[1:] / moments.moments[0])
    return fit.ratios - ratios, np.asarray(aj.attitude_error(jnp.asarray(fit.principal_axes), frame))


@pytest.mark.xdist_group("dipole_trials")
def test_fitted_dipole_tensor_and_bias_are_calibrated_over_100_trials(dipole_trials):
    """The dipole (per unit trace: the scale is unseen), the ratios, the principal axes' angles
    and the bias lie within 3 standard errors in at least 95% of the trials, with z-scores that
    spread as a unit normal, and the noise comes back."""
    history, dipoles, fit = dipole_trials
    assert fit.converged.all() and not fit.degenerate.any() and not fit.scale_observable
    ratio_error, axes_error = truth_of(fit)
    z = np.concatenate(
        [
            (fit.residual_dipole - dipoles / np.trace(J_CUBESAT)) / fit.residual_dipole_errors,
            ratio_error / fit.ratio_errors,
            axes_error / fit.principal_axis_errors,
            (fit.gyro_bias - BIAS) / fit.gyro_bias_errors,
        ],
        1,
    )
    assert np.mean(np.abs(z) < 3) >= 0.95  # measured 99.8%
    low, high = z_band(N_TRIALS, about_mean=True)  # (0.78, 1.22)
    assert np.all((low < z.std(0)) & (z.std(0) < high)), z.std(0)  # measured 0.90-1.19
    assert np.all(np.abs(z.mean(0)) < 3 / np.sqrt(N_TRIALS)), z.mean(0)  # unbiased: measured |mean| < 0.17
    np.testing.assert_allclose(fit.sigma, GYRO_NOISE, rtol=0.1)
    np.testing.assert_allclose(fit.sigma_attitude, STAR_TRACKER_NOISE, rtol=0.1)


@pytest.mark.xdist_group("dipole_trials")
def test_a_fit_ignoring_the_dipole_is_flagged_and_biased_by_hundreds_of_standard_errors(dipole_trials):
    """The two trials with the weakest dipoles (0.005 A m^2), fitted with gravity gradient only
    and the noise given: neither explains the data, and each says so; their ratios and axes
    are off by hundreds of standard errors (measured 530-1520 in the ratios)."""
    history, dipoles, _ = dipole_trials
    weakest = np.argsort(np.linalg.norm(dipoles, axis=1))[:2]
    ignoring = aj.History(history.t, omega=history.omega[weakest], q=history.q[weakest], sigma=GYRO_NOISE,
                          sigma_attitude=STAR_TRACKER_NOISE)  # fmt: skip
    fit = aj.fit(ignoring, aj.TensorModel(torque_model=GRAVITY))
    assert not fit.converged.any() and fit.residual_dipole is None
    assert all(m.startswith("the fit does not explain the data") for m in fit.message)
    ratio_error, axes_error = truth_of(fit)
    assert np.all(np.abs(ratio_error / fit.ratio_errors) > 100), ratio_error / fit.ratio_errors


@pytest.mark.xdist_group("dipole_trials")
def test_the_least_squares_problem_names_and_reads_back_the_dipole(dipole_trials):
    """``least_squares_problem`` with a dipole: its columns ``dipole_x..z`` and its estimates'
    ``residual_dipole``, which at the fit's own parameters is the fit's dipole."""
    history, _, fit = dipole_trials
    two = aj.History(history.t, omega=history.omega[:2], q=history.q[:2])
    problem = aj.least_squares_problem(two, MODEL)
    assert problem.parameters[-3:] == ("dipole_x", "dipole_y", "dipole_z")
    start = problem.estimates(problem.start)["residual_dipole"]
    # the start, Euler's equations on the local fits, is within 10% of the fit
    assert np.all(np.abs(start - fit.residual_dipole[:2]) < 0.1 * np.abs(fit.residual_dipole[:2]).max())


@pytest.mark.bad_input
def test_a_dipole_fit_refuses_what_cannot_feed_it():
    """Without attitudes, without the orbit or the field, with a field that is not a model or a
    batch of orbits: clear errors that name what is missing."""
    t = np.arange(0.0, 100.0, 2.0)
    rates = np.tile(OMEGA0, (len(t), 1))
    with pytest.raises(ValueError, match="fitting a residual dipole needs the attitude"):
        aj.fit(aj.History(t, omega=rates), aj.TensorModel(dipole_field=FIELD, orbit=ORBIT))
    with pytest.raises(TypeError, match="TensorModel's dipole_field needs its orbit"):
        aj.TensorModel(dipole_field=FIELD)
    with pytest.raises(TypeError, match="TensorModel's orbit needs its dipole_field"):
        aj.TensorModel(orbit=ORBIT)
    with pytest.raises(TypeError, match="MagneticDipole.field must be a field model"):
        aj.TensorModel(dipole_field=3e-5, orbit=ORBIT)
    orbits = aj.CircularOrbit(np.array([6.9e6, 7.0e6]))
    with pytest.raises(ValueError, match=r"one orbit for all bodies of the fit, got batch shape \(2,\)"):
        aj.TensorModel(dipole_field=FIELD, orbit=orbits)


ISS = (
    "1 25544U 98067A   19343.69339541  .00001764  00000-0  38792-4 0  9991",
    "2 25544  51.6439 211.2001 0007417  17.6667  85.6398 15.50103472202482",
)  # the sgp4 package's own example
ISS_EPOCH = "2019-12-09T16:38:29Z"


def test_the_command_fits_a_dipole_on_a_tles_orbit(tmp_path, capsys):
    """``attjax fit DATA.csv --tle TLE.txt --epoch ISO --fit-dipole --field dipole``: a CubeSat on
    the ISS's orbit (SGP4, as the command samples it) with a 0.02 A m^2 dipole, 400 s of noisy
    rates and attitudes; the dipole within 4 of its standard errors; without the epoch, and
    with two orbits, it is refused, naming what is missing."""
    from attjax.cli import fit as fit_command

    t = np.arange(0.0, 400.0, 2.0)
    orbit = aj.EphemerisOrbit.from_tle(*ISS, -30.0 + 30.0 * np.arange(17), ISS_EPOCH)  # the command's samples
    field, moment = aj.DipoleField(ISS_EPOCH), np.array([0.015, -0.01, 0.008])
    torque = [aj.GravityGradient(orbit), aj.MagneticDipole(field, orbit, moment)]
    truth = aj.propagate(as_state(OMEGA0, Q0), aj.InertiaTensor(J_CUBESAT), dt=0.1, saveat=aj.SaveAt(times=t),
                         torque=torque).ys  # fmt: skip
    rng = np.random.default_rng(5)
    omega = np.asarray(truth.omega) + BIAS + GYRO_NOISE * rng.normal(size=(len(t), 3))
    turn = small_rotation(jnp.asarray(STAR_TRACKER_NOISE * rng.normal(size=(len(t), 3))))
    q = np.asarray(quaternion_multiply(turn, truth.q))
    data = tmp_path / "cubesat.csv"
    rows = "".join(",".join(repr(float(x)) for x in row) + "\n" for row in np.column_stack([t, omega, q]))
    data.write_text("t,p,q,r,q1,q2,q3,q4\n" + rows)
    tle = tmp_path / "iss.txt"
    tle.write_text("ISS (ZARYA)\n" + "\n".join(ISS) + "\n")
    fit = fit_command.main(
        [str(data), "--tle", str(tle), "--epoch", ISS_EPOCH, "--fit-dipole", "--field", "dipole"]
    )
    out = capsys.readouterr().out
    assert "gravity gradient on the orbit of iss.txt (SGP4, sampled every 30 s)" in out
    assert "a residual dipole in the centred dipole, t = 0 at 2019-12-09T16:38:29Z" in out
    assert "residual dipole x = " in out and "A m^2 per kg m^2 of the tensor's trace" in out
    assert fit.converged and "NOT" not in out, out
    z = (fit.residual_dipole - moment / np.trace(J_CUBESAT)) / fit.residual_dipole_errors
    assert np.all(np.abs(z) < 4), z
    assert (tmp_path / "cubesat_fit.png").stat().st_size > 10_000
    for argv, message in (
        (["--tle", str(tle), "--fit-dipole"], "--tle and --fit-dipole need --epoch"),
        (["--fit-dipole", "--epoch", ISS_EPOCH], "--fit-dipole needs the orbit"),
        (
            ["--tle", str(tle), "--orbit", "7e6", "51.6", "0", "0", "--epoch", ISS_EPOCH],
            "give one orbit, not --orbit and --tle",
        ),
    ):
        with pytest.raises(SystemExit) as exit_info:
            fit_command.main([str(data), *argv])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
