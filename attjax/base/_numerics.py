"""Elementwise helpers: gradient-safe ones (double ``where``: the unselected branch never sees
an argument whose derivative is infinite, so reverse mode stays finite), and an ``arccos``
that XLA's CPU backend vectorises."""

import jax
import jax.numpy as jnp


def safe_sqrt(x):
    """``sqrt(x)`` for ``x > 0``, else 0, with a zero (not infinite) derivative at 0."""
    ok = x > 0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, x, 1)), 0)


def safe_div(num, den):
    """``num / den`` where ``den != 0``, else 0."""
    ok = den != 0
    return jnp.where(ok, num / jnp.where(ok, den, 1), 0)


# fdlibm's e_acos.c: arccos by one rational approximation of asin, r(z) = p(z) / q(z) with
# asin(s) = s + s r(s^2), on [0, 1/4] (|x| < 1/2: z = x^2; else the half angle, z = (1 - |x|) / 2)
_ACOS_P = (1.66666666666666657415e-01, -3.25565818622400915405e-01, 2.01212532134862925881e-01,
           -4.00555345006794114027e-02, 7.91534994289814532176e-04, 3.47933107596021167570e-05)  # fmt: skip
_ACOS_Q = (-2.40339491173441421878e00, 2.02094576023350569471e00, -6.88283971605453293030e-01,
           7.70381505559019352791e-02)  # fmt: skip
_PIO2_HI, _PIO2_LO = 1.57079632679489655800e00, 6.12323399573676603587e-17


def _horner(z, coefficients):
    out = coefficients[-1]
    for c in coefficients[-2::-1]:
        out = c + z * out
    return out


@jax.custom_jvp
def arccos(x):
    """``arccos(x)`` on ``[-1, 1]`` (NaN outside), within 1 ulp, in elementwise arithmetic.

    fdlibm's method: one rational approximation of ``asin`` on ``[0, 1/2]``, with the half
    angle ``arccos(x) = 2 asin(sqrt((1 - x) / 2))`` for ``|x| >= 1/2``. XLA's CPU backend
    evaluates ``jnp.arccos`` of float64 element by element through ``atan2``; this one
    vectorises (about 12x faster on an AVX2 core). Its derivative is ``-1 / sqrt(1 - x^2)``.

    >>> import jax.numpy as jnp
    >>> x = jnp.linspace(-1.0, 1.0, 9)
    >>> bool(jnp.allclose(arccos(x), jnp.arccos(x), rtol=1e-15, atol=0))
    True
    """
    a = jnp.abs(x)
    small = a < 0.5
    z = jnp.where(small, x * x, 0.5 - 0.5 * a)
    r = z * _horner(z, _ACOS_P) / (1.0 + z * _horner(z, _ACOS_Q))
    s = jnp.sqrt(z)
    mid = _PIO2_HI - (x - (_PIO2_LO - x * r))
    negative = 2 * (_PIO2_HI - (s + (s * r - _PIO2_LO)))  # pi - 2 asin(s)
    positive = 2 * (s + s * r)  # 2 asin(s)
    return jnp.where(small, mid, jnp.where(x < 0, negative, positive))


@arccos.defjvp
def _arccos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    return arccos(x), -dx / jnp.sqrt(1 - x * x)
