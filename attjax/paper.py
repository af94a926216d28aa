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
    """``(QuaternionState, Inertia)`` of the seed's case; ``r0`` overrides its ``r0 = 0``."""
    dtype = dtype or jnp.result_type(float)
    p0, q0, seed_r0 = SEED_OMEGA0
    omega0 = jnp.array([p0, q0, seed_r0 if r0 is None else r0], dtype)
    Iy = SEED_ASYMMETRY * SEED_IX if asymmetric else SEED_IX
    return QuaternionState(omega0, jnp.array(SEED_Q0, dtype)), Inertia(SEED_IX, Iy, SEED_IZ)


def period_and_amplitude(t, x):
    """Period (mean spacing of upward mean-crossings, interpolated) and half peak-to-peak of ``x(t)``.

    Returns ``(nan, amplitude)`` when fewer than two crossings are seen.
    """
    t, x = np.asarray(t, float), np.asarray(x, float)
    y = x - 0.5 * (x.max() + x.min())
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    crossings = t[up] - y[up] * (t[up + 1] - t[up]) / (y[up + 1] - y[up])
    period = np.mean(np.diff(crossings)) if len(crossings) > 1 else np.nan
    return period, 0.5 * (x.max() - x.min())


def linear_plus_periodic(t, x, period):
    """Split ``x(t)`` into a secular rate and a periodic part: ``(rate, (period, amplitude))``.

    The rate is measured over the whole number of ``period`` in the record (so the periodic
    part does not bias it, as a least-squares line would); the periodic part is what is left.
    """
    t, x = np.asarray(t, float), np.asarray(x, float)
    span = np.floor((t[-1] - t[0]) / period) * period
    rate = (np.interp(t[0] + span, t, x) - x[0]) / span
    return rate, period_and_amplitude(t, x - x[0] - rate * (t - t[0]))
