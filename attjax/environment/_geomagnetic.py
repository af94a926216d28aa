"""The geomagnetic field: IGRF-14 by spherical harmonics, and a centred dipole.

**IGRF.** The field is ``B = -grad V`` of the potential

    V = a sum_{n=1}^{N} (a / r)^{n+1} sum_{m=0}^{n} (g_n^m cos m phi + h_n^m sin m phi) P_n^m(cos theta),

with ``a = 6371.2 km``, ``P_n^m`` the Schmidt semi-normalised associated Legendre functions,
in geocentric spherical coordinates of the Earth-fixed frame. The coefficients are IGRF-14's
(``data/IGRF14.shc``: Alken et al., *IGRF-14*, IAGA 2024, doi:10.5281/zenodo.14012302, as
the ``ppigrf`` package ships the table), linear in time between their 5-year epochs from
1900.0 to 2030.0 (the last interval is the secular-variation forecast); the epochs are the
first instants of their years, UTC.

Poles. ``P_n^m`` carries ``sin^m theta``, and ``B_phi`` divides by ``sin theta``. attjax writes
``sin^m theta (cos m phi, sin m phi)`` as the real and imaginary parts of ``((x + i y) /
r)^m`` and ``P_n^m / sin^m theta`` by the usual recursion in ``n`` (a polynomial in ``cos
theta``), so that ``V`` is a smooth function of the Cartesian position and ``B`` its
gradient (``jax.grad``): finite and continuous at the poles, where no division by ``sin
theta`` is made.

Frames and time. Positions come in attjax's inertial frame, turn into the Earth-fixed one by
the field's ``rotation`` (``EarthRotation(epoch)`` by default, or any function ``t -> (...,
3, 3)``), and the field turns back. The coefficients' time is the epoch's UTC plus ``t``.
Fields are in tesla.
"""

import functools
import pathlib
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from ..base._pytree import pytree_dataclass, static_functions
from ._frames import EarthRotation
from ._time import Epoch, _julian_day

IGRF_RADIUS = 6371.2e3  # m, the model's reference radius
IGRF_FILE = pathlib.Path(__file__).parent / "data" / "IGRF14.shc"
NANOTESLA = 1e-9


def _set_epoch_and_rotation(field):
    """A field model's ``Epoch`` (read by ``Epoch.of``) and its default rotation, the
    ``EarthRotation`` of that epoch, set on the frozen ``field``; returns the epoch."""
    epoch = Epoch.of(field.epoch)
    object.__setattr__(field, "epoch", epoch)
    if field.rotation is None:
        object.__setattr__(field, "rotation", EarthRotation(epoch))
    return epoch


@functools.cache
def igrf_table(path=IGRF_FILE):
    """``(julian_dates (K,), g (K, 14, 14), h (K, 14, 14))``: the IGRF table's epochs (UTC Julian
    dates of their years' first instants) and Gauss coefficients, nT, indexed ``[k, n, m]``."""
    rows = [line.split() for line in pathlib.Path(path).read_text().splitlines() if not line.startswith("#")]
    n_max = int(rows[0][1])
    years = [float(y) for y in rows[1]]
    g = np.zeros((len(years), n_max + 1, n_max + 1))
    h = np.zeros_like(g)
    for row in rows[2:]:
        n, m = int(row[0]), int(row[1])
        (g if m >= 0 else h)[:, n, abs(m)] = [float(x) for x in row[2:]]
    days = np.array([_julian_day(int(y), 1, 1) for y in years])
    return days, g, h


@functools.cache
def _recursion(n_max):
    """The Schmidt recursion's constants, per order ``m`` (numpy ``(n_max + 1,)`` each):
    ``P_m^m / sin^m theta``, and for each degree ``n`` the factors of ``P_{n-1}^m`` (times
    ``cos theta``) and ``P_{n-2}^m`` (zero where ``n <= m``; ``P_{m+1}^m = sqrt(2m + 1) cos
    theta P_m^m``)."""
    m = np.arange(n_max + 1)
    sectoral = np.cumprod(np.r_[1.0, 1.0, np.sqrt((2 * m[2:] - 1) / (2 * m[2:]))])[: n_max + 1]
    previous, before = np.zeros((n_max + 1, n_max + 1)), np.zeros((n_max + 1, n_max + 1))
    for n in range(1, n_max + 1):
        for k in range(n):  # orders below n
            if n == k + 1:
                previous[n, k] = np.sqrt(2 * k + 1)
            else:
                scale = 1 / np.sqrt(n * n - k * k)
                previous[n, k], before[n, k] = (2 * n - 1) * scale, np.sqrt((n - 1) ** 2 - k * k) * scale
    return sectoral, previous, before


def spherical_harmonic_potential(g, h, x, y, z, n_max):
    """``V / a`` at the Earth-fixed position ``(x, y, z)`` in units of ``a``, for Gauss
    coefficients ``g``, ``h`` ``(..., n_max + 1, n_max + 1)`` (``[n, m]``), as smooth functions
    of the position (see the module notes): ``B = -grad V`` in the coefficients' unit. The
    recursion runs over the degrees, all orders at once (a vector over ``m``)."""
    r = jnp.sqrt(x * x + y * y + z * z)
    inverse = 1 / r
    mu, xi, eta = ((v * inverse)[..., None] for v in (z, x, y))
    # sin^m theta (cos m phi, sin m phi) = ((xi + i eta))^m, m = 0..n_max
    C, S = [jnp.ones_like(xi)], [jnp.zeros_like(xi)]
    for _ in range(n_max):
        C, S = C + [C[-1] * xi - S[-1] * eta], S + [C[-1] * eta + S[-1] * xi]
    C, S = jnp.concatenate(C, -1), jnp.concatenate(S, -1)
    sectoral, previous, before = _recursion(n_max)
    orders = np.arange(n_max + 1)
    V = jnp.zeros_like(r)
    older = jnp.zeros_like(C)
    current = jnp.where(orders == 0, 1.0, 0.0) * jnp.ones_like(C)  # degree 0
    power = inverse  # (a / r)^(n + 1)
    for n in range(1, n_max + 1):
        # P_n^m / sin^m for every m: the recursion below the diagonal, the sectoral value on it
        nxt = previous[n] * mu * current - before[n] * older
        nxt = jnp.where(orders == n, sectoral, nxt)
        older, current = current, nxt
        power = power * inverse
        V = V + power * jnp.sum(current * (g[..., n, :] * C + h[..., n, :] * S), -1)
    return V


@pytree_dataclass
class IGRF:
    """The IGRF-14 geomagnetic field (see the module notes), evaluated in JAX: batched, and
    differentiable in position and time.

    Arguments:
        epoch: the run's epoch (``t = 0``): an ``Epoch`` or anything ``Epoch.of`` reads, within
            the model's span, 1900 to 2030 (later ``t`` give NaN).
        degree: the highest degree of the expansion, 1 to 13.
        rotation: inertial to Earth-fixed, a function of ``t``; ``EarthRotation(epoch)`` by
            default.

    Attributes:
        knots: the table's epochs, s after ``epoch``; ``g``, ``h``: its Gauss coefficients (nT),
            ``(K, degree + 1, degree + 1)``, indexed ``[k, n, m]``.

    Raises:
        ValueError: for a degree outside 1-13, or an epoch outside the model's span.

    >>> import jax.numpy as jnp
    >>> field = IGRF("2025-01-01")
    >>> B = field.earth_fixed(0.0, jnp.array([6371.2e3, 0.0, 0.0]))  # on the equator, 0 E
    >>> [round(float(x) * 1e9) for x in B]  # tesla -> nT
    [16088, -1930, 27554]
    """

    epoch: object
    degree: int = 13
    rotation: object = static_functions(default=None)
    knots: object = None
    g: object = None
    h: object = None
    event_ndim: ClassVar = {"epoch": None, "degree": 0, "rotation": None, "knots": 1, "g": 3, "h": 3}

    def __post_init__(self):
        epoch = _set_epoch_and_rotation(self)
        if isinstance(self.degree, bool) or not isinstance(self.degree, int) or not 1 <= self.degree <= 13:
            raise ValueError(f"IGRF.degree must be an integer from 1 to 13, got {self.degree!r}")
        days, g, h = igrf_table()
        jd = float(epoch.julian_date_utc())
        if not days[0] <= jd <= days[-1]:
            raise ValueError(f"IGRF-14 spans 1900.0 to 2030.0, got an epoch at Julian date {jd:.1f} (UTC)")
        # the table's epochs from this one, in seconds: exact in float64, and close in float32
        knots = (days - float(epoch.day)) * 86400.0 - float(epoch.seconds)
        size = self.degree + 1
        for name, value in (("knots", knots), ("g", g[:, :size, :size]), ("h", h[:, :size, :size])):
            object.__setattr__(self, name, value)

    def coefficients(self, t):
        """``(g, h)`` ``(..., degree + 1, degree + 1)`` (nT) at ``t`` s after the epoch: linear
        in time between the table's epochs, NaN outside them."""
        t = jnp.asarray(t)
        knots = jnp.asarray(self.knots, jnp.result_type(t, float))
        k = jnp.clip(jnp.searchsorted(knots, t, side="right") - 1, 0, knots.shape[-1] - 2)
        w = (t - knots[k]) / (knots[k + 1] - knots[k])
        w = jnp.where((t >= knots[0]) & (t <= knots[-1]), w, jnp.nan)[..., None, None]
        g, h = jnp.asarray(self.g, w.dtype), jnp.asarray(self.h, w.dtype)
        return g[k] + w * (g[k + 1] - g[k]), h[k] + w * (h[k + 1] - h[k])

    def earth_fixed(self, t, r):
        """The field (T) at the Earth-fixed positions ``r`` ``(..., 3)`` (m), in Earth-fixed
        components, at ``t`` s after the epoch."""
        return _igrf_earth_fixed(self, jnp.asarray(t), jnp.asarray(r))

    def __call__(self, t, r):
        """The field (T) at the inertial positions ``r`` ``(..., 3)`` (m), in inertial
        components, at ``t`` s after the epoch."""
        return _inertial_field(self, jnp.asarray(t), jnp.asarray(r))


@jax.jit
def _igrf_earth_fixed(field, t, r):
    g, h = field.coefficients(t)
    r = r / IGRF_RADIUS
    degree = np.shape(field.g)[-1] - 1  # static: the table's shape

    def potential(x, y, z):
        return jnp.sum(spherical_harmonic_potential(g, h, x, y, z, degree))

    gradient = jax.grad(potential, (0, 1, 2))(r[..., 0], r[..., 1], r[..., 2])
    return -NANOTESLA * jnp.stack(gradient, -1)


@jax.jit
def _inertial_field(field, t, r):
    """A field model's ``earth_fixed`` at inertial positions, in inertial components."""
    A = field.rotation(t)
    r_earth = jnp.einsum("...ij,...j->...i", A, r)
    return jnp.einsum("...ji,...j->...i", A, field.earth_fixed(t, r_earth))


@pytree_dataclass
class DipoleField:
    """A centred dipole: IGRF's first degree, ``B = a^3 (3 (g . r_hat) r_hat - g) / r^3`` in the
    Earth-fixed frame, with ``g = (g_1^1, h_1^1, g_1^0)`` (the same field as ``IGRF(degree=1)``,
    in closed form). Its coefficients are held at their values at the epoch.

    Arguments:
        epoch: the run's epoch (anything ``Epoch.of`` reads).
        coefficients: ``(g10, g11, h11)``, nT; by default IGRF-14's at the epoch.
        rotation: inertial to Earth-fixed, a function of ``t``; ``EarthRotation(epoch)`` by
            default.
        radius: the reference radius ``a``, m (IGRF's, 6,371.2 km).

    Raises:
        ValueError: for coefficients that are not three finite numbers.

    >>> field = DipoleField("2025-01-01")
    >>> [round(float(x)) for x in field.coefficients]  # nT
    [-29350, -1410, 4546]
    """

    epoch: object
    coefficients: object = None
    rotation: object = static_functions(default=None)
    radius: object = IGRF_RADIUS
    event_ndim: ClassVar = {"epoch": None, "coefficients": 1, "rotation": None, "radius": 0}

    def __post_init__(self):
        epoch = _set_epoch_and_rotation(self)
        if self.coefficients is None:
            g, h = (np.asarray(x) for x in IGRF(epoch, degree=1).coefficients(0.0))
            object.__setattr__(self, "coefficients", np.array([g[1, 0], g[1, 1], h[1, 1]]))
        values = np.asarray(self.coefficients, float)
        if values.shape[-1:] != (3,) or not np.all(np.isfinite(values)):
            raise ValueError(
                f"DipoleField.coefficients must be 3 finite numbers (g10, g11, h11), got {values}"
            )

    def earth_fixed(self, t, r):
        """The field (T) at the Earth-fixed positions ``r`` ``(..., 3)`` (m), Earth-fixed."""
        g10, g11, h11 = (self.coefficients[..., k] for k in range(3))
        m = jnp.stack([g11, h11, g10], -1) * (NANOTESLA * self.radius**3)
        r = jnp.asarray(r)
        r2 = jnp.sum(r * r, -1, keepdims=True)
        along = jnp.sum(m * r, -1, keepdims=True)
        return (3 * along * r / r2 - m) / (r2 * jnp.sqrt(r2))

    def __call__(self, t, r):
        """The field (T) at the inertial positions ``r`` ``(..., 3)`` (m), inertial."""
        return _inertial_field(self, jnp.asarray(t), jnp.asarray(r))
