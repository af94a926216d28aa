"""The atmosphere's density along an orbit: Vallado's exponential model, or a sampled history.

Both are functions ``atmosphere(t, r) -> rho`` (kg/m^3) of the time and the inertial position,
as the field models are of theirs, so a user's own model (NRLMSIS sampled outside JAX, say)
fits the same place.
"""

from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from ..base._checks import check_finite, check_increasing, concrete
from ..base._pytree import pytree_dataclass
from ._orbits import EARTH_RADIUS

# Vallado, Fundamentals of Astrodynamics and Applications, 4th ed. (2013), table 8-4: base
# altitude (km), nominal density (kg/m^3) and scale height (km) of each band, from 0 to 1,000 km
# and above (CIRA-72 below 25 km, the U.S. Standard Atmosphere 1976 from 25 to 500 km, CIRA-72
# with an exospheric temperature of 1,000 K above)
VALLADO_TABLE = (
    (0, 1.225, 7.249), (25, 3.899e-2, 6.349), (30, 1.774e-2, 6.682), (40, 3.972e-3, 7.554),
    (50, 1.057e-3, 8.382), (60, 3.206e-4, 7.714), (70, 8.770e-5, 6.549), (80, 1.905e-5, 5.799),
    (90, 3.396e-6, 5.382), (100, 5.297e-7, 5.877), (110, 9.661e-8, 7.263), (120, 2.438e-8, 9.473),
    (130, 8.484e-9, 12.636), (140, 3.845e-9, 16.149), (150, 2.070e-9, 22.523), (180, 5.464e-10, 29.740),
    (200, 2.789e-10, 37.105), (250, 7.248e-11, 45.546), (300, 2.418e-11, 53.628), (350, 9.518e-12, 53.298),
    (400, 3.725e-12, 58.515), (450, 1.585e-12, 60.828), (500, 6.967e-13, 63.822), (600, 1.454e-13, 71.835),
    (700, 3.614e-14, 88.667), (800, 1.170e-14, 124.64), (900, 5.245e-15, 181.05), (1000, 3.019e-15, 268.00),
)  # fmt: skip


@pytree_dataclass
class ExponentialAtmosphere:
    """Vallado's exponential atmosphere: ``rho = rho_0 exp(-(h - h_0) / H)`` in the band of base
    altitude ``h_0`` below the altitude ``h = |r| - radius`` (a spherical Earth), with the band's
    nominal density ``rho_0`` and scale height ``H`` (``VALLADO_TABLE``; above 1,000 km the last
    band's). A static, mean atmosphere: no solar or geomagnetic activity, no day-night bulge; real
    densities at 400 km vary about tenfold over a solar cycle. It is continuous to within the
    table's rounding at the bands' edges (its slope is not).

    Arguments:
        table: ``(h_0 km, rho_0 kg/m^3, H km)`` rows, increasing in ``h_0`` (Vallado's by default).
        radius: the Earth's radius the altitude is taken from, m (``EARTH_RADIUS``).

    Raises:
        ValueError: for a table that is not finite, not positive where it must be, or whose
            base altitudes do not increase.

    >>> import jax.numpy as jnp
    >>> atmosphere = ExponentialAtmosphere()
    >>> f"{float(atmosphere(0.0, jnp.array([EARTH_RADIUS + 4.0e5, 0.0, 0.0]))):.3e}"  # kg/m^3 at 400 km
    '3.725e-12'
    """

    table: object = VALLADO_TABLE
    radius: object = EARTH_RADIUS
    event_ndim: ClassVar = {"table": 2, "radius": 0}

    def __post_init__(self):
        values = concrete(self.table)
        if values is None:
            return
        table = np.asarray(values[0], float)
        if table.ndim != 2 or table.shape[1] != 3 or len(table) < 1:
            raise ValueError(
                f"ExponentialAtmosphere.table must be rows (h_0, rho_0, H), got shape {table.shape}"
            )
        check_finite("ExponentialAtmosphere.table", table)
        if np.any(table[:, 1:] <= 0):
            row = int(np.flatnonzero((table[:, 1:] <= 0).any(axis=1))[0])
            raise ValueError(
                f"ExponentialAtmosphere.table's densities and scale heights must be positive, got row {row}: "
                f"{table[row].tolist()}"
            )
        check_increasing("ExponentialAtmosphere.table's base altitudes", "h_0", table[:, 0])
        object.__setattr__(self, "table", table)

    def __call__(self, t, r):
        """The density (kg/m^3) at the inertial positions ``r`` ``(..., 3)`` m (``t`` is unused)."""
        table = jnp.asarray(self.table)
        r = jnp.asarray(r)
        altitude = (jnp.sqrt(jnp.sum(r * r, axis=-1)) - self.radius) / 1e3  # km
        band = jnp.clip(jnp.searchsorted(table[:, 0], altitude, side="right") - 1, 0, len(table) - 1)
        base, density, height = (table[band, k] for k in range(3))
        return density * jnp.exp(-(altitude - base) / height)


@pytree_dataclass
class SampledAtmosphere:
    """A density history along the orbit, ``rho(t)`` sampled at increasing times and interpolated
    linearly in ``log rho`` (exact for an exponential between samples): the place for a model
    evaluated outside JAX, such as NRLMSIS through ``pymsis`` at the orbit's positions.

    Arguments:
        t: ``(n,)`` s after the run's epoch, increasing.
        rho: ``(n,)`` kg/m^3, positive.

    Raises:
        ValueError: for times that do not increase, or densities that are not positive and finite.

    >>> import numpy as np
    >>> atmosphere = SampledAtmosphere(np.array([0.0, 100.0]), np.array([1e-12, 4e-12]))
    >>> f"{float(atmosphere(50.0, None)):.3e}"  # the geometric mean halfway
    '2.000e-12'
    """

    t: object
    rho: object
    event_ndim: ClassVar = {"t": 1, "rho": 1}

    def __post_init__(self):
        values = concrete(self.t, self.rho)
        if values is None:
            return
        t, rho = (np.asarray(x, float) for x in values)
        if t.ndim != 1 or rho.shape != t.shape or len(t) < 2:
            raise ValueError(
                f"SampledAtmosphere needs t and rho of one shape (n,), n >= 2, got {t.shape}, {rho.shape}"
            )
        check_increasing("SampledAtmosphere", "t", t)
        check_finite("SampledAtmosphere.rho", rho)
        if np.any(rho <= 0):
            k = int(np.flatnonzero(rho <= 0)[0])
            raise ValueError(f"SampledAtmosphere.rho must be positive, got {rho[k]} at t = {t[k]}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "rho", rho)

    def __call__(self, t, r):
        """The density (kg/m^3) at ``t``, held at the ends outside the samples (``r`` is unused)."""
        return jnp.exp(jnp.interp(jnp.asarray(t), jnp.asarray(self.t), jnp.log(jnp.asarray(self.rho))))
