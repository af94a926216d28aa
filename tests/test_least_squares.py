"""The fits' batched Levenberg-Marquardt (attjax.identification._least_squares)."""

import dataclasses
import typing

import jax.numpy as jnp
import numpy as np

from attjax import LevenbergMarquardt
from attjax.identification import _least_squares as least_squares


@dataclasses.dataclass(frozen=True)
class Rosenbrock:
    """Rosenbrock's valley per body, ``r = (c (y - x^2), a - x)`` (``data = (a, c)``), minimum at
    ``(a, a^2)``: Levenberg-Marquardt rejects some of its steps there (``c = 10``), and creeps
    along the narrower valley of ``c = 100``."""

    n_t: int = 1

    def residuals(self, theta, data):
        a, c = data
        x, y = theta[:, 0], theta[:, 1]
        return jnp.stack([c * (y - x**2), a - x], 1)

    def mask(self, n_window):
        return jnp.ones((len(n_window), 2))


def test_steps_every_body_rejects_reuse_the_normal_equations(monkeypatch):
    """After a step that every body rejects, ``theta`` is unchanged, and so is its Jacobian:
    the fit skips those evaluations and ends where recomputing them after each step ends,
    bit for bit, at Rosenbrock's minimum."""
    theta, a = np.array([[-3.0, 5.0]]), np.array([1.0])  # 39 steps, 12 of them rejected (measured)
    data = (a, np.array([10.0]))
    evaluations = []
    normal_equations = least_squares._normal_equations

    def counted(*args):
        evaluations.append(1)
        return normal_equations(*args)

    monkeypatch.setattr(least_squares, "_normal_equations", counted)
    model, scale, windows = Rosenbrock(), np.ones((1, 2)), [np.ones(1, int)]
    fitted, iterations, converged = least_squares.solve(
        LevenbergMarquardt(200), model, theta, scale, data, windows
    )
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
    again, iterations_again, _ = least_squares.solve(
        LevenbergMarquardt(200), model, theta, scale, data, windows
    )
    np.testing.assert_array_equal(again, fitted)
    np.testing.assert_array_equal(iterations_again, iterations)
    assert len(evaluations) == iterations.max() > reused


def test_a_fit_too_slow_to_explain_the_data_in_its_budget_stops_early():
    """Given the noise, a body whose cost falls too slowly to reach it within the iterations left
    (along the valley of c = 100, 50 allowed) stops after 12, not converged, where it used to creep
    through all 50; the body beside it (c = 10) is fitted bit for bit as before. With the budget
    to get there (250), the same creep goes on to the minimum."""
    theta, scale, windows = np.array([[-3.0, 5.0]] * 2), np.ones((2, 2)), [np.ones(2, int)]
    data, noise = (np.ones(2), np.array([10.0, 100.0])), np.full(2, 1e-3)

    def fit(limit, noise=None):
        return least_squares.solve(
            LevenbergMarquardt(limit), Rosenbrock(), theta, scale, data, windows, noise
        )

    creeping, iterations, converged = fit(50)
    np.testing.assert_array_equal(iterations, (39, 50))
    np.testing.assert_array_equal(converged, (True, False))
    stopped, iterations, converged = fit(50, noise)
    np.testing.assert_array_equal(iterations, (39, 12))  # 2 past the first full window (measured)
    np.testing.assert_array_equal(converged, (True, False))
    np.testing.assert_array_equal(stopped[0], creeping[0])
    np.testing.assert_allclose(stopped[0], (1.0, 1.0), rtol=1e-10)
    reached, iterations, converged = fit(250, noise)
    assert converged.all() and iterations[1] > 200, iterations
    np.testing.assert_allclose(reached, 1.0, rtol=1e-10)


class MirroredRosenbrock(Rosenbrock):
    """Rosenbrock's residuals negated: another model (compiled apart) with the same steps."""

    def residuals(self, theta, data):
        return -super().residuals(theta, data)


def test_a_model_is_compiled_into_its_residuals_and_normal_equations_and_the_steps_rest_is_shared():
    """A fit compiles two programs of its model: its residuals (run by the cost and by every
    trial step) and its normal equations. The step's linear algebra and its verdict depend on
    the shapes alone, so a second model of the same shapes compiles none of them again, and
    Rosenbrock's negated residuals (the same normal equations) take the same steps, bit for bit."""
    theta, scale, windows = np.array([[-3.0, 5.0]]), np.ones((1, 2)), [np.ones(1, int)]
    data = (np.ones(1), np.array([10.0]))
    first = least_squares.solve(LevenbergMarquardt(200), Rosenbrock(), theta, scale, data, windows)
    of_the_model = (least_squares.residuals, least_squares._normal_equations)
    shared = (least_squares._lm_trial, least_squares._lm_verdict, least_squares._cost)
    before = [f._cache_size() for f in of_the_model + shared]
    second = least_squares.solve(LevenbergMarquardt(200), MirroredRosenbrock(), theta, scale, data, windows)
    after = [f._cache_size() for f in of_the_model + shared]
    assert np.subtract(after, before).tolist() == [1, 1, 0, 0, 0]
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)


class Valleys(typing.NamedTuple):
    """Rosenbrock's data per body, ``take``-able: the bodies of a compacted batch take theirs."""

    a: np.ndarray
    c: np.ndarray

    def take(self, rows):
        return Valleys(self.a[rows], self.c[rows])


def test_bodies_still_iterating_leave_the_finished_ones_behind(monkeypatch):
    """40 Rosenbrock valleys, a few narrow ones (c = 100: hundreds of steps) among quick ones
    (c = 1): with ``compact`` the late iterations run on 8 bodies, not 40, and every body ends
    where it ends alone in the whole batch, to rounding, in as many iterations."""
    rng = np.random.default_rng(4)
    B = 40
    narrow = np.zeros(B, bool)
    narrow[[3, 17, 30]] = True
    data = Valleys(rng.uniform(0.5, 1.5, B), np.where(narrow, 100.0, 1.0))
    theta = np.stack([rng.uniform(-2, -1, B), rng.uniform(1, 3, B)], 1)
    model, scale, windows = Rosenbrock(), np.ones((B, 2)), [np.ones(B, int)]
    sizes = []
    normal_equations = least_squares._normal_equations

    def sized(model, theta, data, n_window):
        sizes.append(len(theta))
        return normal_equations(model, theta, data, n_window)

    monkeypatch.setattr(least_squares, "_normal_equations", sized)
    whole = least_squares.solve(LevenbergMarquardt(500), model, theta, scale, data, windows)
    assert set(sizes) == {B}
    sizes.clear()
    compacted = least_squares.solve(LevenbergMarquardt(500), model, theta, scale, data, windows, compact=True)
    assert sizes[0] == B and sizes[-1] == least_squares.MIN_COMPACT and sorted(set(sizes)) == [8, B]
    assert whole[2].all() and compacted[2].all()
    np.testing.assert_array_equal(compacted[1], whole[1])  # the iterations, body by body
    assert whole[1][narrow].min() > 2 * whole[1][~narrow].max()  # 76-157 iterations against 22-31
    np.testing.assert_allclose(compacted[0], whole[0], rtol=1e-14, atol=0)
    minimum = np.stack([data.a, data.a**2], 1)
    np.testing.assert_allclose(whole[0][~narrow], minimum[~narrow], rtol=1e-9)
