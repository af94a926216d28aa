"""Elliptic integrals and Jacobi elliptic functions in JAX (which has none).

Carlson's symmetric forms ``RF``, ``RD``, ``RJ`` by duplication with a fixed number of
steps, the Legendre forms built on them, and ``sn, cn, dn, am`` by the AGM (descending
Landen). Loops are ``lax.scan`` with fixed trip counts (never ``while_loop``), so forward-
and reverse-mode derivatives work and compilation stays fast (Python-unrolled loops took
XLA minutes to compile once differentiated), and every routine takes the complementary
parameter ``m1 = 1 - m`` explicitly, which keeps full accuracy near ``m -> 1`` (the
separatrix of torque-free motion).
Iteration counts were checked against scipy.special in float64 (tests/test_elliptic.py).

References: B. C. Carlson, "Numerical computation of real or complex elliptic integrals",
Numer. Algorithms 10 (1995); DLMF 19.25 (Legendre forms from Carlson's) and 22.20 (AGM).
"""

import jax
import jax.numpy as jnp

from ._numerics import safe_sqrt

RF_STEPS = 10
RJ_STEPS = 16
AGM_STEPS = 8


def _as_arrays(*values):
    dtype = jnp.result_type(*values, float)
    return jnp.broadcast_arrays(*(jnp.asarray(v, dtype) for v in values))


def _duplicate(*args):
    x, y, z = args[:3]
    sx, sy, sz = safe_sqrt(x), safe_sqrt(y), safe_sqrt(z)
    lam = sx * (sy + sz) + sy * sz
    return tuple((v + lam) / 4 for v in args), lam, (sx, sy, sz)


def carlson_rf(x, y, z):
    """``RF(x, y, z) = (1/2) int_0^inf dt / sqrt((t+x)(t+y)(t+z))``; ``x, y, z >= 0``, at most one zero."""
    x, y, z = _as_arrays(x, y, z)
    (x, y, z), _ = jax.lax.scan(lambda c, _: (_duplicate(*c)[0], None), (x, y, z), None, length=RF_STEPS)
    a = (x + y + z) / 3
    X, Y = 1 - x / a, 1 - y / a
    Z = -(X + Y)
    e2, e3 = X * Y - Z * Z, X * Y * Z
    return (1 - e2 / 10 + e3 / 14 + e2 * e2 / 24 - 3 * e2 * e3 / 44) / jnp.sqrt(a)


def carlson_rd(x, y, z):
    """``RD(x, y, z) = RJ(x, y, z, z)``, for ``x, y >= 0`` (at most one zero) and ``z > 0``."""
    x, y, z = _as_arrays(x, y, z)

    def step(carry, _):
        (x, y, z), total, scale = carry
        args, lam, (_, _, sz) = _duplicate(x, y, z)
        return (args, total + scale / (sz * (z + lam)), scale / 4), None

    ((x, y, z), total, scale), _ = jax.lax.scan(
        step, ((x, y, z), jnp.zeros_like(x), jnp.ones_like(x)), None, length=RF_STEPS
    )
    a = (x + y + 3 * z) / 5
    X, Y = 1 - x / a, 1 - y / a
    Z = -(X + Y) / 3
    ea, eb = X * Y, Z * Z
    ec, ed = ea - eb, ea - 6 * eb
    ee = ed + 2 * ec
    series = (
        1
        + ed * (-3 / 14 + 9 / 88 * ed - 9 / 52 * Z * ee)
        + Z * (ee / 6 + Z * (-9 / 22 * ec + 3 / 26 * Z * ea))
    )
    return 3 * total + scale * series / (a * jnp.sqrt(a))


def _rc_one(e):
    """``RC(1, 1 + e) = atan(sqrt e) / sqrt e`` (``atanh`` for ``e < 0``), with a series near 0."""
    small = jnp.abs(e) < 1e-3
    positive = e > 0
    # double wheres: each branch only sees arguments where it is finite and differentiable
    up = jnp.sqrt(jnp.where(positive & ~small, e, 1.0))
    down = jnp.sqrt(jnp.where(~positive & ~small, -e, 0.25))  # e > -1 always, so down < 1
    exact = jnp.where(positive, jnp.arctan(up) / up, jnp.arctanh(down) / down)
    series = 1 - e / 3 + e**2 / 5 - e**3 / 7 + e**4 / 9 - e**5 / 11
    return jnp.where(small, series, exact)


def carlson_rj(x, y, z, p):
    """``RJ(x, y, z, p) = (3/2) int_0^inf dt / ((t+p) sqrt((t+x)(t+y)(t+z)))`` for ``p > 0``."""
    x, y, z, p = _as_arrays(x, y, z, p)

    def step(carry, _):
        (x, y, z, p), total, scale = carry
        args, lam, (sx, sy, sz) = _duplicate(x, y, z, p)
        alpha = (p * (sx + sy + sz) + sx * sy * sz) ** 2
        beta = p * (p + lam) ** 2
        return (args, total + scale * _rc_one((beta - alpha) / alpha) / jnp.sqrt(alpha), scale / 4), None

    ((x, y, z, p), total, scale), _ = jax.lax.scan(
        step, ((x, y, z, p), jnp.zeros_like(x), jnp.ones_like(x)), None, length=RJ_STEPS
    )
    a = (x + y + z + 2 * p) / 5
    X, Y, Z, P = 1 - x / a, 1 - y / a, 1 - z / a, 1 - p / a
    ea = X * (Y + Z) + Y * Z
    eb, ec = X * Y * Z, P * P
    ed = ea - 3 * ec
    ee = eb + 2 * P * (ea - ec)
    series = (
        1
        + ed * (-3 / 14 + 9 / 88 * ed - 9 / 52 * ee)
        + eb * (1 / 6 + P * (-6 / 22 + P * 3 / 26))
        + P * ea * (1 / 3 - P * 3 / 22)
        - P * ec / 3
    )
    return 3 * total + scale * series / (a * jnp.sqrt(a))


def ellipk(m, m1=None):
    """Complete integral of the first kind ``K(m) = RF(0, 1 - m, 1)``; pass ``m1 = 1 - m`` near 1."""
    m1 = 1 - jnp.asarray(m) if m1 is None else m1
    return carlson_rf(0.0, m1, 1.0)


def ellippi(n, m, m1=None):
    """Complete integral of the third kind ``Pi(n | m)``, for ``n < 1``."""
    m1 = 1 - jnp.asarray(m) if m1 is None else m1
    return carlson_rf(0.0, m1, 1.0) + n / 3 * carlson_rj(0.0, m1, 1.0, 1 - n)


def legendre_f_pi(phi, n, m, m1, K=None, Pi_complete=None):
    """``(F(phi|m), Pi(n; phi|m))`` together, sharing their ``RF``; any real ``phi``, ``n < 1``.

    ``K`` and ``Pi_complete`` (the complete integrals) may be passed in when they are known,
    e.g. computed once per body for many amplitudes.
    """
    return _legendre(phi, m, m1, n, K, Pi_complete)


def _legendre(phi, m, m1, n=None, K=None, Pi_complete=None):
    """``F(phi|m)`` (and ``Pi(n; phi|m)`` when ``n`` is given) for any real ``phi``."""
    K = ellipk(m, m1) if K is None else K
    if n is not None and Pi_complete is None:
        Pi_complete = ellippi(n, m, m1)
    phi, m, m1 = _as_arrays(phi, m, m1)
    j = jnp.round(phi / jnp.pi)
    reduced = phi - j * jnp.pi  # in [-pi/2, pi/2]
    s, c = jnp.sin(reduced), jnp.cos(reduced)
    c2 = c * c
    d2 = c2 + m1 * s * s  # 1 - m s^2 without cancellation
    rf = carlson_rf(c2, d2, 1.0)
    F = s * rf + 2 * j * K
    if n is None:
        return F
    Pi = s * rf + n / 3 * s**3 * carlson_rj(c2, d2, 1.0, 1 - n * s * s) + 2 * j * Pi_complete
    return F, Pi


def ellipf(phi, m, m1=None):
    """Incomplete integral of the first kind ``F(phi|m)``, any real amplitude ``phi``."""
    return _legendre(phi, m, 1 - jnp.asarray(m) if m1 is None else m1)


def ellippi_inc(n, phi, m, m1=None):
    """Incomplete integral of the third kind ``Pi(n; phi|m)``.

    ``Pi = int_0^phi dt / ((1 - n sin^2 t) sqrt(1 - m sin^2 t))``, any real amplitude,
    ``n < 1`` (attjax uses ``n <= 0``, with no principal value).
    """
    return _legendre(phi, m, 1 - jnp.asarray(m) if m1 is None else m1, n)[1]


def ellipj(u, m, m1=None, K=None):
    """Jacobi elliptic functions ``(sn, cn, dn, am)`` of ``u`` and parameter ``m`` in ``[0, 1)``.

    ``am`` is continuous in ``u`` (``am(u + 2K) = am(u) + pi``). Pass ``m1 = 1 - m`` near
    ``m = 1``: accuracy then holds down to ``m1 ~ 1e-10`` and beyond. ``K(m)`` may be passed
    in when known.

    >>> [round(float(x), 12) for x in ellipj(0.7, 0.0)]
    [0.644217687238, 0.764842187284, 1.0, 0.7]
    """
    m1 = 1 - jnp.asarray(m) if m1 is None else m1
    K = ellipk(m, m1) if K is None else K
    u, m, m1 = _as_arrays(u, m, m1)
    j = jnp.round(u / (2 * K))
    reduced = u - 2 * K * j  # in [-K, K], where am is in [-pi/2, pi/2]

    def mean(carry, _):
        a, b = carry
        a, b, c = (a + b) / 2, jnp.sqrt(a * b), (a - b) / 2
        return (a, b), c / a

    (a, _), ratios = jax.lax.scan(mean, (jnp.ones_like(m), jnp.sqrt(m1)), None, length=AGM_STEPS)

    def descend(phi, ratio):
        return (phi + jnp.arcsin(ratio * jnp.sin(phi))) / 2, None

    phi, _ = jax.lax.scan(descend, 2.0**AGM_STEPS * a * reduced, ratios, reverse=True)
    am = phi + j * jnp.pi
    sn, cn = jnp.sin(am), jnp.cos(am)
    return sn, cn, jnp.sqrt(m1 + m * cn * cn), am
