"""Andoyer variables: conversions, singular configurations, Hamilton's equations, invariants."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
from attjax import paper
from conftest import as_state, random_unit_quaternions

ROUNDING = 1e-12  # conversions chain a few rotations: rounding, with room


def wrapped(a):
    return np.angle(np.exp(1j * np.asarray(a)))


def assert_same_attitude_and_rates(a, b, inertia):
    np.testing.assert_allclose(aj.attitude_matrix(a), aj.attitude_matrix(b), rtol=0, atol=ROUNDING)
    wa, wb = np.asarray(aj.body_rates(a, inertia)), np.asarray(aj.body_rates(b, inertia))
    np.testing.assert_allclose(wa, wb, rtol=0, atol=ROUNDING * np.abs(wb).max())


def test_round_trips_away_from_the_singularities(rng):
    inertia = aj.Inertia(1.0, 1.3, 1.8)
    quat = as_state(rng.normal(scale=0.02, size=(200, 3)), random_unit_quaternions(rng, 200))
    andoyer = aj.to_andoyer(quat, inertia)
    assert isinstance(andoyer, aj.AndoyerState) and andoyer.G.shape == (200,)
    assert_same_attitude_and_rates(aj.to_quaternion(andoyer, inertia), quat, inertia)
    again = aj.to_andoyer(aj.to_quaternion(andoyer, inertia), inertia)
    for f in ("G", "L", "H"):
        np.testing.assert_allclose(getattr(again, f), getattr(andoyer, f), rtol=ROUNDING)
    for f in ("g", "l", "h"):
        np.testing.assert_allclose(wrapped(getattr(again, f) - getattr(andoyer, f)), 0, atol=ROUNDING)
    euler = aj.to_euler(andoyer, inertia)
    assert_same_attitude_and_rates(euler, quat, inertia)
    assert_same_attitude_and_rates(aj.to_andoyer(euler, inertia), quat, inertia)


BODY = aj.Inertia(1.0, 1.3, 1.8)


def _state_with(J, I, l=0.4, g=-1.1, h=2.0, G=0.05, inertia=BODY):
    """A quaternion state built from Andoyer angles (J, I), to reach the singular configurations."""
    andoyer = aj.AndoyerState(
        jnp.float64(G), G * jnp.cos(J), G * jnp.cos(I), jnp.float64(g), jnp.float64(l), jnp.float64(h)
    )
    return aj.to_quaternion(andoyer, inertia), inertia


@pytest.mark.parametrize("J", [0.0, 1e-9, 0.8, np.pi - 1e-9, np.pi])
@pytest.mark.parametrize("I", [0.0, 1e-9, 1.3, np.pi - 1e-9, np.pi])
def test_singular_configurations_stay_finite_and_keep_attitude_and_rates(J, I):
    quat, inertia = _state_with(J, I)
    andoyer = aj.to_andoyer(quat, inertia)
    assert all(np.isfinite(getattr(andoyer, f)).all() for f in ("G", "L", "H", "g", "l", "h"))
    assert_same_attitude_and_rates(aj.to_quaternion(andoyer, inertia), quat, inertia)


def test_undefined_angles_are_absorbed_by_g():
    quat, inertia = _state_with(0.0, 0.0, l=0.4, g=-1.1, h=2.0)  # only g + l + h is defined
    andoyer = aj.to_andoyer(quat, inertia)
    assert float(andoyer.l) == 0.0
    np.testing.assert_allclose(wrapped(andoyer.g + andoyer.h - (0.4 - 1.1 + 2.0)), 0, atol=ROUNDING)


def test_momentum_frame_gives_the_seeds_zxz_angles():
    """With inertial Z along the momentum (I = 0): phi = g + h, theta = J, psi = l."""
    quat, inertia = _state_with(0.8, 0.0, l=0.4, g=-1.1, h=0.0)
    euler = aj.to_euler(quat)
    andoyer = aj.to_andoyer(quat, inertia)
    np.testing.assert_allclose(euler.angles[1], np.arccos(andoyer.L / andoyer.G), atol=ROUNDING)
    np.testing.assert_allclose(wrapped(euler.angles[2] - andoyer.l), 0, atol=ROUNDING)
    np.testing.assert_allclose(wrapped(euler.angles[0] - andoyer.g - andoyer.h), 0, atol=ROUNDING)


def test_equations_of_motion_are_hamiltons_for_F(rng):
    """eq. 18 against autodiff of eq. 15: g' = dF/dG, l' = dF/dL, h' = dF/dH, L' = -dF/dl, ..."""
    inertia = aj.Inertia(1.0, 0.85, 0.4)
    for _ in range(5):
        G = rng.uniform(0.5, 2.0)
        values = dict(
            G=G,
            L=G * rng.uniform(-1, 1),
            H=G * rng.uniform(-1, 1),
            g=rng.uniform(-3, 3),
            l=rng.uniform(-3, 3),
            h=rng.uniform(-3, 3),
        )
        grads = jax.grad(lambda v: aj.andoyer_hamiltonian(aj.AndoyerState(**v), inertia))(
            {k: jnp.float64(x) for k, x in values.items()}
        )
        rate = aj.andoyer_rhs(aj.AndoyerState(**values), inertia)
        expected = dict(g=grads["G"], l=grads["L"], h=grads["H"], G=-grads["g"], L=-grads["l"], H=-grads["h"])
        for field, value in expected.items():
            np.testing.assert_allclose(getattr(rate, field), value, rtol=1e-13, atol=1e-15, err_msg=field)


def test_hamiltonian_is_the_kinetic_energy(rng):
    inertia = aj.Inertia(1.0, 0.85, 0.4)
    quat = as_state(rng.normal(scale=0.05, size=(100, 3)), random_unit_quaternions(rng, 100))
    F = aj.andoyer_hamiltonian(aj.to_andoyer(quat, inertia), inertia)
    np.testing.assert_allclose(F, aj.kinetic_energy(quat, inertia), rtol=1e-14)


def test_rk4_keeps_G_H_h_constant_and_L_periodic_with_r(seed_asymmetric):
    state0, inertia = paper.seed_case(asymmetric=True)
    andoyer0 = aj.to_andoyer(state0, inertia)
    solution = aj.propagate(andoyer0, inertia, dt=1.0, n_steps=4000)
    t, traj = solution.ts, solution.ys
    for f in ("G", "H", "h"):  # their right-hand sides are zero: RK4 adds exact zeros
        np.testing.assert_array_equal(getattr(traj, f), getattr(traj, f)[0])
    period_L, _ = paper.period_and_amplitude(t, traj.L)
    quat = aj.propagate(state0, inertia, dt=1.0, n_steps=4000).ys
    period_r, _ = paper.period_and_amplitude(t, quat.omega[:, 2])
    # L = Iz r: the same periodic function, sampled at 1 s; the crossing interpolation
    # errs by far less than 1e-6 of the 639 s period.
    np.testing.assert_allclose(period_L, period_r, rtol=1e-6)
    np.testing.assert_allclose(period_L, paper.polhode_period(inertia, state0.omega), rtol=1e-6)
    F = aj.andoyer_hamiltonian(traj, inertia)
    assert np.abs(F / F[0] - 1).max() < 1e-10  # RK4 truncation at dt = 1 s (energy: 2.4e-11)


def test_axisymmetric_closed_form_matches_rk4(seed_axisymmetric, rng):
    quat = as_state([0.0246, 0.01, 0.004], random_unit_quaternions(rng, 1)[0])
    andoyer0 = aj.to_andoyer(quat, seed_axisymmetric)
    solution = aj.propagate(andoyer0, seed_axisymmetric, dt=1.0, n_steps=2000, saveat=aj.SaveAt(every=100))
    t, traj = solution.ts, solution.ys
    closed = aj.axisymmetric_andoyer(andoyer0, seed_axisymmetric, t)
    for f in ("G", "L", "H", "h"):
        np.testing.assert_array_equal(getattr(closed, f), getattr(traj, f))
    # For Ix = Iy the right-hand side of l and g is constant: RK4 integrates it exactly,
    # so RK4 and eqs. 16-17 agree to rounding of t * rate (phi grows to ~130 rad).
    for f in ("g", "l"):
        np.testing.assert_allclose(getattr(closed, f), getattr(traj, f), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(np.diff(closed.g) / np.diff(t), andoyer0.G / seed_axisymmetric.Ix, rtol=1e-12)


@pytest.mark.parametrize(
    "fields, message",
    [
        (dict(G=1.0, L=1.5, H=0.0), r"\|L\| <= G, got L=1.5, G=1.0"),
        (dict(G=1.0, L=0.0, H=-2.0), r"\|H\| <= G, got H=-2.0, G=1.0"),
        (dict(G=0.0, L=0.0, H=0.0), r"G must be positive, got G=0.0"),
        (dict(G=-1.0, L=0.0, H=0.0), r"G must be positive, got G=-1.0"),
        (dict(G=1.0, L=np.nan, H=0.0), r"AndoyerState.L must be finite, got nan"),
        (dict(G=[1.0, 1.0], L=[0.5, 1.2], H=0.0), r"\|L\| <= G, got L=1.2, G=1.0 at index \(1,\)"),
    ],
)
def test_bad_andoyer_states(fields, message):
    with pytest.raises(ValueError, match=message):
        aj.AndoyerState(**fields, g=0.0, l=0.0, h=np.inf if "inf" in message else 0.0)


def test_andoyer_rates_need_the_inertia():
    state = aj.AndoyerState(1.0, 0.5, 0.2, 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="needs the inertia"):
        aj.to_quaternion(state)


def test_axisymmetric_closed_form_is_batched_at_any_time_shape():
    inertia = aj.Inertia(np.array([1.0, 2.0]), np.array([1.0, 2.0]), np.array([0.5, 1.5]))
    state0 = aj.AndoyerState(G=np.array([0.1, 0.2]), L=0.05, H=0.02, g=0.0, l=0.3, h=1.0)
    t = np.linspace(0, 50, 6).reshape(3, 2)
    out = aj.axisymmetric_andoyer(state0, inertia, t)
    assert out.g.shape == out.G.shape == (2, 3, 2)
    one = aj.axisymmetric_andoyer(
        aj.AndoyerState(0.2, 0.05, 0.02, 0.0, 0.3, 1.0), aj.Inertia(2.0, 2.0, 1.5), t
    )
    for f in ("G", "L", "H", "g", "l", "h"):
        np.testing.assert_allclose(getattr(out, f)[1], getattr(one, f), rtol=1e-15)
