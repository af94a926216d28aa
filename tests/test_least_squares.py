"""The fits' batched Levenberg-Marquardt (attjax._least_squares)."""

import dataclasses

import jax.numpy as jnp
import numpy as np

from attjax import _least_squares as least_squares


@dataclasses.dataclass(frozen=True)
class Rosenbrock:
    """Rosenbrock's valley per body, ``r = (10 (y - x^2), a - x)``, minimum at ``(a, a^2)``:
    Levenberg-Marquardt rejects some of its steps there."""

    n_t: int = 1

    def residuals(self, theta, a):
        x, y = theta[:, 0], theta[:, 1]
        return jnp.stack([10 * (y - x**2), a - x], 1)

    def mask(self, n_window):
        return jnp.ones((len(n_window), 2))


def test_steps_every_body_rejects_reuse_the_normal_equations(monkeypatch):
    """After a step that every body rejects, ``theta`` is unchanged, and so is its Jacobian:
    the fit skips those evaluations and ends where recomputing them after each step ends,
    bit for bit, at Rosenbrock's minimum."""
    theta, a = np.array([[-3.0, 5.0]]), np.array([1.0])  # 39 steps, 12 of them rejected (measured)
    evaluations = []
    normal_equations = least_squares._normal_equations

    def counted(*args):
        evaluations.append(1)
        return normal_equations(*args)

    monkeypatch.setattr(least_squares, "_normal_equations", counted)
    model, scale, windows = Rosenbrock(), np.ones((1, 2)), [np.ones(1, int)]
    fitted, iterations, converged = least_squares.solve("lm", model, theta, scale, a, windows, 200, 0, 0)
    assert converged.all()
    np.testing.assert_allclose(fitted, np.stack([a, a**2], 1), rtol=1e-10)
    reused = len(evaluations)
    assert reused < iterations.max(), (reused, iterations)

    lm_step = least_squares._lm_step

    def every_step_accepted(*args):  # reported so: the normal equations are computed after each
        theta, lam, cost, done, _ = lm_step(*args)
        return theta, lam, cost, done, jnp.ones(len(theta), bool)

    monkeypatch.setattr(least_squares, "_lm_step", every_step_accepted)
    evaluations.clear()
    again, iterations_again, _ = least_squares.solve("lm", model, theta, scale, a, windows, 200, 0, 0)
    np.testing.assert_array_equal(again, fitted)
    np.testing.assert_array_equal(iterations_again, iterations)
    assert len(evaluations) == iterations.max() > reused
