"""The exact free rigid-body flow over one step, by the addition theorems (for splittings).

``attjax.analytic`` computes per-body constants (complete integrals, the initial phase
``u0 = F(phi0 | k^2)``, theta series) and then evaluates many times cheaply. A splitting
needs the opposite: one time per state, and a new state (a new ``|G|``, energy, modulus)
after every kick. So this step needs no per-body constant and no iteration:

- the current phase ``u`` is never computed: ``sn u = m2 / b``, ``cn u = m1 / a`` and
  ``dn u = m3 / c`` are read off the body momentum (in the labels of ``attjax.analytic._exact``);
- ``sn, cn, dn`` of the step's phase ``v = lambda h`` and the third-kind integral
  ``Pi(v) = int_0^v dw / (1 + n sn^2 w)`` come from their Taylor series at ``v / 2^N``
  (generated from ``sn' = cn dn``, ``cn' = -sn dn``, ``dn' = -k^2 sn cn``), doubled ``N``
  times by the duplication formulas (DLMF 22.8.6-8) and Jacobi's addition theorem of the
  third kind, in the form (checked to 2e-15 against quadrature):
  ``Pi(u + v) = Pi(u) + Pi(v) - (n / rho) atan2(rho su sv S, 1 + n S^2 - n su sv C D)``,
  ``rho = sqrt(n (k^2 + n) (1 + n))``, ``(S, C, D)`` the functions at ``u + v``;
- the new momentum is the addition theorem of ``sn, cn, dn`` at ``u + v``, and the attitude
  increment is ``Z(t + h) Z(t)^T`` in the invariable frame's ZXZ angles (precession
  ``G h / J3 + G (J3 - J1) / (J1 J3) (Pi(u + v) - Pi(u)) / lambda``), in the labelled body
  frame and rotated back out of it.

Rational operations, three square roots and one ``atan2`` per doubling, and only as many
doublings as the batch's largest phase needs (none for a short step): no modulus-dependent
iteration, and no loss at the separatrix (``k -> 1``, where ``sn -> tanh``). The series is
accurate while ``|v| sqrt(1 + n + k^2) <= 2^N W_MAX``; a larger phase (a step of many
periods) takes ``attjax.analytic``'s map instead, for the whole batch.
"""

import functools

import jax
import jax.numpy as jnp

from ..analytic._exact import _half_angle, _zxz_quaternion
from ..base._numerics import safe_div, safe_sqrt
from ..dynamics._rotations import multiply_components

DOUBLINGS = 6  # N: the series is evaluated at v / 2^N and doubled N times
SERIES_ORDER = 13  # sn, cn, dn and Pi to w^13 (truncation below 2e-17 at W_MAX)
W_MAX = 1 / 16  # the largest |w| sqrt(1 + n + k^2) the series is used at


def phase(omega, moments, h):
    """The step's coefficients per body (labels, moduli, phase rate) for :func:`free_step`,
    and ``fits``: whether every body's phase over ``h`` is within the series' reach."""
    coefficients = _phase(omega, moments, h)
    return coefficients, coefficients[-1] <= DOUBLINGS


def free_step(omega, q, moments, h, coefficients=None):
    """The exact torque-free map over ``h`` (a scalar) on component rows, in the principal
    frame with sorted moments ``J1 <= J2 <= J3`` (each a tuple of ``(n,)`` arrays); returns
    ``(omega, q)`` with the quaternion's sign kept nearest ``q``. Valid where :func:`phase`
    says it fits; ``coefficients`` are :func:`phase`'s, when already computed.
    """
    coefficients = _phase(omega, moments, h) if coefficients is None else coefficients
    (labelled, J, major), G, (a, b, c, k2, n, lam, uniform), doublings = coefficients
    J1, J2, J3 = J
    m1, m2, m3 = labelled
    su = safe_div(m2, b)
    cu = jnp.where(a > 0, safe_div(m1, a), 1.0)
    du = jnp.where(c != 0, safe_div(m3, c), 1.0)
    rho = jnp.sqrt(n * (k2 + n) * (1 + n))
    sv, cv, dv, Pv = _doubled(lam * h, k2, n, rho, jnp.clip(doublings, 0, DOUBLINGS).astype(jnp.int32))
    den = 1 / (1 - k2 * su * su * sv * sv)
    S = (su * cv * dv + sv * cu * du) * den
    C = (cu * cv - su * du * sv * dv) * den
    Dn = (du * dv - k2 * su * cu * sv * cv) * den
    m_next = (a * C, b * S, c * Dn)
    change = Pv - safe_div(n, rho) * jnp.arctan2(rho * su * sv * S, 1 + n * S * S - n * su * sv * C * Dn)
    per_rate = jnp.where(lam == 0, h / (1 + n * su * su), safe_div(change, lam))
    J31, J32 = J3 - J1, J3 - J2
    half_phi = 0.5 * (G / J3 * h + G * J31 / (J1 * J3) * per_rate)
    # one cosine and sine serve both motions: the precession's half angle, or the uniform one
    rate = jnp.sqrt(sum(o * o for o in omega))
    half = jnp.where(uniform, 0.5 * rate * h, half_phi)
    cos_half, sin_half = jnp.cos(half), jnp.sin(half)
    # psi = atan2(alpha cn, beta sn), alpha^2 = J1 / |J3 - J1|, beta^2 = J2 / |J3 - J2|
    ratio = jnp.sqrt(J1 * jnp.abs(J32) / (J2 * jnp.abs(J31)))  # alpha / beta
    before = _zxz_quaternion(
        (1.0, 0.0), _half_angle(m3, jnp.sqrt(m1 * m1 + m2 * m2)), _half_angle(su, ratio * cu)
    )
    after = _zxz_quaternion(
        (cos_half, sin_half),
        _half_angle(m_next[2], jnp.sqrt(m_next[0] * m_next[0] + m_next[1] * m_next[1])),
        _half_angle(S, ratio * C),
    )
    x, y, z, w = multiply_components(after, (-before[0], -before[1], -before[2], before[3]))
    # out of the labelled frame: the minor regime's labels are (3, -2, 1), a half turn
    increment = (jnp.where(major, x, z), jnp.where(major, y, -y), jnp.where(major, z, x), w)
    m_next = _unlabel(m_next, major)
    omega_next = tuple(m / J for m, J in zip(m_next, moments, strict=True))
    # a sphere, a flat spin or a spin about one principal axis: uniform rotation about omega
    along = sin_half * safe_div(1.0, rate)
    uniform_increment = (*(along * o for o in omega), cos_half)
    increment = tuple(jnp.where(uniform, u, v) for u, v in zip(uniform_increment, increment, strict=True))
    omega_next = tuple(jnp.where(uniform, o, o2) for o, o2 in zip(omega, omega_next, strict=True))
    q_next = multiply_components(increment, q)
    # the sign nearer q, and |q| = 1 restored to rounding (the product's rounding would
    # otherwise walk it away, by about 1e-15 per step)
    flip = jnp.where(sum(a * b for a, b in zip(q_next, q, strict=True)) < 0, -1.0, 1.0)
    return omega_next, renormalised(tuple(flip * x for x in q_next))


def renormalised(q):
    """``q / |q|`` to rounding for ``|q| = 1 + O(eps)``: one Newton step of ``1 / |q|``."""
    scale = 1.5 - 0.5 * sum(x * x for x in q)
    return tuple(scale * x for x in q)


def _phase(omega, moments, h):
    """The labelled momentum and the step's coefficients (see ``attjax.analytic._exact``)."""
    m = tuple(J * w for J, w in zip(moments, omega, strict=True))
    I1, I2, I3 = moments
    d_mid = m[0] * m[0] * (I1 - I2) / I1 + m[2] * m[2] * (I3 - I2) / I3
    major = (d_mid > 0) | ((d_mid == 0) & (I2 - I1 <= I3 - I2))
    labelled = (jnp.where(major, m[0], m[2]), jnp.where(major, m[1], -m[1]), jnp.where(major, m[2], m[0]))
    J = (jnp.where(major, I1, I3), I2, jnp.where(major, I3, I1))
    J1, J2, J3 = J
    m1, m2, m3 = labelled
    D1 = m2 * m2 * (J2 - J1) / J2 + m3 * m3 * (J3 - J1) / J3
    D3 = m1 * m1 * (J1 - J3) / J1 + m2 * m2 * (J2 - J3) / J2
    spherical = jnp.abs(I3 - I1) <= 1e-12 * jnp.abs(I3)
    J31 = jnp.where(spherical, 1.0, J3 - J1)
    J32 = jnp.where(spherical, 1.0, J3 - J2)
    flat = D1 == 0
    k2 = jnp.clip((J2 - J1) * -D3 / (J32 * jnp.where(flat, 1.0, D1)), 0.0, 1.0)
    n = J3 * (J2 - J1) / (J1 * J32)
    s3 = jnp.where(m3 < 0, -1.0, 1.0)
    lam = s3 * jnp.sign(J32) * safe_sqrt(J32 * D1 / (J1 * J2 * J3))
    # the fewest doublings that bring every body's phase within the series' reach,
    # |v| sqrt(1 + n + k^2) / 2^N <= W_MAX (at most 0 for a short step; NaN fits nowhere)
    extent = jnp.abs(lam * h) * jnp.sqrt(1 + n + k2)
    doublings = jnp.ceil(jnp.log2(jnp.max(extent) / W_MAX))
    a = safe_sqrt(J1 * -D3 / J31)
    b = safe_sqrt(J2 * -D3 / J32)
    c = s3 * safe_sqrt(J3 * D1 / J31)
    single_axis = sum(jnp.where(x != 0, 1, 0) for x in omega) <= 1
    uniform = spherical | flat | single_axis
    G = jnp.sqrt(m1 * m1 + m2 * m2 + m3 * m3)
    return (labelled, J, major), G, (a, b, c, k2, n, lam, uniform), doublings


def _unlabel(m, major):
    m1, m2, m3 = m
    return (jnp.where(major, m1, m3), jnp.where(major, m2, -m2), jnp.where(major, m3, m1))


def _series(w, k2, n):
    """``sn, cn, dn`` and ``Pi`` at ``w`` from their Taylor series to ``w^SERIES_ORDER``.

    The coefficients of ``w^k`` follow from ``sn' = cn dn``, ``cn' = -sn dn``,
    ``dn' = -k^2 sn cn`` (``sn`` odd, ``cn`` and ``dn`` even) and ``Pi' = 1 / (1 + n sn^2)``.
    """

    def product(x, y, k):  # the coefficient of w^k in x y
        return sum(x[i] * y[k - i] for i in x if k - i in y)

    s, c, d = {1: 1.0}, {0: 1.0}, {0: 1.0}
    for k in range(2, SERIES_ORDER + 1):
        if k % 2:
            s[k] = product(c, d, k - 1) / k
        else:
            c[k], d[k] = -product(s, d, k - 1) / k, -k2 * product(s, c, k - 1) / k
    # f = 1 / (1 + n sn^2) = sum_k f_k w^k (even k), from sn^2 = sum_k g_k w^k
    g = {k: product(s, s, k) for k in range(2, SERIES_ORDER, 2)}
    f = {0: 1.0}
    for k in range(2, SERIES_ORDER, 2):
        f[k] = -n * sum(g[j] * f[k - j] for j in range(2, k + 1, 2))
    w2 = w * w

    def horner(coefficients):
        total = 0.0
        for k in sorted(coefficients, reverse=True):
            total = total * w2 + coefficients[k]
        return total

    P = {k + 1: f[k] / (k + 1) for k in f}
    # 1 - cn and 1 - dn, summed without their leading 1 (no cancellation for small w)
    versed = lambda x: w2 * horner({k - 2: -x[k] for k in x if k})  # noqa: E731
    return w * horner(s), versed(c), versed(d), w * horner(P)


def _doubled(v, k2, n, rho, doublings):
    """``sn, cn, dn`` and ``Pi`` at ``v``: the series at ``v / 2^N``, doubled ``N`` times, with
    ``N = doublings`` (traced). The series is evaluated once, at the traced scale; the doublings
    take one compiled branch per count (a ``lax.switch``, which reverse mode differentiates,
    where a loop of traced length would not), as each doubling costs about a tenth of the
    step, so a short step skips them.

    ``1 - cn`` and ``1 - dn`` are carried instead of ``cn`` and ``dn``: their duplication
    formulas, ``1 - cn(2w) = 2 sn^2 dn^2 / (1 - k^2 sn^4)`` and
    ``1 - dn(2w) = 2 k^2 sn^2 cn^2 / (1 - k^2 sn^4)``, have no cancellation, where doubling
    ``cn`` itself near 1 would double its rounding error at each step.
    """
    series = _series(jnp.ldexp(v, -doublings), k2, n)
    scale = safe_div(n, rho)

    def double(_, carry):
        s, cm, dm, P = carry
        c, d, s2 = 1 - cm, 1 - dm, s * s
        den = 1 / (1 - k2 * s2 * s2)
        S, Cm, Dm = 2 * s * c * d * den, 2 * s2 * d * d * den, 2 * k2 * s2 * c * c * den
        C, D = 1 - Cm, 1 - Dm
        P = 2 * P - scale * jnp.arctan2(rho * s2 * S, 1 + n * S * S - n * s2 * C * D)
        return S, Cm, Dm, P

    branches = [functools.partial(jax.lax.fori_loop, 0, count, double) for count in range(DOUBLINGS + 1)]
    s, cm, dm, P = jax.lax.switch(doublings, branches, series)
    return s, 1 - cm, 1 - dm, P
