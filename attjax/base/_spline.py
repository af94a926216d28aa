"""The not-a-knot cubic spline: known inputs given as samples (wheel momentum, torques)
turned into functions of time that RK4 can integrate at its order."""

import jax.numpy as jnp
import numpy as np


class CubicSpline:
    """The not-a-knot cubic spline through samples ``(t_k, y_k)``, ``y`` ``(..., n, 3)``: a
    function ``h(t) -> (..., 3)``, twice continuously differentiable (so RK4 keeps its
    order), exact for cubics, with an ``O(dt^4)`` error everywhere; its derivative comes by
    autodiff, and the end values are held outside the samples. ``M``, the second derivatives
    at the knots, is computed from concrete samples when not given. It is what a sampled
    wheel momentum becomes (``propagate(..., rotor_momentum=CubicSpline(t_k, h_k))``).

    Arguments:
        t: ``(n,)`` increasing knot times.
        y: ``(..., n, 3)`` samples at the knots.
        M: ``(..., n, 3)`` second derivatives at the knots, or ``None`` to compute them.

    >>> t = np.array([0.0, 1.0, 3.0, 4.0])
    >>> h = CubicSpline(t, np.stack([t**3] * 3, -1))
    >>> [round(float(x), 9) for x in h(2.0)]  # t^3
    [8.0, 8.0, 8.0]
    """

    def __init__(self, t, y, M=None):
        self.t, self.y = t, y
        self.M = spline_second_derivatives(t, y) if M is None else M

    def __call__(self, t):
        knots = jnp.asarray(self.t)
        # held at the ends; ``where``, unlike ``clip``, keeps the slope 1 at the first knot itself
        t = jnp.where(t < knots[0], knots[0], jnp.where(t > knots[-1], knots[-1], t))
        i = jnp.clip(jnp.searchsorted(knots, t) - 1, 0, len(self.t) - 2)
        t0, t1 = knots[i], knots[i + 1]
        h = t1 - t0
        a, b = (t1 - t) / h, (t - t0) / h
        y, M = jnp.asarray(self.y), jnp.asarray(self.M)
        y0, y1, M0, M1 = y[..., i, :], y[..., i + 1, :], M[..., i, :], M[..., i + 1, :]
        return a * y0 + b * y1 + ((a**3 - a) * M0 + (b**3 - b) * M1) * h**2 / 6


def spline_second_derivatives(t, y):
    """The not-a-knot spline's second derivatives at the knots ``t`` (the third derivative
    continuous at the second and the last-but-one knot; natural, ``0`` at the ends, below four
    knots)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    M = np.zeros(y.shape)
    n = len(t)
    if n < 3:
        return M
    h = np.diff(t)
    slope = np.diff(y, axis=-2) / h[:, None]
    rhs = 6 * (slope[..., 1:, :] - slope[..., :-1, :])
    lower, diagonal, upper = h[1:-1].copy(), 2 * (h[:-1] + h[1:]), h[1:-1].copy()
    if n >= 4:  # M_0 and M_{n-1} eliminated by the not-a-knot conditions
        diagonal[0] += h[0] * (h[0] + h[1]) / h[1]
        upper[0] -= h[0] ** 2 / h[1]
        diagonal[-1] += h[-1] * (h[-1] + h[-2]) / h[-2]
        lower[-1] -= h[-1] ** 2 / h[-2]
    M[..., 1:-1, :] = _tridiagonal(lower, diagonal, upper, rhs)
    if n >= 4:
        M[..., 0, :] = ((h[0] + h[1]) * M[..., 1, :] - h[0] * M[..., 2, :]) / h[1]
        M[..., -1, :] = ((h[-1] + h[-2]) * M[..., -2, :] - h[-1] * M[..., -3, :]) / h[-2]
    return M


def _tridiagonal(lower, diagonal, upper, rhs):
    """Thomas's algorithm on ``rhs`` ``(..., n, m)`` (the matrix is diagonally dominant)."""
    n = len(diagonal)
    c, d = np.zeros(n), np.zeros(rhs.shape)
    c[0], d[..., 0, :] = upper[0] / diagonal[0] if n > 1 else 0.0, rhs[..., 0, :] / diagonal[0]
    for k in range(1, n):
        pivot = diagonal[k] - lower[k - 1] * c[k - 1]
        c[k] = upper[k] / pivot if k < n - 1 else 0.0
        d[..., k, :] = (rhs[..., k, :] - lower[k - 1] * d[..., k - 1, :]) / pivot
    for k in range(n - 2, -1, -1):
        d[..., k, :] -= c[k] * d[..., k + 1, :]
    return d


def hermite(s, h, y0, dy0, y1, dy1):
    """The cubic Hermite interpolant through ``(y0, dy0)`` and ``(y1, dy1)`` at the ends of an
    interval of length ``h``, at the fraction ``s`` in ``[0, 1]`` of it.

    >>> float(hermite(0.5, 2.0, 0.0, 0.0, 1.0, 0.0))  # halfway up a smooth step
    0.5
    """
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * y0
        + (s3 - 2 * s2 + s) * h * dy0
        + (3 * s2 - 2 * s3) * y1
        + (s3 - s2) * h * dy1
    )
