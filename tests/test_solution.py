"""propagate's options and result: SaveAt, Solution, observers of one's own, and the
deprecated forms (save_every=, times=, status=, tuple unpacking), which give the same bits."""

import dataclasses
import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj

INERTIA = aj.Inertia(1.0, 2.0, 2.5)
BODIES = aj.QuaternionState(jnp.array([[0.1, 0.0, 0.2], [0.02, 0.3, 0.01]]), jnp.array([0.0, 0, 0, 1]))


def same(a, b):
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.bad_input
@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({}, "exactly one of every=k, times=ts or final=True, got none"),
        ({"every": 2, "final": True}, "got every, final"),
        ({"every": 0}, "SaveAt.every must be at least 1, got SaveAt.every=0"),
        ({"every": 2.5}, "SaveAt.every must be an integer, got 2.5"),
        ({"times": [0.0, 2.0, 1.0]}, r"times\[2\] = 1.0 follows times\[1\] = 2.0"),
        ({"times": [0.0, np.nan]}, "times"),
        ({"final": 1}, "SaveAt.final must be True or False"),
    ],
)
def test_bad_saveat_is_refused_naming_the_value(kwargs, message):
    with pytest.raises(ValueError, match=message):
        aj.SaveAt(**kwargs)


def test_bad_combinations_are_refused():
    with pytest.raises(ValueError, match="give SaveAt.times=.... or n_steps, not both"):
        aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=10, saveat=aj.SaveAt(times=[0.0, 1.0]))
    with pytest.raises(ValueError, match="needs n_steps"):
        aj.propagate(BODIES, INERTIA, dt=0.1, saveat=aj.SaveAt(every=2))
    with pytest.raises(ValueError, match="must not exceed n_steps, got 20 > n_steps=10"):
        aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=10, saveat=aj.SaveAt(every=20))
    with pytest.raises(TypeError, match="saveat must be an attjax.SaveAt or an attjax.AbstractObserver"):
        aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=10, saveat=5)
    with pytest.raises(ValueError, match="not also the deprecated save_every"):
        aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=10, save_every=2, saveat=aj.SaveAt(every=2))


def test_saveat_every_final_and_times_keep_the_same_states():
    every = aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=55, saveat=aj.SaveAt(every=5))
    assert every.ts.shape == (12,) and every.ys.q.shape == (2, 12, 4) and every.n_steps == 55
    final = aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=55, saveat=aj.SaveAt(final=True))
    np.testing.assert_allclose(final.ts, [5.5], rtol=1e-15)
    assert final.ys.q.shape == (2, 1, 4) and final.n_steps == 55
    same(final.ys, jax.tree_util.tree_map(lambda x: x[:, -1:], every.ys))
    steps = aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=57, saveat=aj.SaveAt(every=5))
    assert steps.n_steps == 55  # the steps after the last saved state are not taken
    times = aj.propagate(BODIES, INERTIA, dt=0.1, saveat=aj.SaveAt(times=np.asarray(every.ts)))
    assert times.n_steps == 55
    np.testing.assert_allclose(times.ys.q, every.ys.q, rtol=0, atol=1e-15)


def test_a_solution_is_a_pytree_under_jit_and_vmap():
    run = jax.jit(lambda s: aj.propagate(s, INERTIA, dt=0.1, n_steps=20, saveat=aj.SaveAt(final=True)))
    solution = run(BODIES)
    assert isinstance(solution, aj.Solution) and solution.ys.q.shape == (2, 1, 4)
    eager = aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=20, saveat=aj.SaveAt(final=True))
    np.testing.assert_allclose(solution.ys.q, eager.ys.q, rtol=0, atol=1e-15)
    assert int(solution.n_steps) == 20 and bool(solution.status.ok.all())
    mapped = jax.vmap(lambda w: aj.propagate(aj.QuaternionState(w, BODIES.q), INERTIA, dt=0.1, n_steps=20))
    assert mapped(BODIES.omega).ys.q.shape == (2, 21, 4)


@pytest.mark.filterwarnings("ignore::attjax.StepSizeWarning", "ignore::attjax.NonFiniteWarning")
def test_the_deprecated_forms_warn_and_give_the_same_bits():
    new = aj.propagate(BODIES, INERTIA, dt=20.0, n_steps=50, saveat=aj.SaveAt(every=5))
    with pytest.warns(DeprecationWarning, match="save_every, status are deprecated"):
        t, states, status = aj.propagate(BODIES, INERTIA, dt=20.0, n_steps=50, save_every=5, status=True)
    same((t, states, status), (new.ts, new.ys, new.status))
    assert status.first_non_finite.tolist() == [-1, 2]  # 6 rad per step: RK4 is unstable there
    with pytest.warns(DeprecationWarning, match="times are deprecated"):
        t, states = aj.propagate(BODIES, INERTIA, dt=20.0, times=np.asarray(new.ts))
    timed = aj.propagate(BODIES, INERTIA, dt=20.0, saveat=aj.SaveAt(times=np.asarray(new.ts)))
    same((t, states), (timed.ts, timed.ys))
    with pytest.warns(DeprecationWarning, match="unpacking propagate's result"):
        t, states = aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=10)
    assert t.shape == (11,) and states.q.shape == (2, 11, 4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=10)  # the Solution itself warns of nothing


@dataclasses.dataclass(frozen=True)
class LargestRate(aj.AbstractObserver):
    every: int = 1

    def init(self, t0, y0, field):
        return jnp.sqrt(sum(w * w for w in y0.omega))

    def update(self, carry, t, h, y, flag, field):
        return jnp.maximum(carry, jnp.sqrt(sum(w * w for w in y.omega))), None

    def finish(self, carry, outputs, y0, y, flag, field):
        return carry


def test_an_observer_of_ones_own_keeps_its_result_and_the_final_status():
    """Its result matches the same reduction of the saved states, to rounding."""
    observed = aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=60, saveat=LargestRate(every=3))
    assert observed.ts is None and observed.ys.shape == (2,) and observed.n_steps == 60
    assert observed.status.first_non_finite.shape == (2,) and bool(observed.status.ok.all())
    saved = aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=60, saveat=aj.SaveAt(every=3)).ys
    np.testing.assert_allclose(observed.ys, np.linalg.norm(saved.omega, axis=-1).max(-1), rtol=1e-15)
    # a body whose steps are unstable: the final state is not finite, and the status says so
    with pytest.warns(aj.NonFiniteWarning):
        fast = aj.QuaternionState(jnp.array([[0.3, 0.02, 0.1], [0.01, 0.0, 0.02]]), jnp.array([0.0, 0, 0, 1]))
        with pytest.warns(aj.StepSizeWarning):
            unstable = aj.propagate(fast, INERTIA, dt=20.0, n_steps=50, saveat=LargestRate())
    assert unstable.status.first_non_finite.tolist() == [0, -1]  # the final state, of body 0


def test_float32_solutions_keep_the_inputs_dtype():
    s32 = jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), BODIES)
    solution = aj.propagate(s32, INERTIA, dt=0.1, n_steps=10, saveat=aj.SaveAt(final=True))
    assert solution.ys.q.dtype == jnp.float32 and solution.ts.dtype == jnp.float32
    f64 = aj.propagate(BODIES, INERTIA, dt=0.1, n_steps=10, saveat=aj.SaveAt(final=True))
    np.testing.assert_allclose(solution.ys.q, f64.ys.q, rtol=0, atol=8 * 10 * np.finfo(np.float32).eps)
