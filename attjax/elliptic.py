"""Elliptic integrals and Jacobi elliptic functions in JAX (which has none).

Carlson's symmetric forms ``RF``, ``RD``, ``RJ`` by duplication with a fixed number of
steps, the Legendre forms built on them, and ``sn, cn, dn, am`` by the AGM (descending
Landen). Loops are ``lax.scan`` with fixed trip counts (never ``while_loop``), so forward-
and reverse-mode derivatives work and compilation stays fast (Python-unrolled loops took
XLA minutes to compile once differentiated), and every routine takes the complementary
parameter ``m1 = 1 - m`` explicitly, which keeps full accuracy near ``m -> 1`` (the
separatrix of torque-free motion).
Iteration counts were checked against scipy.special in float64 (tests/test_elliptic.py).

For many arguments of one parameter, the per-argument forms at the end of this module
need no iteration at all: ``sncndn_landen`` (Gauss's transformation, DLMF 22.7) and
``pi_periodic`` (Jacobi's theta form of the third kind), with their constants computed
once per parameter; ``exact`` evaluates torque-free motion with them. They and the other
building blocks are importable, but the documented API is ``__all__``.

References: B. C. Carlson, "Numerical computation of real or complex elliptic integrals",
Numer. Algorithms 10 (1995); DLMF 19.25 (Legendre forms from Carlson's) and 22.20 (AGM);
Whittaker & Watson, "A Course of Modern Analysis", 22.74 (the third kind in theta functions).
"""

import jax
import jax.numpy as jnp
from jax.custom_derivatives import SymbolicZero

from .base._numerics import safe_sqrt

__all__ = [
    "carlson_rd",
    "carlson_rf",
    "carlson_rj",
    "ellipf",
    "ellipj",
    "ellipk",
    "ellippi",
    "ellippi_inc",
    "ellippi_minus",
]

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
    """Carlson's symmetric integral ``RF(x, y, z) = (1/2) int_0^inf dt / sqrt((t+x)(t+y)(t+z))``.

    By duplication with a fixed trip count. Differentiable by its known partials,
    ``d RF / dx = -RD(y, z, x) / 6`` (DLMF 19.18.1, by symmetry), not through the duplication.

    Arguments:
        x, y, z: ``>= 0``, at most one of them zero; arrays broadcasting together.

    Returns:
        ``RF``, of the broadcast shape.

    >>> round(float(carlson_rf(1.0, 2.0, 3.0)), 14)
    0.72694593546891
    """
    return _rf(*_as_arrays(x, y, z))


@jax.custom_jvp
def _rf(x, y, z):
    (x, y, z), _ = jax.lax.scan(lambda c, _: (_duplicate(*c)[0], None), (x, y, z), None, length=RF_STEPS)
    a = (x + y + z) / 3
    X, Y = 1 - x / a, 1 - y / a
    Z = -(X + Y)
    e2, e3 = X * Y - Z * Z, X * Y * Z
    return (1 - e2 / 10 + e3 / 14 + e2 * e2 / 24 - 3 * e2 * e3 / 44) / jnp.sqrt(a)


def _rf_jvp(primals, tangents):
    x, y, z = primals
    tangent = jnp.zeros_like(x)
    # only arguments that vary: a constant zero argument would give RD(., ., 0) = inf
    for first, second, own, dot in ((y, z, x, tangents[0]), (x, z, y, tangents[1]), (x, y, z, tangents[2])):
        if not isinstance(dot, SymbolicZero):
            tangent = tangent - carlson_rd(first, second, own) / 6 * dot
    return _rf(x, y, z), tangent


_rf.defjvp(_rf_jvp, symbolic_zeros=True)


def carlson_rd(x, y, z):
    """Carlson's integral ``RD(x, y, z) = RJ(x, y, z, z)``.

    Arguments:
        x, y: ``>= 0``, at most one of them zero.
        z: ``> 0``.

    Returns:
        ``RD``, of the broadcast shape.

    >>> round(float(carlson_rd(1.0, 2.0, 3.0)), 14)
    0.29046028102899
    """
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
    """Carlson's integral ``RJ(x, y, z, p) = (3/2) int_0^inf dt / ((t+p) sqrt((t+x)(t+y)(t+z)))``.

    Arguments:
        x, y, z: ``>= 0``, at most one of them zero.
        p: ``> 0`` (no principal value).

    Returns:
        ``RJ``, of the broadcast shape.

    >>> round(float(carlson_rj(1.0, 2.0, 3.0, 4.0)), 14)
    0.23984809974957
    """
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
    """The complete elliptic integral of the first kind, ``K(m) = RF(0, 1 - m, 1)``.

    Arguments:
        m: the parameter, ``m < 1``.
        m1: ``1 - m``, to pass near ``m = 1``, where ``1 - m`` loses digits.

    Returns:
        ``K``, of ``m``'s shape.

    >>> round(float(ellipk(0.5)), 14)
    1.85407467730137
    """
    m1 = 1 - jnp.asarray(m) if m1 is None else m1
    return carlson_rf(0.0, m1, 1.0)


def ellippi(n, m, m1=None):
    """The complete elliptic integral of the third kind ``Pi(n | m)``.

    Arguments:
        n: the characteristic, ``n < 1``.
        m: the parameter, ``m < 1``.
        m1: ``1 - m``, to pass near ``m = 1``.

    Returns:
        ``Pi``, of the broadcast shape.

    >>> round(float(ellippi(0.3, 0.5)), 12)
    2.250376821944
    """
    m1 = 1 - jnp.asarray(m) if m1 is None else m1
    return _third_kind_complete(n, m1)[0]


def _third_kind_complete(n, m1):
    """``Pi(n | m)`` with its parts ``K = RF(0, m1, 1)`` and ``RJ(0, m1, 1, 1 - n)``."""
    K, rj = carlson_rf(0.0, m1, 1.0), carlson_rj(0.0, m1, 1.0, 1 - n)
    return K + n / 3 * rj, K, rj


@jax.custom_jvp
def ellippi_minus(n, m, m1):
    """``Pi(-n | m)`` for ``n >= 0``: the torque-free precession integral's complete integral.

    Differentiable by its known partials (DLMF 19.4.4), written with ``D = RD(0, m1, 1) / 3``
    and ``P = RJ(0, m1, 1, 1 + n) / 3`` so that nothing cancels as ``m, n -> 0``:
    ``d/dn = ((n^2 - m) P - m D - n K) / (2 (m + n)(1 + n))`` and
    ``d/dm = (m (K - D) / m1 + n P) / (2 (m + n))``, with the limits ``-pi / 4`` and ``pi / 8``
    at ``m = n = 0``.

    Arguments:
        n: ``>= 0``.
        m: the parameter.
        m1: ``1 - m``.

    Returns:
        ``Pi(-n | m)``, of the broadcast shape.

    >>> round(float(ellippi_minus(0.5, 0.3, 0.7)), 12) == round(float(ellippi(-0.5, 0.3)), 12)
    True
    """
    return ellippi(-n, m, m1)


@ellippi_minus.defjvp
def _ellippi_minus_jvp(primals, tangents):
    n, m, m1 = _as_arrays(*primals)
    n_dot, _, m1_dot = _as_arrays(*tangents)  # the value depends on m1 and n only
    value, K, rj = _third_kind_complete(-n, m1)
    D, P = carlson_rd(0.0, m1, 1.0) / 3, rj / 3
    axisymmetric = (m + n) == 0
    mn = jnp.where(axisymmetric, 1.0, 2 * (m + n))
    d_n = jnp.where(axisymmetric, -jnp.pi / 4, ((n * n - m) * P - m * D - n * K) / (mn * (1 + n)))
    d_m = jnp.where(axisymmetric, jnp.pi / 8, (m * (K - D) / m1 + n * P) / mn)
    return value, d_n * n_dot - d_m * m1_dot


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
    """The incomplete elliptic integral of the first kind ``F(phi | m)``, for any real amplitude.

    Arguments:
        phi: the amplitude, rad (any real: whole half-turns add ``2 K``).
        m: the parameter, ``m < 1``.
        m1: ``1 - m``, to pass near ``m = 1``.

    Returns:
        ``F``, of the broadcast shape.

    >>> round(float(ellipf(1.0, 0.5)), 14)
    1.08321677284517
    """
    return _legendre(phi, m, 1 - jnp.asarray(m) if m1 is None else m1)


def ellippi_inc(n, phi, m, m1=None):
    """The incomplete elliptic integral of the third kind
    ``Pi(n; phi | m) = int_0^phi dt / ((1 - n sin^2 t) sqrt(1 - m sin^2 t))``.

    Arguments:
        n: the characteristic, ``n < 1`` (attjax uses ``n <= 0``, with no principal value).
        phi: the amplitude, rad, any real.
        m: the parameter, ``m < 1``.
        m1: ``1 - m``, to pass near ``m = 1``.

    Returns:
        ``Pi``, of the broadcast shape.

    >>> round(float(ellippi_inc(-0.3, 1.0, 0.5)), 12)
    1.000949920349
    """
    return _legendre(phi, m, 1 - jnp.asarray(m) if m1 is None else m1, n)[1]


def ellipj(u, m, m1=None, K=None):
    """Jacobi's elliptic functions ``(sn, cn, dn, am)`` of ``u`` and the parameter ``m``.

    ``am`` is continuous in ``u`` (``am(u + 2K) = am(u) + pi``). Accurate near ``m = 1`` down
    to ``m1 ~ 1e-10`` and beyond when ``m1`` is passed.

    Arguments:
        u: the argument.
        m: the parameter, in ``[0, 1)``.
        m1: ``1 - m``, to pass near ``m = 1``.
        K: ``K(m)``, when known.

    Returns:
        ``(sn, cn, dn, am)``, each of the broadcast shape.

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


# --- Fast evaluation at many arguments for one parameter ----------------------------------
# For many arguments u of one parameter m (torque-free motion: one body, many times), the
# work per argument is cut to elementary operations, after O(1) work per parameter:
# sn, cn, dn by the descending Landen (Gauss) transformation, ascended rationally from
# sin and cos (no asin per level, unlike the AGM), and the third-kind integral in Jacobi's
# theta form, whose series converge like q^(j^2) in the nome q.

M1_MIN = 1e-18  # the fast forms hold for 1 - m >= M1_MIN (nome q <= 0.8); closer, use Carlson's
LANDEN_LEVELS = 8  # k_8 < 2e-12 for m1 >= M1_MIN, so sn = sin to rounding at the bottom
THETA_TERMS = 14  # q^(j^2) < 1e-17 at j = 14 for q <= 0.8


def landen_moduli(m1):
    """Moduli ``(k_l, 1 - k_l)`` of the descending Landen transformation, ``l = 1..L``.

    ``k_l = (1 - k'_{l-1}) / (1 + k'_{l-1})`` with ``k'_0 = sqrt(m1)``; ``1 - k_l`` is kept
    separately, which keeps ``dn`` accurate near ``m -> 1``. Moduli below 1e-30 are set to
    zero, so no subnormal numbers reach the per-argument work.
    """
    kp = safe_sqrt(jnp.asarray(m1))
    levels = []
    for _ in range(LANDEN_LEVELS):
        k, one_minus_k = (1 - kp) / (1 + kp), 2 * kp / (1 + kp)
        kp = 2 * safe_sqrt(kp) / (1 + kp)  # k_l' = sqrt(1 - k_l^2)
        levels.append((jnp.where(k < 1e-30, 0.0, k), one_minus_k))
    return levels


def sincos_reduced(x):
    """``(sin x, cos x)`` for ``|x| <= pi/2`` by Taylor polynomials at ``x/2`` and the double
    angle, to 2 ulp: several times cheaper than XLA's general ``sin`` and ``cos`` on CPU."""
    h2 = 0.25 * x * x
    sin_h = cos_h = 1.0  # sin h / h to h^16 and cos h to h^18, in Horner form
    for k in range(16, 0, -2):
        sin_h = 1 - h2 / (k * (k + 1)) * sin_h
    for k in range(17, 0, -2):
        cos_h = 1 - h2 / (k * (k + 1)) * cos_h
    return x * sin_h * cos_h, 1 - 0.5 * x * x * sin_h * sin_h


def reduce_half_turns(x):
    """``(x - pi j, (-1)^j)`` with ``j = round(x / pi)``: the argument in ``[-pi/2, pi/2]`` for
    :func:`sincos_reduced`, and the sign that ``sin`` and ``cos`` (and ``sn``, ``cn`` of
    ``2 K x / pi``) take back from it."""
    turns = jnp.round(x / jnp.pi)
    return x - jnp.pi * turns, 1 - 2 * jnp.abs(turns - 2 * jnp.round(turns / 2))


def sncndn_landen(sin_x, cos_x, moduli):
    """``sn, cn, dn`` of ``u = 2 K x / pi`` from ``sin x`` and ``cos x``, for ``|x| <= pi/2``.

    The bottom of the descending Landen sequence has ``sn = sin x``, ``cn = cos x``,
    ``dn = 1``; Gauss's transformation ascends each level rationally:
    ``sn = (1 + k) s / (1 + k s^2)``, ``cn = c d / (1 + k s^2)``,
    ``dn = ((1 - k) + k c^2) / (1 + k s^2)`` (DLMF 22.7.1-3).
    """
    s, c, d = sin_x, cos_x, jnp.ones_like(sin_x)
    for k, one_minus_k in reversed(moduli):
        den = 1 / (1 + k * s * s)
        s, c, d = (1 + k) * s * den, c * d * den, (one_minus_k + k * c * c) * den
    return s, c, d


def _theta_pi_coefficients(n, m, m1, K, Kp):
    """Per-parameter constants of :func:`pi_periodic` (``n > 0`` and ``0 < m < 1``)."""
    log_q = -jnp.pi * Kp / K
    # b' = K' - b with sc(b | m1) = sqrt(n / m): F(atan(1 / sqrt n) | m1), and rho = q e^(2y)
    b_prime = carlson_rf(n / (1 + n), (n + m) / (1 + n), 1.0) / jnp.sqrt(1 + n)
    log_rho = -jnp.pi * b_prime / K
    # the terms j = 0 .. THETA_TERMS - 1 side by side (one array each: a few equations, not
    # a few per term)
    dtype = jnp.result_type(K)
    j = jnp.arange(THETA_TERMS, dtype=dtype)[:, None]
    i = jnp.arange(THETA_TERMS + 1, dtype=dtype)
    # C_j = sum_{k > j} (-1)^(k-1) q^(k(k-1)) = (-1)^j q^(j(j+1)) S_j
    S = jnp.sum((-1.0) ** i * jnp.exp(log_q[..., None, None] * (i * (2 * j + 1 + i))), -1)
    j = j[:, 0]
    signed = (1 - 2 * (j % 2)) * S
    q_part, rho_part = j * (j + 1) * log_q[..., None], j * log_rho[..., None]
    up, down = jnp.exp(q_part - rho_part), jnp.exp(q_part + rho_part)  # q^(j(j+1)) rho^(-+j)
    terms = lambda x: list(jnp.moveaxis(x[..., 1:], -1, 0))  # noqa: E731
    alpha, beta = [S[..., 0], *terms(signed * (up + down))], terms(signed * (up - down))
    return dict(
        scale=jnp.sqrt(n / ((m + n) * (1 + n))),
        rho=jnp.exp(log_rho),
        one_minus_rho=-jnp.expm1(log_rho),
        alpha=alpha,
        beta=beta,
    )


K_HALF = 1.8540746773013719  # K(1/2) = Gamma(1/4)^2 / (4 sqrt(pi)), the placeholders' value


def pi_coefficients(n, m, m1, K=None):
    """Constants for :func:`pi_periodic`, once per ``(n, m)``; ``n >= 0``, ``m`` in ``[0, 1)``.

    Valid for ``1 - m >= M1_MIN`` (nome ``q <= 0.8``). At ``n = 0`` or ``m = 0`` the periodic
    part vanishes (``scale = 0``).
    """
    n, m, m1 = _as_arrays(n, m, m1)
    K = ellipk(m, m1) if K is None else K
    ok = (n > 0) & (m > 0)
    # placeholders keep the unused branch finite (and its derivatives zero)
    half = jnp.full_like(m, 0.5)
    c = _theta_pi_coefficients(
        jnp.where(ok, n, 1.0),
        jnp.where(ok, m, half),
        jnp.where(ok, m1, half),
        jnp.where(ok, K, K_HALF),
        jnp.where(ok, ellipk(m1, m), K_HALF),
    )
    c["scale"] = jnp.where(ok, c["scale"], 0.0)
    return c


def nome(m, m1=None):
    """Jacobi's nome ``q = exp(-pi K(1 - m) / K(m))``; the theta series converge like ``q^(j^2)``.

    >>> round(float(nome(0.5)), 12)  # exp(-pi)
    0.043213918264
    """
    m1 = 1 - jnp.asarray(m) if m1 is None else m1
    return jnp.exp(-jnp.pi * ellipk(m1, m) / ellipk(m, m1))


def pi_periodic(sin_x, cos_x, coefficients):
    """Periodic part of the third-kind integral in Jacobi's theta form.

    With ``x = pi u / (2K)``, ``Pi(-n; am u | m) = (Pi(-n | m) / K) u + scale * P(x)``, where
    ``P(x) = arg theta_4(x + i y)`` (``y = pi b / 2K``, ``sc(b | 1-m) = sqrt(n/m)``), odd and
    pi-periodic. ``theta_4 = (1 - w) T`` with ``w = rho e^(-2ix)`` is split off its one factor
    that can approach zero (``rho -> 1`` near pure spin), so both arguments are principal and
    accurate; ``T = C_0 + sum_j C_j (w^j + w^-j)``, ``C_j = sum_{k > j} (-1)^(k-1) q^(k(k-1))``,
    is evaluated by Clenshaw's recurrence. Derivation: DLMF 22.16 (Jacobi's form of the
    third kind, ``u Z(a) + ln(theta_4(u - a) / theta_4(u + a)) / 2``, at ``a = i b``).
    """
    co = coefficients
    rho = co["rho"]
    s2 = sin_x * sin_x
    sin_2x, cos_2x = 2 * sin_x * cos_x, 1 - 2 * s2
    near = jnp.arctan2(rho * sin_2x, co["one_minus_rho"] + 2 * rho * s2)
    cosines, imag = fourier_sums(co["alpha"][1:], co["beta"], sin_2x, cos_2x)
    return co["scale"] * (near + jnp.arctan2(imag, co["alpha"][0] + cosines))


def fourier_sums(cosine, sine, sin_2x, cos_2x):
    """``(sum_j a_j cos 2jx, sum_j b_j sin 2jx)`` over ``j = 1..N`` (the coefficient lists start
    at ``j = 1``) from ``sin 2x`` and ``cos 2x``, by Clenshaw's recurrence."""
    two_cos = 2 * cos_2x
    b1c = b2c = b1s = b2s = jnp.zeros_like(sin_2x)
    for a, b in zip(reversed(cosine), reversed(sine), strict=True):
        b1c, b2c = a + two_cos * b1c - b2c, b1c
        b1s, b2s = b + two_cos * b1s - b2s, b1s
    return b1c * cos_2x - b2c, b1s * sin_2x
