"""The seed paper's test case (Rodrigues & Zanardi, INPE 2004, figures 1-4) and its checks.

>>> state0, inertia = seed_case(asymmetric=True)
>>> round(float(inertia.Iy / inertia.Ix), 2)
0.95
"""

import jax.numpy as jnp
import numpy as np

from .dynamics._inertia import Inertia
from .dynamics._invariants import polhode_period as polhode_period  # the seed's exact period, kept here too
from .dynamics._quaternion import QuaternionState

SEED_IX = 0.39499  # kg km^2
SEED_IZ = 0.10307  # kg km^2
SEED_OMEGA0 = (0.0246, 0.01, 0.0)  # rad/s
SEED_Q0 = (0.0, 0.0, 0.0, 1.0)
SEED_ASYMMETRY = 0.95  # Iy / Ix of the seed's asymmetric case


def seed_case(asymmetric=False, r0=None, dtype=None):
    """The seed paper's test case: the body and initial state behind its figures 1-4.

    Arguments:
        asymmetric: ``False`` for the axisymmetric body (``Ix = Iy``), ``True`` for
            ``Iy = 0.95 Ix``.
        r0: overrides the seed's ``r0 = 0``, rad/s.
        dtype: the float dtype (the default float's when None).

    Returns:
        ``(QuaternionState, Inertia)``.

    >>> state, inertia = seed_case(asymmetric=True)
    >>> round(float(inertia.Iy / inertia.Ix), 12), state.omega.tolist()
    (0.95, [0.0246, 0.01, 0.0])
    """
    dtype = dtype or jnp.result_type(float)
    p0, q0, seed_r0 = SEED_OMEGA0
    omega0 = jnp.array([p0, q0, seed_r0 if r0 is None else r0], dtype)
    Iy = SEED_ASYMMETRY * SEED_IX if asymmetric else SEED_IX
    return QuaternionState(omega0, jnp.array(SEED_Q0, dtype)), Inertia(SEED_IX, Iy, SEED_IZ)


def period_and_amplitude(t, x):
    """The period and half peak-to-peak amplitude of a record ``x(t)``.

    Arguments:
        t: ``(n,)`` increasing times, s.
        x: ``(n,)`` the record.

    Returns:
        ``(period, amplitude)``: the mean spacing of upward mean-crossings (interpolated), NaN
        with fewer than two, and half of ``max(x) - min(x)``.

    >>> import numpy as np
    >>> t = np.linspace(0.0, 1000.0, 10_001)
    >>> [round(float(v), 3) for v in period_and_amplitude(t, 2.0 * np.sin(2 * np.pi * t / 100.0))]
    [100.0, 2.0]
    """
    t, x = np.asarray(t, float), np.asarray(x, float)
    y = x - 0.5 * (x.max() + x.min())
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    crossings = t[up] - y[up] * (t[up + 1] - t[up]) / (y[up + 1] - y[up])
    period = np.mean(np.diff(crossings)) if len(crossings) > 1 else np.nan
    return period, 0.5 * (x.max() - x.min())


def linear_plus_periodic(t, x, period):
    """Split a record ``x(t)`` into a secular rate and a periodic part.

    The rate is measured over the whole number of ``period`` in the record, so that the
    periodic part does not bias it (as a least-squares line would); the periodic part is what
    is left.

    Arguments:
        t: ``(n,)`` increasing times, s.
        x: ``(n,)`` the record.
        period: its period, s.

    Returns:
        ``(rate, (period, amplitude))``: the rate per second and ``period_and_amplitude`` of the
        remainder.

    >>> import numpy as np
    >>> t = np.linspace(0.0, 1000.0, 10_001)
    >>> rate, _ = linear_plus_periodic(t, 0.01 * t + np.sin(2 * np.pi * t / 100.0), 100.0)
    >>> round(float(rate), 6)
    0.01
    """
    t, x = np.asarray(t, float), np.asarray(x, float)
    span = np.floor((t[-1] - t[0]) / period) * period
    rate = (np.interp(t[0] + span, t, x) - x[0]) / span
    return rate, period_and_amplitude(t, x - x[0] - rate * (t - t[0]))
