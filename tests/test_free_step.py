"""The splitting's free step (addition theorems, no per-body constants) against ``exact``:
every regime and special case, float64 and float32, the flow property, and its reach."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from attjax.analytic._exact import free_flow
from attjax.dynamics._rotations import quaternion_to_matrix
from attjax.solvers._free_step import DOUBLINGS, W_MAX, free_step, phase
from conftest import random_unit_quaternions

STEPS = (0.05, 0.5, 2.0)  # s: phases from 1e-2 to about 2 rad, all within the series' reach


def bodies(rng, n=600):
    """Sorted moments and rates covering the cases the step must get right: circulation about
    the major and the minor axis, close moment pairs (large characteristic ``n``), the
    separatrix, axisymmetric and spherical bodies, spins about one axis, a flat spin."""
    J = np.sort(rng.uniform(0.5, 2.0, (n, 3)), axis=1)
    J[:, 2] = np.minimum(J[:, 2], J[:, 0] + J[:, 1])
    J[:100, 1] = J[:100, 2] * (1 - 10.0 ** rng.uniform(-6, -1, 100))  # n up to 1e6
    omega = rng.normal(size=(n, 3)) * 0.3
    omega[100:200] = np.c_[1e-4 * rng.normal(size=100), np.full(100, 0.3), 1e-4 * rng.normal(size=100)]
    special = [
        ([1.0, 1.0, 2.0], [0.2, 0.1, 0.3]),  # axisymmetric, oblate
        ([1.0, 2.0, 2.0], [0.2, 0.1, 0.3]),  # axisymmetric, prolate
        ([1.0, 1.0, 1.0], [0.2, 0.1, 0.3]),  # sphere
        ([1.0, 1.5, 2.0], [0.0, 0.0, 0.3]),  # spin about the major axis
        ([1.0, 1.5, 2.0], [0.0, 0.3, 0.0]),  # about the intermediate axis (an equilibrium)
        ([1.0, 1.5, 2.0], [0.3, 0.0, 0.0]),  # about the minor axis
        ([1.0, 1.0, 2.0], [0.2, 0.1, 0.0]),  # flat spin in the equal-moment plane
    ]
    for i, (moments, rates) in enumerate(special):
        J[n - 1 - i], omega[n - 1 - i] = moments, rates
    return J, omega, random_unit_quaternions(rng, n)


@jax.jit
def step(omega, q, J, h):
    components = lambda x: tuple(x[:, i] for i in range(x.shape[1]))  # noqa: E731
    omega, q = free_step(components(omega), components(q), components(J), h)
    return jnp.stack(omega, -1), jnp.stack(q, -1)


def errors(omega, q, omega_ref, q_ref):
    """Rate error relative to each body's rate, and attitude matrix error, per body."""
    rate = np.linalg.norm(omega_ref, axis=1)
    A, A_ref = quaternion_to_matrix(jnp.asarray(q)), quaternion_to_matrix(jnp.asarray(q_ref))
    return np.abs(omega - omega_ref).max(1) / rate, np.abs(A - A_ref).max((1, 2))


@pytest.mark.parametrize("dtype", [jnp.float64, jnp.float32])
def test_free_step_equals_exact(rng, dtype):
    """Each step equals ``exact``'s map (float64) to rounding: measured 1.3e-15 in the rates and
    1.9e-15 in ``A`` (9 eps) over these bodies, 7.4e-7 (6 eps) in float32. The bound is 64 eps,
    the rounding of the six doublings' and the attitude's few hundred operations; and the
    quaternion keeps the sign nearer the one it started from."""
    J, omega, q = bodies(rng)
    eps = float(jnp.finfo(dtype).eps)
    for h in STEPS:
        omega_h, q_h = step(*(jnp.asarray(x, dtype) for x in (omega, q, J, h)))
        assert omega_h.dtype == dtype
        omega_ref, q_ref = free_flow(jnp.asarray(omega), jnp.asarray(q), jnp.asarray(J), jnp.asarray(h))
        omega_h, q_h = np.asarray(omega_h, float), np.asarray(q_h, float)
        rate_error, attitude_error = errors(omega_h, q_h, omega_ref, q_ref)
        assert rate_error.max() < 64 * eps, (h, np.argmax(rate_error))
        assert attitude_error.max() < 64 * eps, (h, np.argmax(attitude_error))
        assert np.all(np.sum(q_h * q, axis=1) > 0)


def test_steps_compose_into_the_flow(rng):
    """The flow property: 40 steps of 0.5 s equal the exact map over 20 s (several turns,
    regime changes excluded by the free motion itself). Rounding adds up over the steps, as
    a random walk: measured 1.6e-14 in the rates and 2.9e-14 in ``A``; the bound is
    40 x 64 eps / sqrt(40)."""
    J, omega, q = bodies(rng, 300)
    omega_h, q_h = jnp.asarray(omega), jnp.asarray(q)
    for _ in range(40):
        omega_h, q_h = step(omega_h, q_h, jnp.asarray(J), 0.5)
    omega_ref, q_ref = free_flow(jnp.asarray(omega), jnp.asarray(q), jnp.asarray(J), jnp.asarray(20.0))
    rate_error, attitude_error = errors(np.asarray(omega_h), np.asarray(q_h), omega_ref, q_ref)
    bound = np.sqrt(40) * 64 * np.finfo(float).eps
    assert rate_error.max() < bound and attitude_error.max() < bound


def test_reach_of_the_series():
    """A step whose phase is beyond ``2^N W_MAX`` is flagged (the splitting then takes
    ``exact``'s map); the flag is the whole batch's."""
    J = tuple(jnp.array([x]) for x in (1.0, 1.5, 2.0))
    omega = tuple(jnp.array([x]) for x in (0.2, 0.1, 0.3))
    reach = W_MAX * 2**DOUBLINGS
    assert bool(phase(omega, J, 0.1)[1])
    assert not bool(phase(omega, J, 100.0 * reach)[1])


def test_doublings_follow_the_phase(rng):
    """The series is doubled as often as the batch's largest phase needs, from none to
    ``DOUBLINGS``; every count equals ``exact``'s map to rounding (the bound of
    test_free_step_equals_exact)."""
    J, omega, q = bodies(rng)
    components = lambda x: tuple(jnp.asarray(x[:, i]) for i in range(x.shape[1]))  # noqa: E731
    doublings = lambda h: int(phase(components(omega), components(J), h)[0][-1])  # noqa: E731
    at_one_second = doublings(1.0)
    counts = set()
    for count in range(DOUBLINGS + 1):
        h = 2.0 ** (count - at_one_second)  # twice the step, one doubling more
        counts.add(doublings(h))
        omega_h, q_h = step(*(jnp.asarray(x) for x in (omega, q, J, h)))
        omega_ref, q_ref = free_flow(jnp.asarray(omega), jnp.asarray(q), jnp.asarray(J), jnp.asarray(h))
        rate_error, attitude_error = errors(np.asarray(omega_h), np.asarray(q_h), omega_ref, q_ref)
        assert max(rate_error.max(), attitude_error.max()) < 64 * np.finfo(float).eps, count
    assert counts == set(range(DOUBLINGS + 1))
