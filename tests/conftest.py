"""Test configuration: float64 on (the library never sets it), shared physical cases."""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import attjax as aj  # noqa: E402

# The seed's test case (figures 1-4): kg km^2 and rad/s; only ratios matter.
SEED_IX, SEED_IZ = 0.39499, 0.10307
SEED_OMEGA0 = (0.0246, 0.01, 0.0)
IDENTITY = (0.0, 0.0, 0.0, 1.0)

EPS32 = float(np.finfo(np.float32).eps)


def random_unit_quaternions(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def random_bodies(rng, n):
    """Asymmetric physical bodies: Ix = 1, Iy/Ix in (0.6, 0.95), Iz chosen inside the triangle."""
    Iy = rng.uniform(0.6, 0.95, n)
    Iz = rng.uniform(np.abs(1 - Iy) + 0.05, np.minimum(1 + Iy, 1.0) - 0.02)
    return aj.Inertia(np.ones(n), Iy, Iz)


@pytest.fixture
def rng():
    return np.random.default_rng(20041024)


@pytest.fixture(scope="session")
def seed_axisymmetric():
    return aj.Inertia(SEED_IX, SEED_IX, SEED_IZ)


@pytest.fixture(scope="session")
def seed_asymmetric():
    return aj.Inertia(SEED_IX, 0.95 * SEED_IX, SEED_IZ)


def as_state(omega, q):
    return aj.QuaternionState(jnp.asarray(omega, jnp.float64), jnp.asarray(q, jnp.float64))
