"""The fit's objects: a History read from CSV or AEM, the default model, Huber's threshold, and
the deprecated fit_inertia, which warns and gives the same fit bit for bit."""

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
from attjax.identification._telemetry import huber_weights

T = np.arange(300.0)
STATE = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0, 0, 1]))
CLEAN = aj.exact(STATE, aj.Inertia(1.0, 0.95, 0.26), T)
NOISE = np.random.default_rng(37).normal(scale=1e-5, size=CLEAN.omega.shape)
OMEGA = np.asarray(CLEAN.omega) + NOISE


def same_fit(a, b):
    """Every field of two InertiaFits equal, bit for bit (NaN where NaN)."""
    for field in dataclasses.fields(aj.InertiaFit):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if isinstance(x, np.ndarray | float | np.floating) or isinstance(y, np.ndarray | float | np.floating):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=field.name)
        else:
            assert x == y, field.name


def test_the_default_model_is_the_one_the_history_can_feed():
    rates = aj.History(T, omega=OMEGA)
    assert aj.default_model(rates) == aj.PrincipalModel()
    assert aj.default_model(aj.History(T, q=np.asarray(CLEAN.q))) == aj.TensorModel()
    wheels = aj.History(T, omega=OMEGA, rotor_momentum=(T, np.zeros((len(T), 3))))
    assert aj.default_model(wheels) == aj.TensorModel()


def test_fit_inertia_warns_and_is_the_same_fit():
    history = aj.History(T, omega=OMEGA, sigma=1e-5)
    new = aj.fit(history, aj.PrincipalModel(substeps=2))
    with pytest.warns(DeprecationWarning, match="fit_inertia is deprecated: use attjax.fit"):
        old = aj.fit_inertia(T, OMEGA, sigma=1e-5, substeps=2)
    same_fit(new, old)
    new = aj.fit(aj.History(T, omega=OMEGA), aj.TensorModel(loss=aj.Huber()))
    with pytest.warns(DeprecationWarning):
        old = aj.fit_inertia(T, OMEGA, tensor=True, loss="huber")
    same_fit(new, old)


@pytest.mark.bad_input
@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(gyro_bias=True), r"gyro_bias needs the tensor fit \(tensor=True\)"),
        (dict(loss="huber"), r"loss='huber' needs the tensor fit"),
        (dict(tensor=True, method="adam"), r"the tensor fit does not take method='adam'"),
        (dict(tensor=True, ratios_guess=(0.9, 0.6)), r"does not take ratios_guess"),
        (dict(loss="cauchy", tensor=True), "loss must be 'squared' or 'huber'"),
        (dict(method="bfgs"), "method must be 'lm' or 'adam'"),
        (dict(model="euler"), "model must be 'rk4' or 'exact'"),
    ],
)
def test_fit_inertia_keeps_its_flag_errors(kwargs, message):
    with pytest.warns(DeprecationWarning), pytest.raises(ValueError, match=message):
        aj.fit_inertia(T[:5], OMEGA[:5], **kwargs)
    with pytest.warns(DeprecationWarning), pytest.raises(ValueError, match="omega_obs is missing"):
        aj.fit_inertia(T[:5], None, np.asarray(CLEAN.q[:5]))


def test_a_csv_file_is_read_into_a_history(tmp_path):
    path = tmp_path / "spin.csv"
    wheels = np.tile([0.0, 0.0, 0.01], (len(T), 1))
    rows = np.column_stack([T, OMEGA, np.asarray(CLEAN.q), wheels])
    header = "t,p,q,r,q1,q2,q3,q4,h1,h2,h3"
    path.write_text(header + "\n" + "\n".join(",".join(repr(float(x)) for x in row) for row in rows) + "\n")
    history = aj.read_history(path, sigma=1e-5)
    np.testing.assert_array_equal(history.t, T)
    np.testing.assert_array_equal(history.omega, OMEGA)
    np.testing.assert_array_equal(history.q, np.asarray(CLEAN.q))
    np.testing.assert_array_equal(history.rotor_momentum[1], wheels)
    assert history.torque is None and float(history.sigma) == 1e-5 and history.single
    assert isinstance(aj.default_model(history), aj.TensorModel)
    path.write_text(header + "\n" + ",".join(["0.0"] * 11) + "\n")
    with pytest.raises(aj.HistoryFileError, match="spin.csv: 1 samples; a fit needs at least 10"):
        aj.read_history(path)


def test_an_aem_segment_is_a_history_of_attitudes(tmp_path):
    path = tmp_path / "spin.aem"
    epoch = "2026-12-22T00:00:00"
    aj.write_aem(path, T, np.asarray(CLEAN.q), epoch=epoch, object_name="SAT", object_id="2026-001A")
    segment = aj.read_aem(path).segments[0]
    history = segment.history(sigma_attitude=1e-4)
    np.testing.assert_allclose(history.t, T, rtol=0, atol=1e-6)
    np.testing.assert_allclose(history.q, np.asarray(CLEAN.q), rtol=0, atol=1e-12)
    assert history.omega is None and float(history.sigma_attitude) == 1e-4
    assert aj.default_model(history) == aj.TensorModel()


def test_hubers_threshold_sets_the_weights():
    r = np.array([[[0.5, 2.0, -4.0]]])
    sigma = np.array([1.0])
    np.testing.assert_array_equal(huber_weights(r, sigma), [[[1.0, 1.345 / 2.0, 1.345 / 4.0]]])
    np.testing.assert_array_equal(huber_weights(r, sigma, 3.0), [[[1.0, 1.0, 3.0 / 4.0]]])
