"""The elementwise helpers: the vectorised ``arccos`` against numpy's, to the last bit that
its method (fdlibm's, under 1 ulp) promises, in float64 and float32, with its derivative."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from attjax.base._numerics import arccos

EDGES = [
    -1.0,
    -1 + 2**-52,
    -0.5,
    -0.5 + 2**-53,
    -(2.0**-30),
    0.0,
    2.0**-1074,
    0.25,
    0.5 - 2**-54,
    0.5,
    1 - 2**-53,
    1.0,
]


def test_arccos_is_within_one_ulp_of_numpy_in_float64(rng):
    x = np.concatenate([rng.uniform(-1, 1, 100_000), 1 - rng.uniform(0, 1e-6, 1000), EDGES])
    got, want = np.asarray(jax.jit(arccos)(jnp.asarray(x))), np.arccos(x)
    assert got.dtype == np.float64
    assert np.max(np.abs(got - want) / np.spacing(want)) <= 1
    assert got[x == 1.0] == 0.0 and got[x == -1.0] == np.pi


def test_arccos_in_float32_is_as_close_to_the_exact_value_as_jax_arccos(rng):
    x = np.concatenate([rng.uniform(-1, 1, 100_000), EDGES]).astype(np.float32)
    got = np.asarray(jax.jit(arccos)(jnp.asarray(x)))
    assert got.dtype == np.float32
    exact = np.arccos(x.astype(np.float64))
    ulps = lambda y: np.max(np.abs(y - exact) / np.spacing(exact.astype(np.float32)))  # noqa: E731
    # float32 arithmetic on the float64 method: measured 1.22 ulp, jnp.arccos's 1.72
    assert ulps(got) <= 1.5 and ulps(got) <= ulps(np.asarray(jnp.arccos(jnp.asarray(x))))


def test_arccos_outside_its_domain_is_nan():
    x = jnp.array([-1.0000001, 1.0000001, 2.0, -np.inf, np.inf, np.nan])
    assert np.isnan(np.asarray(arccos(x))).all()


@pytest.mark.parametrize("x", [-0.9, -0.3, 0.0, 0.2, 0.7, 0.999])
def test_arccos_derivative_is_minus_one_over_the_sine(x):
    derivative = float(jax.grad(arccos)(x))
    assert derivative == pytest.approx(-1 / np.sqrt(1 - x * x), rel=1e-15)
    above, below = x + 1e-6 * (1 - abs(x)), x - 1e-6 * (1 - abs(x))
    central = (np.arccos(above) - np.arccos(below)) / (above - below)  # error O(step^2)
    assert derivative == pytest.approx(central, rel=1e-8)
