"""attjax's elliptic routines against scipy.special and mpmath (30 digits), with derivatives."""

import jax
import jax.numpy as jnp
import mpmath as mp
import numpy as np
import pytest
import scipy.special as sp

from attjax import elliptic as E

mp.mp.dps = 30
REL = 1e-13  # the design's accuracy target for these routines


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def test_carlson_forms_match_scipy(rng):
    x, y, z = rng.uniform(0, 3, (3, 3000))
    x[:500] = 0.0  # complete integrals have a zero argument
    p = np.concatenate([rng.uniform(0.01, 3, 2000), 10 ** rng.uniform(0, 6, 1000)])
    np.testing.assert_allclose(E.carlson_rf(x, y, z), sp.elliprf(x, y, z), rtol=REL)
    np.testing.assert_allclose(E.carlson_rd(x, y, z + 0.01), sp.elliprd(x, y, z + 0.01), rtol=REL)
    np.testing.assert_allclose(E.carlson_rj(x, y, z, p), sp.elliprj(x, y, z, p), rtol=REL)


def test_complete_and_incomplete_first_kind(rng):
    m = np.concatenate([rng.uniform(0, 1, 2000), 1 - 10 ** rng.uniform(-14, -1, 500)])
    np.testing.assert_allclose(E.ellipk(m, 1 - m), sp.ellipk(m), rtol=REL)
    m1 = 10 ** rng.uniform(-14, 0, 1000)
    np.testing.assert_allclose(E.ellipk(1 - m1, m1), sp.ellipkm1(m1), rtol=REL)
    phi = rng.uniform(-10, 10, 2500)
    np.testing.assert_allclose(E.ellipf(phi, m, 1 - m), sp.ellipkinc(phi, m), rtol=REL)


def test_third_kind_matches_mpmath(rng):
    count = 80
    n = -(10 ** rng.uniform(-3, 5, count))
    m1 = np.where(rng.uniform(size=count) < 0.5, rng.uniform(0, 1, count), 10 ** rng.uniform(-10, -1, count))
    phi = rng.uniform(-5, 5, count)
    values = np.asarray(E.ellippi_inc(n, phi, 1 - m1, m1))
    # For n <= 0, Pi = F + (n/3) s^3 RJ (+ 2 j Pi(n|m) beyond |phi| = pi/2) is a difference
    # of terms of size |F(phi|m)| >= |Pi|, which nearly cancel for large |n|: rounding is
    # relative to |F|.
    scale = np.abs(np.asarray(E.ellipf(phi, 1 - m1, m1)))
    for k in range(count):
        reference = float(mp.ellippi(n[k], phi[k], 1 - mp.mpf(m1[k])))
        assert abs(values[k] - reference) <= REL * scale[k], (n[k], phi[k], m1[k], values[k], reference)


def test_jacobi_functions_match_scipy(rng):
    u = rng.uniform(-40, 40, 3000)
    m = np.concatenate([rng.uniform(0, 1, 2500), 1 - 10 ** rng.uniform(-9, -1, 500)])
    sn, cn, dn, am = E.ellipj(u, m, 1 - m)
    ref = sp.ellipj(u, m)
    for mine, theirs in zip((sn, cn, dn, am), ref, strict=True):
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=REL * max(1, np.abs(theirs).max()) * 1.5)


def test_jacobi_functions_near_m_1_match_mpmath(rng):
    """scipy's ellipj is poor within 1e-9 of m = 1; mpmath at 30 digits is the reference there."""
    m1, u = 10 ** rng.uniform(-14, -9, 40), rng.uniform(-40, 40, 40)
    mine = np.stack(E.ellipj(u, 1 - m1, m1)[:3], -1)
    ref = [[float(mp.ellipfun(k, u[i], m=1 - mp.mpf(m1[i]))) for k in ("sn", "cn", "dn")] for i in range(40)]
    np.testing.assert_allclose(mine, ref, rtol=0, atol=REL)


def test_amplitude_is_continuous(rng):
    m = rng.uniform(0, 0.999, 50)
    K = sp.ellipk(m)
    u = rng.uniform(-3, 3, 50)
    np.testing.assert_allclose(E.ellipj(u + 2 * K, m)[3], E.ellipj(u, m)[3] + np.pi, rtol=0, atol=1e-13)


def test_derivatives_in_u_and_m():
    sn_u = jax.vmap(jax.grad(lambda u, m: E.ellipj(u, m)[0]))
    u, m = np.linspace(-5, 5, 21), np.linspace(0.0, 0.99, 21)
    sn, cn, dn, _ = E.ellipj(u, m)
    np.testing.assert_allclose(sn_u(u, m), cn * dn, rtol=0, atol=1e-13)

    def am_mp(uu, mm):
        return mp.atan2(mp.ellipfun("sn", uu, m=mm), mp.ellipfun("cn", uu, m=mm))

    grad_m = jax.grad(lambda m: E.ellipj(0.9, m)[3])
    for mm in (0.0, 0.3, 0.9, 1 - 1e-6):
        h = mp.mpf("1e-12")
        x = mp.mpf(mm)
        ref = (
            (am_mp(mp.mpf("0.9"), x + h) - am_mp(mp.mpf("0.9"), x - h)) / (2 * h)
            if mm > 0
            else (am_mp(mp.mpf("0.9"), x + h) - am_mp(mp.mpf("0.9"), x)) / h
        )
        # 30-digit differences against the derivative through the AGM, whose float64 rounding
        # grows as 1 / m1 near m = 1: over 401 adjacent ulps of u it spreads by 3.8e-16 / m1
        # (measured at m1 = 1e-3 to 1e-7), 3.8e-10 at m1 = 1e-6, beyond a flat 1e-10
        np.testing.assert_allclose(grad_m(mm), float(ref), rtol=max(1e-10, 4e-16 / (1 - mm)))
    dK = jax.grad(lambda m: E.ellipk(m))
    for mm in (0.0, 0.5, 0.99):
        ref = float(mp.diff(mp.ellipk, mm)) if mm > 0 else float(mp.pi / 8)
        np.testing.assert_allclose(dK(mm), ref, rtol=1e-12)


def test_derivatives_stay_finite_at_the_edges():
    for m, m1 in ((0.0, 1.0), (1 - 1e-10, 1e-10)):
        grads = jax.grad(
            lambda m, m1: sum(E.ellipj(0.7, m, m1)) + E.ellipf(np.pi / 2, m, m1), argnums=(0, 1)
        )(m, m1)
        assert np.isfinite(grads).all()


def test_derivative_rules_match_mpmath():
    """RF's and Pi(-n | m)'s derivative rules against 30-digit numerical derivatives, across
    regimes: near-axisymmetric (m, n -> 0, with the limit at 0), generic, near the separatrix."""

    def partial(f, args, i):
        """d f / d args[i] to 30 digits (one-sided at 0, the domain's edge)."""
        x = args[i]
        d = mp.diff(lambda v: f(*args[:i], v, *args[i + 1 :]), x, direction=1 if x == 0 else 0)
        return float(d)

    rf_grad = jax.grad(E.carlson_rf, argnums=(0, 1, 2))
    for args in ((0.3, 0.7, 1.2), (0.0, 1e-6, 1.0), (2.0, 1e-3, 5.0)):
        varying = [i for i, x in enumerate(args) if x > 0]  # RF's x-derivative is infinite at x = 0
        got = rf_grad(*args)
        want = [partial(mp.elliprf, args, i) for i in varying]
        np.testing.assert_allclose([got[i] for i in varying], want, rtol=1e-13)

    pi_grad = jax.grad(lambda n, m: E.ellippi_minus(n, m, 1 - m), argnums=(0, 1))
    pi_minus = lambda n, m: mp.ellippi(-n, m)  # noqa: E731
    for args in ((0.3, 0.4), (1e-9, 2e-9), (0.0, 0.3), (0.5, 0.0), (0.0, 0.0), (2.0, 1 - 1e-6)):
        want = [partial(pi_minus, args, i) for i in (0, 1)]
        np.testing.assert_allclose(pi_grad(*args), want, rtol=1e-12)


def test_derivative_rules_equal_differentiating_the_iterations():
    """The rules give what automatic differentiation through the duplication steps gives, in
    both modes, and in float32 to float32's rounding."""
    x, y = np.linspace(0.1, 2.0, 5), np.geomspace(1e-8, 3.0, 5)
    for dtype, rtol in ((np.float64, 1e-12), (np.float32, 2e-5)):
        args = (x.astype(dtype), y.astype(dtype), np.ones(5, dtype))
        got = jax.vmap(jax.grad(E.carlson_rf, argnums=(0, 1, 2)))(*args)
        want = jax.vmap(jax.grad(E._rf.fun, argnums=(0, 1, 2)))(*args)
        assert got[0].dtype == dtype
        np.testing.assert_allclose(got, want, rtol=rtol)
        n, m = x.astype(dtype), (y / 3.5).astype(dtype)
        tangents = (jnp.ones_like(n), -jnp.ones_like(m), jnp.ones_like(m))
        got = jax.jvp(E.ellippi_minus, (n, m, 1 - m), tangents)[1]
        want = jax.jvp(E.ellippi_minus.fun, (n, m, 1 - m), tangents)[1]
        assert got.dtype == dtype
        np.testing.assert_allclose(got, want, rtol=rtol)
    # what exact computes once per body: its linearisation holds no iteration
    constants = lambda n, m, phi: (  # noqa: E731
        E.ellipk(m, 1 - m),
        E.ellippi_minus(n, m, 1 - m),
        E.ellipf(phi, m, 1 - m),
        E.pi_coefficients(n, m, 1 - m)["alpha"],
    )
    linear = jax.linearize(constants, x, y / 3.5, x)[1]
    assert "scan" not in str(jax.make_jaxpr(linear)(x, y, x))


# --- the elementary per-argument forms used by exact -------------------------------------
@jax.jit
def _landen_and_theta(u, n, m, m1):
    """sn, cn, dn and Pi(-n; am u | m) from the per-argument forms (as exact uses them)."""
    K, Pi_c = E.ellipk(m, m1), E.ellippi(-n, m, m1)
    x = jnp.pi * u / (2 * K)
    turns = jnp.round(x / jnp.pi)
    reduced = x - jnp.pi * turns
    sign = jnp.where(turns % 2 == 0, 1.0, -1.0)
    s, c = E.sincos_reduced(reduced)
    sn, cn, dn = E.sncndn_landen(s, c, E.landen_moduli(m1))
    Pi = Pi_c / K * u + E.pi_periodic(s, c, E.pi_coefficients(n, m, m1, K))
    return sign * sn, sign * cn, dn, Pi


def test_sincos_on_the_reduced_range():
    x = np.linspace(-np.pi / 2, np.pi / 2, 100_001)
    s, c = E.sincos_reduced(x)
    np.testing.assert_allclose(s, np.sin(x), rtol=0, atol=2.5 * np.finfo(float).eps)
    np.testing.assert_allclose(c, np.cos(x), rtol=0, atol=2.5 * np.finfo(float).eps)


@pytest.mark.parametrize("m1", [0.9, 0.5, 1e-2, 1e-5])
def test_landen_and_theta_forms_match_carlson_and_agm(rng, m1):
    """Nome q from 7e-3 to 0.44 and characteristics n from 1e-6 to 1e6, on dense arguments:
    a jump in the theta form's principal arguments would show. (Closer to the separatrix,
    mpmath is the reference: test_landen_and_theta_forms_near_the_separatrix.)"""
    m = 1 - m1
    u = np.linspace(-3, 3, 4001) * np.asarray(E.ellipk(m, m1))
    for n in (1e-6, 0.01, 0.3, 3.0, 100.0, 1e6):
        sn, cn, dn, Pi = _landen_and_theta(u, n, m, m1)
        ref_sn, ref_cn, ref_dn, am = E.ellipj(u, m, m1)
        for mine, ref in ((sn, ref_sn), (cn, ref_cn), (dn, ref_dn)):
            np.testing.assert_allclose(mine, ref, rtol=0, atol=REL)
        ref_Pi = E.ellippi_inc(-n, am, m, m1)
        # Carlson's Pi is accurate relative to |F| (test_third_kind_matches_mpmath), but as
        # a reference in u it takes am(u), whose rounding (eps |am|) dPi/dam = 1 / dn
        # magnifies near the separatrix; the theta form works in u and has no such factor.
        bound = REL * np.abs(u).max() + 4 * np.finfo(float).eps * np.abs(am) / np.asarray(ref_dn)
        assert (np.abs(Pi - ref_Pi) <= bound).all(), np.abs(Pi - ref_Pi).max()


@pytest.mark.parametrize("m1", [1e-10, 1e-14, 1e-18])
def test_landen_and_theta_forms_near_the_separatrix(rng, m1):
    """Against mpmath at 30 digits, down to M1_MIN (nome 0.8), where the AGM's amplitude
    is no longer a good enough reference."""
    m = 1 - mp.mpf(m1)
    phi = rng.uniform(-4, 4, 6)
    u = np.array([float(mp.ellipf(p, m)) for p in phi])
    for n in (1e-4, 0.3, 100.0):
        sn, cn, dn, Pi = _landen_and_theta(u, n, 1 - m1, m1)
        ref = [float(mp.ellippi(-n, p, m)) for p in phi]
        np.testing.assert_allclose(Pi, ref, rtol=0, atol=REL * np.abs(u).max())
    jacobi = [[float(mp.ellipfun(k, mp.mpf(x), m=m)) for k in ("sn", "cn", "dn")] for x in u]
    np.testing.assert_allclose(np.stack([sn, cn, dn], -1), jacobi, rtol=0, atol=REL)


def test_theta_form_derivatives():
    """d Pi / du = 1 / (1 + n sn^2); d/dn and d/dm agree with autodiff of Carlson's forms."""
    u, n, m = 1.7, 0.8, 0.6

    def carlson(u, n, m):
        return E.ellippi_inc(-n, E.ellipj(u, m)[3], m)

    theta = lambda u, n, m: _landen_and_theta(u, n, m, 1 - m)[3]  # noqa: E731
    sn = E.ellipj(u, m)[0]
    np.testing.assert_allclose(jax.grad(theta)(u, n, m), 1 / (1 + n * sn * sn), rtol=1e-13)
    for arg in (1, 2):
        np.testing.assert_allclose(jax.grad(theta, arg)(u, n, m), jax.grad(carlson, arg)(u, n, m), rtol=1e-11)
