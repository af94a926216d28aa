"""Multiple shooting's Jacobian: one forward pass per shared parameter and per start parameter of
two segments (``Sparsity``) gives the Jacobian of one pass per parameter."""

import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
from attjax.identification import _identify as identify
from attjax.identification import _telemetry as telemetry
from attjax.identification._least_squares import jacobian
from attjax.solvers._integrate import time_blocks
from conftest import as_state, random_unit_quaternions

J_BODY = np.array([[0.010, 0.001, -0.002], [0.001, 0.020, 0.0015], [-0.002, 0.0015, 0.026]])  # kg m^2


class Captured(Exception):
    """Raised by the captured solve: its model and arguments are all the test needs."""


def captured_segments(monkeypatch, module, run):
    """The segments model, parameters and data of the first multiple-shooting solve of ``run()``."""
    seen = {}

    def capture(solver, model, theta, scale, data, *args, **kwargs):
        seen.update(model=model, theta=jnp.asarray(theta), data=data)
        raise Captured

    monkeypatch.setattr(module, "solve", capture)
    with pytest.raises(Captured):
        run()
    return seen["model"], seen["theta"], seen["data"]


def assert_compressed_jacobian_is_dense(model, theta, data):
    def residuals(th):
        return model.residuals(th, data)

    r, dense = jacobian(residuals, theta)
    r_compressed, compressed = jacobian(residuals, theta, model.sparsity)
    passes = model.sparsity.colors.max() + 1
    assert passes < theta.shape[1] / 2, (passes, theta.shape[1])
    np.testing.assert_array_equal(r_compressed, r)
    # exact in principle (a colour's other columns add exact zeros); rounding allowed
    np.testing.assert_allclose(compressed, dense, rtol=0, atol=1e-13 * np.abs(dense).max())
    assert np.count_nonzero(dense) > 0.5 * np.count_nonzero(compressed)


def test_tensor_segments_jacobian_from_few_passes_equals_the_dense_one(monkeypatch, rng):
    """The tensor fit's segments with a bias and attitudes: two groups of residuals (rates,
    attitudes), two blocks of starts (rates, rotations), 6 segments at uneven times."""
    B = 2
    t = np.cumsum(np.r_[0.0, rng.choice([1.0, 2.0, 3.0], 47)])
    state0 = as_state(np.array([[0.02, 0.03, 0.01], [-0.01, 0.02, 0.03]]), random_unit_quaternions(rng, B))
    truth = aj.propagate(state0, aj.InertiaTensor(J_BODY), dt=0.5, saveat=aj.SaveAt(times=t)).ys
    every, starts, ends, index = time_blocks(t, 0.5)
    model = telemetry.TensorProblem(len(t), 5, True, every, attitude=True)
    omega, q = np.asarray(truth.omega), np.asarray(truth.q)
    weights = np.ones((B, len(t), 3))
    data = telemetry.TensorData(
        omega, 1e5 * weights, (starts, ends), q_ref=q[:, 0], q_obs=q, q_weights=1e4 * weights, index=index
    )
    theta = np.concatenate([telemetry.tensor_to_theta(J_BODY, False), [0.02, 0.03, 0.01], np.zeros(6)])
    theta = np.tile(theta, (B, 1)) + 1e-3 * rng.normal(size=(B, 14))

    def run():
        telemetry.recover(model, theta, np.ones((B, 14)), data, np.ones((2, B)), 16, 10, len(t))

    segments, x, shots = captured_segments(monkeypatch, telemetry, run)
    assert segments.n_segments == 6
    assert_compressed_jacobian_is_dense(segments, x + 1e-4 * rng.normal(size=x.shape), shots)


def test_principal_segments_jacobian_from_few_passes_equals_the_dense_one(monkeypatch, rng):
    """The principal fit's segments, the same ``Segments`` on the principal model (ratios
    shared, each segment's rates its own), 5 segments."""
    B = 2
    t = np.arange(30) * 2.0
    q_ref = np.tile([0.0, 0.0, 0.0, 1.0], (B, 1))
    state0 = as_state(np.array([[0.02, 0.03, 0.01], [-0.01, 0.02, 0.03]]), q_ref)
    omega = np.asarray(aj.exact(state0, aj.Inertia(1.0, 1.5, 2.2), jnp.asarray(t)).omega)
    model, clock = identify.model_and_clock(t, 4, "rk4")
    weights = (np.full(B, 1e4), np.ones(B))
    data = identify.principal_data(q_ref, omega, np.zeros((B, len(t), 4)), weights, clock, False)
    theta = np.concatenate([rng.normal(size=(B, 2)), omega[:, 0]], 1)

    def run():
        telemetry.recover(model, theta, np.ones((B, 5)), data, np.full((1, B), 1e4), 12, 10, len(t))

    segments, x, shots = captured_segments(monkeypatch, telemetry, run)
    assert segments.n_segments == 5 and segments.layout.names == ("u", "omega")
    assert_compressed_jacobian_is_dense(segments, x + 1e-4 * rng.normal(size=x.shape), shots)
