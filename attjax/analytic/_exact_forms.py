"""The per-time part of the exact solution, and its derivative rule.

Per time, ``exact`` needs four functions of the phase ``tau = lambda t + u0``: ``sn, cn, dn``
of ``tau | m`` and the precession integral
``R(t) = (Pi(-n; am tau | m) - Pi(-n; am u0 | m)) / lambda = int_0^t ds / (1 + n sn^2(lambda s + u0))``.
Two evaluations give them: elementary forms (Landen's ascent and Jacobi's theta form of the
third kind) for ``1 - m >= elliptic.M1_MIN``, and the AGM with Carlson's ``RF`` and ``RJ``
closer to the separatrix. ``exact`` picks one per chunk with ``lax.cond``.

Differentiating through either evaluation is slow: reverse mode stores every intermediate of
Landen's ascent and of the Clenshaw sums, and a differentiated ``lax.cond`` stores the
residuals of both branches (the Carlson branch's iterations, zero-filled, at every time).
So ``exact`` gives the four functions a derivative rule (``custom_jvp``) from their known
partial derivatives, computed inside the same ``lax.cond`` as plain values:

- in ``tau``: ``(cn dn, -sn dn, -m sn cn)`` and ``dR/dt = g = 1 / (1 + n sn^2)``;
- in ``m`` at fixed ``tau``, with ``e = (E(am tau | m) - (1 - m) tau) / m`` (no cancellation
  as ``m -> 0``): ``d am / dm = (sn cn - dn e) / (2 (1 - m))`` and
  ``d dn / dm = -sn (sn dn - m cn e) / (2 (1 - m))``;
- of ``Pi(-n; am tau | m)``, with ``Q = (tau - Pi) / n`` (no cancellation as ``n -> 0``):
  ``d/dn = (m e - (m + n) tau + (n^2 - m) Q + n sn cn dn g) / (2 (m + n) (1 + n))`` and
  ``d/dm = n (Q (1 - m) + g dn (sn cn - dn e)) / (2 (1 - m) (m + n))`` at fixed ``tau``.

These follow from the Legendre forms' derivatives (Byrd and Friedman 710.00, 733.xx; DLMF
19.4) and were checked against mpmath to 1e-15. Per time, ``e`` is ``c1 tau + Z(tau) / m``
(Jacobi's zeta function from the ratio of theta series, ``Z = (pi / 2K) theta_4' / theta_4``)
and ``Q`` follows from the theta form of ``Pi``; in Carlson's branch both come from ``RF``,
``RD`` and ``RJ``. The rule's tangent is then a few products per time, and reverse mode
stores only the partial derivatives.
"""

import jax
import jax.numpy as jnp

from ..base._numerics import safe_div
from ..elliptic import (
    THETA_TERMS,
    carlson_rd,
    carlson_rf,
    carlson_rj,
    ellipj,
    ellipk,
    fourier_sums,
    landen_moduli,
    legendre_f_pi,
    pi_coefficients,
    pi_periodic,
    reduce_half_turns,
    sincos_reduced,
    sncndn_landen,
)


def materialise(*arrays):
    """``arrays`` (broadcast to one shape), each computed once and stored.

    Two XLA CPU behaviours make this necessary, both measured: a value used by several
    fusions is either recomputed in each (a sine once per output component) or stored at
    every step of a chain (Landen's ascent to three outputs ran 7x slower than to one).
    A conditional's operand is always stored, and a stacked operand is one loop: so the
    arrays are stacked into a conditional whose predicate is always true (XLA cannot fold
    it; ``optimization_barrier`` does not survive on CPU, and a conditional that only
    passes its operands through is removed). ``lax.split`` unstacks them, as its
    transpose is one concatenation (indexing transposes to a padded copy per array).
    """
    arrays = jnp.broadcast_arrays(*arrays)
    first = arrays[0][(0,) * arrays[0].ndim]
    keep = (first == first) | (first != first)
    stacked = jax.lax.cond(keep, jnp.stack, jnp.stack, arrays)
    return tuple(x[0] for x in jax.lax.split(stacked, [1] * len(arrays)))


def theta_forms(body, t, partials=False):
    """``sn, cn, dn`` of ``tau`` and ``R(t)``, elementary per time (for ``k'^2 >= M1_MIN``).

    With ``x = pi tau / (2K)``: Landen's ascent from ``sin x, cos x`` and the theta form of
    the third kind (``elliptic.pi_periodic``). With ``partials``, also the partial
    derivatives of the rule (see the module's docstring).
    """
    k2, kp2, K, lam, u0, n = (body[key] for key in ("k2", "kp2", "K", "lam", "u0", "n"))
    to_x = jnp.pi / (2 * K)
    tau = lam * t + u0
    reduced, sign = reduce_half_turns(to_x * tau)  # sn and cn change sign each half period
    sin_x, cos_x = materialise(*sincos_reduced(reduced))
    sn, cn, dn = sncndn_landen(sin_x, cos_x, landen_moduli(kp2))
    sn, cn = sign * sn, sign * cn
    periodic = pi_coefficients(n, k2, kp2, K)
    x0 = to_x * u0
    sin_x0, cos_x0 = jnp.sin(x0), jnp.cos(x0)
    periodic_t, periodic_0 = pi_periodic(sin_x, cos_x, periodic), pi_periodic(sin_x0, cos_x0, periodic)
    per_rate = body["Pi_complete"] / K * t + safe_div(periodic_t - periodic_0, lam)
    forms = (sn, cn, dn, per_rate)
    if not partials:
        return forms
    # e = c1 tau + Z / m and Q = q1 tau - periodic / n (at n = 0: Q = tau - e)
    rd0 = carlson_rd(0.0, kp2, 1.0)
    c1 = 1 - rd0 / (3 * K)
    q1 = carlson_rj(0.0, kp2, 1.0, 1 + n) / (3 * K)
    zeta = _zeta_coefficients(k2, kp2, K)

    def e_and_q(tau, sin_x, cos_x, periodic):
        e = c1 * tau + _zeta_over_m(sin_x, cos_x, zeta)
        return e, jnp.where(n > 0, q1 * tau - safe_div(periodic, n), tau - e)

    at_t = (tau, sn, cn, dn, *e_and_q(tau, sin_x, cos_x, periodic_t))
    at_0 = (u0, *_jacobi_at_u0(body), *e_and_q(u0, sin_x0, cos_x0, periodic_0))
    return forms, _partials(body, t, per_rate, at_t, at_0)


def carlson_forms(body, t, partials=False):
    """As :func:`theta_forms`, from the AGM and Carlson's ``RF``, ``RD``, ``RJ`` per time
    (any ``k'^2 >= 0``)."""
    k2, kp2, K, lam, n = (body[key] for key in ("k2", "kp2", "K", "lam", "n"))
    sn, cn, dn, am = ellipj(lam * t + body["u0"], k2, kp2, K)
    phi0 = body["phi0"]
    if partials:
        rd0_third = carlson_rd(0.0, kp2, 1.0) / 3
        rj0_third = carlson_rj(0.0, kp2, 1.0, 1 + n) / 3

        def legendre(phi):
            """``(tau, e, Q, Pi)`` at amplitude ``phi``, from one ``RF``, ``RD`` and ``RJ``."""
            turns = jnp.round(phi / jnp.pi)
            s, c = jnp.sin(phi - turns * jnp.pi), jnp.cos(phi - turns * jnp.pi)
            c2 = c * c
            d2 = c2 + kp2 * s * s
            rf, s3 = s * carlson_rf(c2, d2, 1.0), s * s * s
            tau = rf + 2 * turns * K
            e = rf - s3 * carlson_rd(c2, d2, 1.0) / 3 + 2 * turns * (K - rd0_third)
            Q = s3 * carlson_rj(c2, d2, 1.0, 1 + n * s * s) / 3 + 2 * turns * rj0_third
            return tau, e, Q, tau - n * Q

        (tau, e, Q, Pi_t), (tau0, e0, Q0, Pi_0) = legendre(am), legendre(phi0)
    else:
        _, Pi_t = legendre_f_pi(am, -n, k2, kp2, K, body["Pi_complete"])
        _, Pi_0 = legendre_f_pi(phi0, -n, k2, kp2, K, body["Pi_complete"])
    jacobi_0 = _jacobi_at_u0(body)
    sn0 = jacobi_0[0]
    per_rate = jnp.where(lam == 0, t / (1 + n * sn0 * sn0), safe_div(Pi_t - Pi_0, lam))
    forms = (sn, cn, dn, per_rate)
    if not partials:
        return forms
    return forms, _partials(body, t, per_rate, (tau, sn, cn, dn, e, Q), (tau0, *jacobi_0, e0, Q0))


def _jacobi_at_u0(body):
    """``sn, cn, dn`` of the initial phase ``u0``, from its amplitude ``phi0``."""
    sn0, cn0 = jnp.sin(body["phi0"]), jnp.cos(body["phi0"])
    return sn0, cn0, jnp.sqrt(body["kp2"] + body["k2"] * cn0 * cn0)


def _partials(body, t, per_rate, at_t, at_0):
    """The partial derivatives of ``sn, cn, dn`` (in ``m``) and of ``R`` (in ``t, u0, lambda,
    n, m``), from ``(tau, sn, cn, dn, e, Q)`` at ``tau`` and at ``u0``."""
    m, m1, n, lam = body["k2"], body["kp2"], body["n"], body["lam"]

    def terms(tau, sn, cn, dn, e, Q):
        g = 1 / (1 + n * sn * sn)
        am_m = safe_div(sn * cn - dn * e, 2 * m1)
        dn_m = -sn * safe_div(sn * dn - m * cn * e, 2 * m1)
        Pi_n = jnp.where(
            m + n > 0,
            safe_div(m * e - (m + n) * tau + (n * n - m) * Q + n * sn * cn * dn * g, 2 * (m + n) * (1 + n)),
            -(tau - sn * cn) / 2,  # the limit at m = n = 0: -int_0^tau sin^2
        )
        Pi_m = n * safe_div(Q * m1 + g * dn * (sn * cn - dn * e), 2 * m1 * (m + n))
        return g, am_m, dn_m, Pi_n, Pi_m

    g, am_m, dn_m, Pi_n, Pi_m = terms(*at_t)
    g0, am_m0, _, Pi_n0, Pi_m0 = terms(*at_0)
    _, sn, cn, dn = at_t[:4]
    _, sn0, cn0, dn0 = at_0[:4]
    # lambda = 0 (an axisymmetric body spinning in its equal-moment plane): R = t g(u0)
    g0_u = -2 * n * g0 * g0 * sn0 * cn0 * dn0
    flat = lam == 0
    R_u0 = jnp.where(flat, t * g0_u, safe_div(g - g0, lam))
    R_lam = jnp.where(flat, 0.5 * t * t * g0_u, safe_div(t * g - per_rate, lam))
    R_n = jnp.where(flat, -t * sn0 * sn0 * g0 * g0, safe_div(Pi_n - Pi_n0, lam))
    R_m = jnp.where(flat, -2 * t * n * g0 * g0 * sn0 * cn0 * am_m0, safe_div(Pi_m - Pi_m0, lam))
    return cn * am_m, -sn * am_m, dn_m, g, R_u0, R_lam, R_n, R_m


def forms_tangent(forms, partials, body, tangents, t, t_dot):
    """The tangent of ``(sn, cn, dn, R)`` from the partial derivatives and the tangents of
    ``t`` and of the body's ``lam, u0, k2, n`` (``K``, ``Pi_complete``, ``phi0`` and ``kp2``
    are functions of these, and their tangents are not read)."""
    sn, cn, dn, _ = forms
    sn_m, cn_m, dn_m, g, R_u0, R_lam, R_n, R_m = partials
    m, lam = body["k2"], body["lam"]
    lam_dot, u0_dot, m_dot, n_dot = (tangents[key] for key in ("lam", "u0", "k2", "n"))
    tau_dot = t * lam_dot + lam * t_dot + u0_dot
    return (
        cn * dn * tau_dot + sn_m * m_dot,
        -sn * dn * tau_dot + cn_m * m_dot,
        -m * sn * cn * tau_dot + dn_m * m_dot,
        g * t_dot + R_u0 * u0_dot + R_lam * lam_dot + R_n * n_dot + R_m * m_dot,
    )


# Jacobi's zeta function over m, Z(u | m) / m, from the ratio of theta series
EPSILON_M_MAX = 0.5  # below it, the nome over m comes from its series in epsilon


def _zeta_coefficients(m, m1, K):
    """Per-parameter coefficients of ``Z / m = (pi / 2K) theta_4'(x) / (m theta_4(x))``.

    ``theta_4 = 1 + 2 sum_j (-1)^j q^(j^2) cos 2jx`` and
    ``theta_4' / m = 4 (q / m) sum_j (-1)^(j+1) j q^(j^2 - 1) sin 2jx``; ``q / m`` stays finite
    as ``m -> 0`` through the series ``q = eps + 2 eps^5 + 15 eps^9 + 150 eps^13`` (DLMF 22.2.2),
    ``eps / m = 1 / (2 (1 + k') (1 + sqrt k')^2)``.
    """
    kp = jnp.sqrt(m1)
    eps_over_m = 1 / (2 * (1 + kp) * (1 + jnp.sqrt(kp)) ** 2)
    eps4 = (m * eps_over_m) ** 4
    small = m <= EPSILON_M_MAX
    series_over_m = eps_over_m * (1 + eps4 * (2 + eps4 * (15 + 150 * eps4)))
    Kp = ellipk(jnp.where(small, 0.5, m1), jnp.where(small, 0.5, m))
    q_large = jnp.exp(-jnp.pi * Kp / K)
    q = jnp.where(small, m * series_over_m, q_large)
    q_over_m = jnp.where(small, series_over_m, q_large / m)
    powers = [q**j for j in range(1, THETA_TERMS)]  # q^j; q^(j^2) = (q^j)^j stays finite at q = 0
    scale = 4 * q_over_m * jnp.pi / (2 * K)
    sine = [scale * (-1) ** (j + 1) * j * (powers[j - 1] * q) ** (j - 1) for j in range(1, THETA_TERMS)]
    cosine = [2 * (-1) ** j * powers[j - 1] ** j for j in range(1, THETA_TERMS)]
    return sine, cosine


def _zeta_over_m(sin_x, cos_x, coefficients):
    """``Z / m`` at ``x`` from :func:`_zeta_coefficients`."""
    sine, cosine = coefficients
    cosines, sines = fourier_sums(cosine, sine, 2 * sin_x * cos_x, 1 - 2 * sin_x * sin_x)
    return sines / (1 + cosines)
