"""Test configuration: float64 on (the library never sets it), shared physical cases."""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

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


# XLA:CPU's own behaviour (the complex-pair carry, which is the identity elsewhere, and compiled
# memory sizes): checked where the backend is a CPU, skipped, with this reason, on any other
cpu_only = pytest.mark.skipif(
    jax.default_backend() != "cpu", reason="checks XLA:CPU's layout or memory, not the physics"
)


def z_band(n, about_mean=False, tail=1e-3):
    """``(low, high)``: the rms of ``n`` standard normal z-scores (with ``about_mean``, their
    standard deviation about their mean, ``np.std``) lies inside with probability ``1 - 2 tail``
    (chi-square quantiles): a calibration's spread check derived from its trial count, (0.78,
    1.22) for the standard deviation of 100 trials, so errors 1.3x too small or large fail it."""
    from scipy.stats import chi2

    dof = n - 1 if about_mean else n
    return tuple(float(np.sqrt(chi2.ppf(p, dof) / n)) for p in (tail, 1 - tail))


@pytest.fixture(autouse=True)
def _program_store_off():
    """Each test starts with attjax's program store off, as a process does: a test that runs a
    command in this process (which turns the store on) leaves it on for no other test."""
    yield
    from attjax.base import _program_store

    _program_store.use_folder(None)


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


def attitude_matrix_np(q):
    """``A(q)`` (inertial to body) of a scalar-last unit quaternion, in numpy (for references)."""
    v, s = q[:3], q[3]
    cross = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return (s * s - v @ v) * np.eye(3) + 2 * np.outer(v, v) - 2 * s * cross


def gravity_gradient_np(r_body, J):
    """``3 mu / |r|^5 r_B x J r_B``, the gravity-gradient torque of the Earth at the position
    ``r_body`` (body components, m), in numpy."""
    return 3 * aj.EARTH_MU / np.linalg.norm(r_body) ** 5 * np.cross(r_body, J @ r_body)


def dop853_reference(state, J, orbit, samples, rotor=None, damping=0.0, torque=None):
    """scipy DOP853 at rtol 2.5e-14 (the torques notes: 1e-14 relative) on Euler's equations,
    ``J w' = tau - w x (J w + h)`` with ``q' = Omega(w) q / 2``, written here in numpy: gravity
    gradient from the position (``gravity_gradient_np``) on ``orbit`` (none if ``None``), a
    constant rotor momentum ``h``, a damping torque ``-damping w`` and any ``torque(t, w, A)``.
    Returns ``(omega, A)`` at ``samples``."""
    J = np.asarray(J, float)
    J_inverse = np.linalg.inv(J)
    h = np.zeros(3) if rotor is None else np.asarray(rotor, float)
    times = np.asarray(samples, float)
    position = None if orbit is None else jax.jit(lambda t: orbit.position(t))  # one dispatch per call

    def f(t, y):
        w, q = y[:3], y[3:]
        A = attitude_matrix_np(q / np.linalg.norm(q))
        tau = -damping * w
        if orbit is not None:
            tau = tau + gravity_gradient_np(A @ np.asarray(position(t)), J)
        if torque is not None:
            tau = tau + torque(t, w, A)
        p, qq, rr = w
        Omega = np.array([[0, rr, -qq, p], [-rr, 0, p, qq], [qq, -p, 0, rr], [-p, -qq, -rr, 0]])
        return np.concatenate([J_inverse @ (tau - np.cross(w, J @ w + h)), 0.5 * Omega @ q])

    y0 = np.concatenate([np.asarray(state.omega), np.asarray(state.q)])
    sol = solve_ivp(f, (0, times[-1]), y0, method="DOP853", t_eval=times, rtol=2.5e-14, atol=1e-18)
    return sol.y[:3].T, np.stack([attitude_matrix_np(q / np.linalg.norm(q)) for q in sol.y[3:].T])


@pytest.fixture(scope="session")
def docs_module():
    """Load a module of the docs site (``docs/NAME.py``, not a package) by its name."""
    import importlib.util
    import pathlib

    def load(name):
        path = pathlib.Path(__file__).parent.parent / "docs" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(f"docs_{name}", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load


def representations_disagree(start, body, torque, dt, n_steps):
    """The largest differences in ``A`` from the quaternion run of ZXZ angles, Andoyer variables
    (through the momentum) and the splitting, each propagated from ``start`` under ``torque``
    for ``n_steps`` of ``dt``, sampled halfway and at the end."""
    kw = dict(dt=dt, n_steps=n_steps, saveat=aj.SaveAt(every=n_steps // 2), torque=torque)
    A = np.asarray(aj.attitude_matrix(aj.propagate(start, body, **kw).ys))
    euler = aj.propagate(aj.to_euler(start), body, **kw).ys
    andoyer = aj.to_quaternion(aj.propagate(aj.to_andoyer(start, body), body, **kw).ys, body)
    split = aj.propagate(start, body, solver=aj.Splitting(), **kw).ys
    return [
        float(np.abs(np.asarray(aj.attitude_matrix(other)) - A).max()) for other in (euler, andoyer, split)
    ]
