"""The seed paper's test case (Rodrigues & Zanardi, INPE 2004, figures 1-4) and its checks.

>>> state0, inertia = seed_case(asymmetric=True)
>>> round(float(inertia.Iy / inertia.Ix), 2)
0.95
"""

import jax.numpy as jnp
import numpy as np

from ._inertia import Inertia
from ._quaternion import QuaternionState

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


def polhode_period(inertia, omega0):
    """Exact period of ``omega(t)`` for an asymmetric body: ``4 K(k^2) / |lambda|``.

    Uses the relabelling of the exact solution (axis 3 carries ``dn``) and the AGM for
    ``K``; an independent check of the RK4 runs. Not defined at the separatrix.
    """
    moments = np.array([inertia.Ix, inertia.Iy, inertia.Iz], float)
    m = moments * np.asarray(omega0, float)
    G2, twoE = m @ m, m @ np.asarray(omega0, float)
    order = np.argsort(moments)
    if G2 <= twoE * moments[order[1]]:  # circulation about the minor axis
        order = order[::-1]
    J, ms = moments[order], m[order]
    D = [sum(ms[i] ** 2 * (J[i] - J[j]) / J[i] for i in range(3) if i != j) for j in range(3)]
    k2 = (J[1] - J[0]) * (-D[2]) / ((J[2] - J[1]) * D[0])
    lam = np.sqrt((J[2] - J[1]) * D[0] / (J[0] * J[1] * J[2]))
    a, b = 1.0, np.sqrt(1 - k2)
    for _ in range(40):
        a, b = 0.5 * (a + b), np.sqrt(a * b)
    return 4 * (np.pi / (2 * a)) / lam
