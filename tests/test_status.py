"""No silent NaN: a propagation that goes non-finite or singular says so, eagerly (a warning or an
error naming the first body and sample) and as data under jit, vmap and grad (``Status``)."""

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
from conftest import as_state

INERTIA = aj.Inertia(1.0, 2.0, 2.5)
# Body 0 turns dt |omega| = 6.3 rad per 20 s step, beyond RK4's stability (5.66); body 1 0.45 rad.
OMEGA = np.array([[0.3, 0.02, 0.1], [0.01, 0.0, 0.02]])
STEPS = dict(dt=20.0, n_steps=50)


def first_non_finite(states):
    """Per body, the first saved sample with a non-finite field (-1: none), in numpy."""
    bad = ~np.isfinite(np.asarray(states.omega)).all(-1) | ~np.isfinite(np.asarray(states.q)).all(-1)
    return np.where(bad.any(-1), bad.argmax(-1), -1)


@pytest.fixture(scope="module")
def unstable():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return aj.propagate(as_state(OMEGA, [0, 0, 0, 1.0]), INERTIA, **STEPS)


def test_a_step_beyond_rk4_warns_before_and_a_non_finite_result_after(unstable):
    """The issue's case: dt = 1e6 s on a body spinning at 0.37 rad/s. Nothing is lost: the
    states come back, non-finite from the sample the warning names."""
    state0 = as_state([0.0246, 0.01, 0.37], [0, 0, 0, 1.0])
    with pytest.warns(aj.StepSizeWarning, match=r"dt \* \|omega\| = 3.71e\+05 rad per step .* unstable"):
        with pytest.warns(aj.NonFiniteWarning, match=r"1 of 1 bodies .* from sample (\d+), t = "):
            states = aj.propagate(state0, INERTIA, dt=1e6, n_steps=10).ys
    assert first_non_finite(states) >= 1 and not np.isfinite(states.omega[-1]).any()
    states, status = unstable.ys, unstable.status
    assert status.first_non_finite.tolist() == first_non_finite(states).tolist() == [4, -1]
    assert status.first_singular.tolist() == [-1, -1] and status.ok.tolist() == [False, True]


def test_accurate_steps_and_exact_flows_do_not_warn():
    """Body 1 alone (0.45 rad per step) warns of nothing; neither does the Splitting solver,
    whose free flow is exact, at body 0's long step."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        status = aj.propagate(as_state(OMEGA[1], [0, 0, 0, 1.0]), INERTIA, **STEPS).status
        split = aj.propagate(as_state(OMEGA[0], [0, 0, 0, 1.0]), INERTIA, **STEPS, solver=aj.Splitting()).ys
    assert bool(status.ok) and np.isfinite(split.q).all()
    energy = aj.kinetic_energy(split, INERTIA)
    assert np.abs(energy / energy[0] - 1).max() < 1e-12  # the exact flow keeps it to rounding


def test_andoyer_states_are_checked_through_their_rates():
    """An Andoyer state's rates are at most G over the smallest moment: G = 3 turns 3 rad per step."""
    state0 = aj.AndoyerState(G=3.0, L=1.0, H=0.5, g=0.1, l=0.2, h=0.3)
    with pytest.warns(aj.StepSizeWarning, match=r"dt \* \|omega\| = 3 rad per step .* inaccurate"):
        aj.propagate(state0, INERTIA, dt=1.0, n_steps=2)


def test_status_is_data_under_jit_and_vmap(unstable):
    states, eager = unstable.ys, unstable.status
    run = jax.jit(lambda omega: aj.propagate(as_state(omega, [0, 0, 0, 1.0]), INERTIA, **STEPS))
    traced_run = run(jnp.asarray(OMEGA))
    traced_states, traced = traced_run.ys, traced_run.status
    assert traced.first_non_finite.tolist() == eager.first_non_finite.tolist()
    np.testing.assert_array_equal(traced_states.omega[1], states.omega[1])
    mapped = jax.vmap(lambda omega: run(omega[None]).status.first_non_finite[0])(jnp.asarray(OMEGA))
    assert mapped.tolist() == [4, -1]


def test_status_passes_through_grad_and_float32():
    """A differentiated run still returns its status, and float32 runs go non-finite where
    float64 ones do not only when their range is exceeded (here: the same sample, 4)."""

    def energy(Iz):
        solution = aj.propagate(as_state(OMEGA[1], [0, 0, 0, 1.0]), aj.Inertia(1.0, 2.0, Iz), **STEPS)
        states, status = solution.ys, solution.status  # fmt: skip
        return aj.kinetic_energy(states, aj.Inertia(1.0, 2.0, Iz))[-1], status

    gradient, status = jax.grad(energy, has_aux=True)(2.5)
    assert np.isfinite(gradient) and bool(status.ok)
    omega32 = jnp.asarray(OMEGA, jnp.float32)
    state32 = aj.QuaternionState(omega32, jnp.array([0, 0, 0, 1], jnp.float32))
    inertia32 = aj.Inertia(*(np.float32(x) for x in (1.0, 2.0, 2.5)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        solution = aj.propagate(state32, inertia32, **STEPS)
        states32, status32 = solution.ys, solution.status
    assert states32.q.dtype == jnp.float32
    assert status32.first_non_finite.tolist() == first_non_finite(states32).tolist()
    assert status32.first_non_finite[1] == -1 and 0 < status32.first_non_finite[0] <= 4


def test_check_raise_raises_eagerly_and_inside_jit():
    state0 = as_state(OMEGA, [0, 0, 0, 1.0])
    message = r"1 of 2 bodies have states that are not finite \(first body at index \(0,\), from sample 4"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", aj.StepSizeWarning)
        with pytest.raises(ValueError, match=message):
            aj.propagate(state0, INERTIA, **STEPS, check="raise")
        run = jax.jit(lambda s: aj.propagate(s, INERTIA, **STEPS, check="raise").ys.q)
        with pytest.raises(Exception, match=message):  # jax's JaxRuntimeError, carrying the message
            jax.block_until_ready(run(state0))
        assert np.isfinite(run(as_state(OMEGA[1:], [0, 0, 0, 1.0]))).all()  # a good run passes


def test_a_zxz_singularity_is_one_warning_and_in_the_status():
    """The Euler-angle singularity has its own warning; its NaN states are not warned about again."""
    state0 = aj.EulerState(jnp.array([0.3, 0.0, 0.05]), jnp.array([0.0, 0.2, 0.0]))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        solution = aj.propagate(state0, aj.Inertia(1.0, 0.8, 0.5), dt=0.5, n_steps=40)
        states, status = solution.ys, solution.status
    assert [type(w.message) for w in caught] == [aj.EulerSingularityWarning]
    first = np.argmax(np.isnan(states.angles).any(-1))
    assert int(status.first_singular) == int(status.first_non_finite) == first > 0
    with pytest.raises(ValueError, match=r"1 of 1 bodies passed the ZXZ singularity \(first body, at t = "):
        aj.propagate(state0, aj.Inertia(1.0, 0.8, 0.5), dt=0.5, n_steps=40, check="raise")


def test_bad_check_and_non_finite_exact_times_are_refused():
    with pytest.raises(ValueError, match=r"check must be one of \('warn', 'raise', None\), got 'loud'"):
        aj.propagate(as_state(OMEGA[1], [0, 0, 0, 1.0]), INERTIA, **STEPS, check="loud")
    with pytest.raises(ValueError, match=r"exact's t must be finite, got nan at index \(1,\)"):
        aj.exact(as_state(OMEGA[1], [0, 0, 0, 1.0]), INERTIA, np.array([0.0, np.nan]))
