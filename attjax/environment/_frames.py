"""Frames: attjax's inertial frame, the Earth-fixed frame, and SGP4's TEME.

**Inertial** means the GCRF, realised here as J2000's mean equator and equinox (the frame
bias between them, 0.02 arcseconds, is neglected). Orbits, attitudes and fields are in it.

**Earth-fixed** (ECEF, for the geomagnetic field) is reached by ``A_EI = R3(GAST) N P``:

- ``P``, precession (IAU 1976: Lieske's angles ``zeta``, ``z``, ``theta``, in TT);
- ``N``, nutation, by the four largest terms of the IAU 1980 series (Meeus, *Astronomical
  Algorithms*, ch. 22: 0.5 arcseconds in longitude, 0.1 in obliquity);
- ``GAST = GMST + dpsi cos(eps)``, with GMST by the IAU 1982 formula (in UT1: see ``Epoch``).

Polar motion (under 0.5 arcseconds) is neglected. Against the full IAU 2006/2000A reduction
(ERFA's ``c2t06a``, at the same UT1 and without polar motion) the rotation is off by at most
0.15 arcseconds over 2000-2030 (measured in ``tests/test_frames.py``). Left at ``dut1 = 0``,
UT1 = UTC adds up to 13.5 arcseconds about the pole.

**TEME**, SGP4's frame, has the true equator and the mean equinox of date: ``r_TEME =
R3(-GMST) A_EI r`` (both frames are Earth-fixed after their own sidereal angle), and
``teme_to_inertial`` computes ``r = A_EI^T R3(GMST) r_TEME``.

Rotation matrices are frame rotations, as in the conventions: ``R3(a)`` takes components
into a frame turned by ``a`` about z, ``[[c, s, 0], [-s, c, 0], [0, 0, 1]]``.
"""

import jax.numpy as jnp

from ..base._pytree import pytree_dataclass
from ._time import Epoch

ARCSECOND = jnp.pi / (180.0 * 3600.0)
DEGREE = jnp.pi / 180.0
EARTH_ROTATION_RATE = 7.292115146706979e-5  # rad/s, the Earth's sidereal rate (IERS)


def _r1(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([o, z, z], -1), jnp.stack([z, c, s], -1), jnp.stack([z, -s, c], -1)], -2)


def _r2(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([c, z, -s], -1), jnp.stack([z, o, z], -1), jnp.stack([s, z, c], -1)], -2)


def _r3(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([c, s, z], -1), jnp.stack([-s, c, z], -1), jnp.stack([z, z, o], -1)], -2)


def gmst(epoch, t):
    """Greenwich mean sidereal time (IAU 1982), rad in ``[0, 2 pi)``, ``t`` s after ``epoch``.

    Arguments:
        epoch: an ``Epoch``.
        t: seconds after it, any shape.

    Returns:
        The angle, shaped as ``t``.

    >>> round(float(gmst(Epoch.of("2000-01-01T12:00:00Z"), 0.0)) * 180 / 3.141592653589793, 6)  # 18.697375 h
    280.460618
    """
    day, fraction = epoch.ut1_days(t)
    centuries = ((day - 2451545.0) + fraction) / 36525.0
    # the IAU 1982 polynomial, seconds; the day's own rotation (86,400 s per day) from the
    # fractions alone, so that the large Julian date never multiplies it
    seconds = (24110.54841 - 43200.0) + (
        8640184.812866 + (0.093104 - 6.2e-6 * centuries) * centuries
    ) * centuries
    seconds = seconds + 86400.0 * (jnp.mod(day, 1.0) + jnp.mod(fraction, 1.0))
    return jnp.mod(seconds * (2 * jnp.pi / 86400.0), 2 * jnp.pi)


def precession(epoch, t):
    """``P`` (IAU 1976), J2000 mean to mean of date, ``(..., 3, 3)``."""
    T = epoch.tt_centuries(t)
    zeta = (2306.2181 + (0.30188 + 0.017998 * T) * T) * T * ARCSECOND
    z = (2306.2181 + (1.09468 + 0.018203 * T) * T) * T * ARCSECOND
    theta = (2004.3109 - (0.42665 + 0.041833 * T) * T) * T * ARCSECOND
    return _r3(-z) @ _r2(theta) @ _r3(-zeta)


def nutation_angles(epoch, t):
    """``(dpsi, deps, eps0)``, rad: nutation in longitude and obliquity (the four largest IAU
    1980 terms) and the mean obliquity of date."""
    T = epoch.tt_centuries(t)
    node = (125.04452 - 1934.136261 * T) * DEGREE  # the Moon's ascending node
    sun = (280.4665 + 36000.7698 * T) * DEGREE  # the Sun's mean longitude
    moon = (218.3165 + 481267.8813 * T) * DEGREE  # the Moon's mean longitude
    dpsi = (
        -17.20 * jnp.sin(node) - 1.32 * jnp.sin(2 * sun) - 0.23 * jnp.sin(2 * moon) + 0.21 * jnp.sin(2 * node)
    )
    deps = (
        9.20 * jnp.cos(node) + 0.57 * jnp.cos(2 * sun) + 0.10 * jnp.cos(2 * moon) - 0.09 * jnp.cos(2 * node)
    )
    eps0 = (84381.448 - (46.8150 + (0.00059 - 0.001813 * T) * T) * T) * ARCSECOND
    return dpsi * ARCSECOND, deps * ARCSECOND, eps0


def nutation(epoch, t):
    """``N``, mean of date to true of date, ``(..., 3, 3)``, and the equation of the equinoxes
    ``dpsi cos(eps)`` (rad)."""
    dpsi, deps, eps0 = nutation_angles(epoch, t)
    eps = eps0 + deps
    return _r1(-eps) @ _r3(-dpsi) @ _r1(eps0), dpsi * jnp.cos(eps)


@pytree_dataclass
class EarthRotation:
    """The rotation from attjax's inertial frame to the Earth-fixed one (see the module notes),
    a function of ``t``, seconds after ``epoch``: ``A_EI(t) = R3(GAST) N P``.

    Arguments:
        epoch: the run's ``Epoch`` (or anything ``Epoch.of`` reads).

    Any function ``t -> (..., 3, 3)`` may stand in for it where a rotation is asked for.

    >>> import numpy as np
    >>> A = EarthRotation("2024-03-20T03:06:00Z")(0.0)
    >>> bool(np.allclose(A @ A.T, np.eye(3), atol=1e-15)), A.shape
    (True, (3, 3))
    """

    epoch: object

    def __post_init__(self):
        object.__setattr__(self, "epoch", Epoch.of(self.epoch))

    def __call__(self, t):
        t = jnp.asarray(t)
        N, equinoxes = nutation(self.epoch, t)
        return _r3(gmst(self.epoch, t) + equinoxes) @ N @ precession(self.epoch, t)


def teme_to_inertial(epoch, t, r):
    """SGP4's TEME components in attjax's inertial frame: ``A_EI^T R3(GMST) r = P^T N^T
    R3(-eqeq) r`` (the ``EarthRotation`` inverted, SGP4's sidereal angle reapplied, which
    leaves the equation of the equinoxes ``eqeq``).

    Arguments:
        epoch: the ``Epoch`` (or anything ``Epoch.of`` reads).
        t: seconds after it, shaped as ``r``'s leading axes (or a scalar).
        r: TEME components ``(..., 3)`` (a position or a velocity: the frame's own rotation,
            precession's 1e-12 rad/s, is neglected).

    Returns:
        The inertial components, ``(..., 3)``.

    >>> import numpy as np
    >>> r = teme_to_inertial(Epoch.of("2024-03-20"), 0.0, np.array([7.0e6, 0.0, 0.0]))
    >>> round(float(np.linalg.norm(r)) / 7.0e6, 12)
    1.0
    """
    epoch, t = Epoch.of(epoch), jnp.asarray(t)
    N, equinoxes = nutation(epoch, t)
    to_true_of_date = _r3(-equinoxes)  # TEME's mean equinox to the true one
    to_inertial = jnp.swapaxes(N @ precession(epoch, t), -1, -2) @ to_true_of_date
    return jnp.einsum("...ij,...j->...i", to_inertial, jnp.asarray(r))
