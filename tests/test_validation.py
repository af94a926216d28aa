"""Bad input: clear ValueErrors naming field and value, raised eagerly before any tracing."""

import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
import attjax.solvers._integrate
from conftest import as_state

GOOD = dict(omega=(0.0246, 0.01, 0.0), q=(0.0, 0.0, 0.0, 1.0))
SEED = aj.Inertia(0.39499, 0.39499, 0.10307)


@pytest.fixture
def no_tracing(monkeypatch):
    """Fail the test if propagate reaches its jitted core."""

    def traced(*args, **kwargs):
        raise AssertionError("the jitted core was reached")

    monkeypatch.setattr(attjax.solvers._integrate, "_propagate", traced)


@pytest.mark.parametrize(
    "moments, message",
    [
        ((0.0, 1.0, 1.0), r"Inertia.Ix must be positive, got 0.0"),
        ((1.0, -2.0, 1.5), r"Inertia.Iy must be positive, got -2.0"),
        ((1.0, 1.0, np.nan), r"Inertia.Iz must be finite, got nan"),
        ((np.inf, 1.0, 1.0), r"Inertia.Ix must be finite, got inf"),
        ((1.0, 1.0, 2.5), r"triangle inequality Ix \+ Iy >= Iz: Ix=1.0, Iy=1.0, Iz=2.5"),
        ((3.0, 1.0, 1.0), r"triangle inequality Iy \+ Iz >= Ix: Iy=1.0, Iz=1.0, Ix=3.0"),
        ((np.array([1.0, 1.0, 2.5]), 1.0, 1.0), r"Iy \+ Iz >= Ix: Iy=1.0, Iz=1.0, Ix=2.5 at index \(2,\)"),
        ((1.0, np.array([1.0, 2.5, 1.0]), 1.0), r"Iz \+ Ix >= Iy: .* at index \(1,\)"),
    ],
)
def test_non_physical_inertia(moments, message):
    with pytest.raises(ValueError, match=message):
        aj.Inertia(*moments)


@pytest.mark.bad_input
def test_complex_moments_are_refused_at_construction():
    with pytest.raises(ValueError, match=r"Inertia.Ix must be real, got \(1\+1j\)"):
        aj.Inertia(1 + 1j, 1.0, 1.0)


def test_flat_plate_is_allowed():
    aj.Inertia(1.0, 2.0, 3.0)  # Ix + Iy = Iz exactly: a lamina


@pytest.mark.bad_input
def test_inertia_fields_must_broadcast():
    with pytest.raises(ValueError, match="do not broadcast"):
        aj.Inertia(np.ones(2), np.ones(3), 1.0)


@pytest.mark.bad_input
@pytest.mark.parametrize(
    "omega, q, message",
    [
        ((0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1.1), r"unit quaternion .* got \|q\| = 1.1"),
        ((0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1 + 2e-6), r"\|q\| = 1.000002"),
        ((0.0, 0.0, 1.0), [[0, 0, 0, 1.0], [0, 0, 0, 0.5]], r"\|q\| = 0.5 at index \(1,\)"),
        ((0.0, np.nan, 1.0), (0.0, 0.0, 0.0, 1.0), r"QuaternionState.omega must be finite, got nan"),
        (
            (0.0, 1.0),
            (0.0, 0.0, 0.0, 1.0),
            r"QuaternionState.omega must have shape \(\.\.\., 3\), got shape \(2,\)",
        ),
        ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0), r"QuaternionState.q must have shape \(\.\.\., 4\)"),
        (
            np.zeros((2, 3)),
            np.tile([0, 0, 0, 1.0], (3, 1)),
            r"batch shapes do not broadcast .*omega: \(2,\).*q: \(3,\)",
        ),
    ],
)
def test_bad_quaternion_states(omega, q, message):
    with pytest.raises(ValueError, match=message):
        aj.QuaternionState(omega, q)


def test_quaternion_within_tolerance_is_accepted():
    aj.QuaternionState((0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1 + 5e-7))


def test_euler_state_checks():
    with pytest.raises(ValueError, match=r"EulerState.angles must be finite, got inf"):
        aj.EulerState((0.0, 0.0, 1.0), (0.0, np.inf, 0.0))
    with pytest.raises(ValueError, match=r"EulerState.angles must have shape"):
        aj.EulerState((0.0, 0.0, 1.0), (0.0, 1.0))


@pytest.mark.bad_input
@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(dt=0.0, n_steps=10), r"dt must be positive, got dt=0.0"),
        (dict(dt=-1.0, n_steps=10), r"dt must be positive, got dt=-1.0"),
        (dict(dt=np.nan, n_steps=10), r"dt must be finite, got nan"),
        (dict(dt=np.ones(2), n_steps=10), r"dt must be a scalar, got shape \(2,\)"),
        (dict(dt=1.0, n_steps=0), r"n_steps must be at least 1, got n_steps=0"),
        (dict(dt=1.0, n_steps=2.5), r"n_steps must be an integer, got 2.5"),
        (dict(dt=1.0, n_steps=10, saveat=dict(every=0)), r"SaveAt.every must be at least 1"),
        (dict(dt=1.0, n_steps=10, saveat=dict(every=11)), r"must not exceed n_steps, got 11 > n_steps=10"),
        (dict(dt=1.0), r"propagate needs n_steps \(and t0, default 0\), or saveat=SaveAt\(times=...\)"),
        (
            dict(dt=1.0, saveat=dict(times=[0.0, 1.0]), n_steps=10, t0=0.0),
            r"give SaveAt\(times=...\) or n_steps, t0, not both",
        ),
        (
            dict(dt=1.0, saveat=dict(times=[0.0, 2.0, 2.0])),
            r"times must increase, but times\[2\] = 2.0 follows",
        ),
        (dict(dt=1.0, saveat=dict(times=[0.0, np.nan])), r"times must be finite, got nan"),
        (
            dict(dt=1.0, saveat=dict(times=[[0.0, 1.0]])),
            r"times must be a 1-D array of at least 2 times, got shape",
        ),
        (dict(dt=0.0, saveat=dict(times=[0.0, 1.0])), r"dt must be positive, got dt=0.0"),
    ],
)
def test_bad_step_parameters(no_tracing, kwargs, message):
    with pytest.raises(ValueError, match=message):
        if "saveat" in kwargs:
            kwargs = {**kwargs, "saveat": aj.SaveAt(**kwargs["saveat"])}
        aj.propagate(aj.QuaternionState(**GOOD), SEED, **kwargs)


def test_batches_that_do_not_broadcast(no_tracing):
    state = as_state(np.tile(GOOD["omega"], (3, 1)), GOOD["q"])
    inertia = aj.Inertia(0.39499, np.array([0.3, 0.35, 0.38, 0.39]), 0.10307)
    with pytest.raises(ValueError, match=r"do not broadcast \(state0: \(3,\), inertia: \(4,\)\)"):
        aj.propagate(state, inertia, dt=1.0, n_steps=10)


def test_propagate_rechecks_states_built_without_validation(no_tracing):
    bad = jax.tree_util.tree_unflatten(
        jax.tree_util.tree_structure(as_state(**GOOD)), [jnp.zeros(3), jnp.array([0.0, 0, 0, 3.0])]
    )
    with pytest.raises(ValueError, match=r"\|q\| = 3.0"):
        aj.propagate(bad, SEED, dt=1.0, n_steps=10)
    bad_inertia = jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(SEED), [1.0, 1.0, 5.0])
    with pytest.raises(ValueError, match="triangle inequality"):
        aj.propagate(aj.QuaternionState(**GOOD), bad_inertia, dt=1.0, n_steps=10)


def test_wrong_state_type(no_tracing):
    with pytest.raises(TypeError, match=r"expected one of (\w+State, ){2}\w+State; got tuple"):
        aj.propagate((jnp.zeros(3), jnp.zeros(4)), SEED, dt=1.0, n_steps=10)


def test_traced_values_are_not_checked():
    """Validation is eager only: under jit and grad, constructors accept tracers."""

    def final_r(ratio):
        state = aj.QuaternionState(jnp.array(GOOD["omega"]) + ratio * 0, jnp.array(GOOD["q"]))
        traj = aj.propagate(
            state, aj.Inertia(1.0, ratio, 0.26), dt=1.0, n_steps=10, saveat=aj.SaveAt(every=10)
        ).ys
        return traj.omega[-1, 2]

    assert np.isfinite(jax.jit(final_r)(0.95))
    assert np.isfinite(jax.grad(final_r)(0.95))


def test_traced_times_or_step_are_refused():
    """The blocks of a run at given times are laid out from the times and the step."""
    state = aj.QuaternionState(**GOOD)
    with pytest.raises(ValueError, match=r"times must be concrete \(the steps are laid out from them\)"):
        jax.jit(lambda t: aj.propagate(state, SEED, dt=1.0, saveat=aj.SaveAt(times=t)).ys.q)(jnp.arange(3.0))
    with pytest.raises(
        ValueError, match=r"with SaveAt\(times=...\), dt \(the largest step\) must be concrete"
    ):
        jax.jit(lambda dt: aj.propagate(state, SEED, dt=dt, saveat=aj.SaveAt(times=[0.0, 1.0])).ys.q)(1.0)


def test_library_never_enables_x64():
    code = (
        "import jax, jax.numpy as jnp, attjax as aj\n"
        "s = aj.QuaternionState(jnp.array([0.02, 0.01, 0.0]), jnp.array([0.0, 0, 0, 1]))\n"
        "solution = aj.propagate(s, aj.Inertia(1.0, 0.9, 0.3), dt=1.0, n_steps=4)\n"
        "t, tr = solution.ts, solution.ys\n"
        "assert not jax.config.jax_enable_x64\n"
        "assert tr.q.dtype == jnp.float32 and t.dtype == jnp.float32, tr.q.dtype\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr
