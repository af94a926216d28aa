"""Orbits: where the spacecraft is at ``t``, for every torque that needs it.

An orbit offers ``position(t)`` and ``velocity(t)`` (m, m/s, inertial: see ``_frames``), its
central body's ``mu`` and the orbit frame ``frame(t)``; its elements may carry the ensemble's
batch axes (one orbit per body). ``CircularOrbit`` is the special case that the
gravity-gradient torque is fastest on; ``KeplerOrbit`` is any ellipse, with J2's secular drift
if asked.
"""

from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from ..base._checks import check_finite, check_increasing, concrete, first_bad, where_text
from ..base._pytree import batch_shape_of, pytree_dataclass
from ..base._spline import hermite
from ._frames import teme_to_inertial
from ._time import SECONDS_PER_DAY, Epoch

EARTH_MU = 3.986004418e14
"""The Earth's gravitational parameter, m^3/s^2 (EGM 96; the orbits' default)."""
EARTH_RADIUS = 6.378137e6
"""m, WGS 84's equatorial radius: the least radius of an orbit about ``EARTH_MU``, and J2's."""
EARTH_J2 = 1.08262668e-3
"""The Earth's second zonal harmonic (EGM 96, unnormalised), for ``KeplerOrbit(j2=EARTH_J2)``."""


def unit(v):
    """``v / |v|`` along the last axis."""
    return v / jnp.linalg.norm(v, axis=-1, keepdims=True)


def orbit_frame(r_hat, h_hat):
    """The local orbit frame ``A_ON`` of the radial direction ``r_hat`` ``(..., 3)`` and the orbit
    normal ``h_hat`` (broadcast against it): rows ``h_hat x r_hat``, ``-h_hat``, ``-r_hat``."""
    h = jnp.broadcast_to(h_hat, r_hat.shape)
    return jnp.stack([jnp.cross(h, r_hat), -h, -r_hat], -2)


def _check_positive(name, value):
    bad = ~(value > 0)
    if bad.any():
        i = first_bad(bad)
        raise ValueError(f"{name} must be positive, got {value[i] if value.ndim else value}{where_text(i)}")


@pytree_dataclass
class CircularOrbit:
    """A circular Keplerian orbit: the spacecraft's direction from the central body at any ``t``.

    The argument of latitude is ``u = arg_lat0 + n t`` with ``n = sqrt(mu / radius^3)``. It
    offers ``radial(t)``, ``normal()``, ``position(t)``, ``velocity(t)``, the orbit frame
    ``frame(t)`` (rows: along-track, minus the orbit normal, nadir), ``mean_motion`` and
    ``period``. Each element may be an array carrying the ensemble's batch axes.

    Arguments:
        radius: m. About the Earth (``mu = EARTH_MU``) at least ``EARTH_RADIUS`` (6,378,137 m):
            a smaller one lies inside the planet (a radius of 1 km, a mistake for 7,000 km, makes
            the torque 3e11 times too large). Other ``mu`` take any positive radius.
        inclination: rad.
        raan: the right ascension of the ascending node, rad.
        arg_lat0: the argument of latitude at ``t = 0``, rad.
        mu: the gravitational parameter, m^3/s^2 (the Earth's by default).

    Raises:
        ValueError: for elements that are not finite, a radius or ``mu`` that is not positive,
            or a radius inside the Earth.

    >>> orbit = CircularOrbit(7.0e6)
    >>> round(float(orbit.period), 3)
    5828.517
    >>> orbit.radial(0.0).tolist()
    [1.0, 0.0, 0.0]
    """

    radius: object
    inclination: object = 0.0
    raan: object = 0.0
    arg_lat0: object = 0.0
    mu: object = EARTH_MU
    event_ndim: ClassVar = {"radius": 0, "inclination": 0, "raan": 0, "arg_lat0": 0, "mu": 0}

    def __post_init__(self):
        values = concrete(self.radius, self.inclination, self.raan, self.arg_lat0, self.mu)
        if values is None:
            return
        for field, value in zip(self.event_ndim, values, strict=True):
            check_finite(f"CircularOrbit.{field}", value)
        _check_positive("CircularOrbit.radius", values[0])
        _check_positive("CircularOrbit.mu", values[4])
        radius, mu = np.broadcast_arrays(values[0], values[4])
        inside = (mu == EARTH_MU) & (radius < EARTH_RADIUS)
        if inside.any():
            i = first_bad(inside)
            radius = radius[i] if radius.ndim else radius
            raise ValueError(
                f"CircularOrbit.radius must be at least the Earth's radius, {EARTH_RADIUS:.0f} m, about "
                f"the Earth (mu = EARTH_MU), got {float(radius):g} m{where_text(i)}: inside the planet "
                "(radius is in metres, from the Earth's centre)"
            )
        batch_shape_of(self)

    @property
    def mean_motion(self):
        """``n = sqrt(mu / R^3)``, rad/s."""
        return jnp.sqrt(self.mu / jnp.asarray(self.radius) ** 3)

    @property
    def period(self):
        """``2 pi / n``, s."""
        return 2 * jnp.pi / self.mean_motion

    def radial(self, t):
        """``r_hat`` (inertial), the unit vector from the Earth's centre to the spacecraft, ``(..., 3)``."""
        u = self.arg_lat0 + self.mean_motion * jnp.asarray(t)
        cu, su = jnp.cos(u), jnp.sin(u)
        co, so = jnp.cos(self.raan), jnp.sin(self.raan)
        ci, si = jnp.cos(self.inclination), jnp.sin(self.inclination)
        return jnp.stack(jnp.broadcast_arrays(co * cu - so * su * ci, so * cu + co * su * ci, su * si), -1)

    def normal(self):
        """``h_hat`` (inertial), the orbit normal along ``r x v``, ``(..., 3)``."""
        co, so = jnp.cos(self.raan), jnp.sin(self.raan)
        ci, si = jnp.cos(self.inclination), jnp.sin(self.inclination)
        return jnp.stack(jnp.broadcast_arrays(so * si, -co * si, ci), -1)

    def position(self, t):
        """Position (m, inertial), ``(..., 3)``."""
        return jnp.asarray(self.radius)[..., None] * self.radial(t)

    def velocity(self, t):
        """Velocity (m/s, inertial), ``R n h_hat x r_hat``, ``(..., 3)``."""
        scale = (jnp.asarray(self.radius) * self.mean_motion)[..., None]
        return scale * jnp.cross(jnp.broadcast_to(self.normal(), self.radial(t).shape), self.radial(t))

    def frame(self, t):
        """The local orbit frame's attitude ``A_ON`` (inertial to orbit), ``(..., 3, 3)``: rows
        ``o1 = h_hat x r_hat`` (along-track, roll), ``o2 = -h_hat`` (pitch), ``o3 = -r_hat``
        (nadir, yaw). A body whose attitude is ``A_BO A_ON`` has ``A_BO`` relative to it."""
        return orbit_frame(self.radial(t), self.normal())


KEPLER_ITERATIONS = 12  # Newton's, from Danby's start: to rounding for e <= 0.999 (test_orbits)


@jax.custom_jvp
def eccentric_anomaly(M, e):
    """The eccentric anomaly ``E`` of Kepler's equation ``E - e sin E = M`` (rad), for ``0 <= e
    < 1``, by Newton's method from Danby's start ``M + 0.85 e sign(sin M)``, a fixed number of
    iterations (``KEPLER_ITERATIONS``), so that it vectorises and traces once. Its derivatives
    are the implicit function's: ``dE = (dM + sin E de) / (1 - e cos E)``.

    Arguments:
        M: the mean anomaly, rad, any shape (any number of turns).
        e: the eccentricity, broadcast against ``M``.

    Returns:
        ``E``, rad, continuous in ``M`` (the turns of ``M`` are kept).

    >>> import jax.numpy as jnp
    >>> E = eccentric_anomaly(jnp.array([0.3, 5.0, 40.0]), 0.6)
    >>> bool(jnp.allclose(E - 0.6 * jnp.sin(E), jnp.array([0.3, 5.0, 40.0]), rtol=0, atol=1e-14))
    True
    """
    M, e = jnp.broadcast_arrays(jnp.asarray(M), jnp.asarray(e, jnp.result_type(M, float)))
    turns = jnp.round(M / (2 * jnp.pi)) * (2 * jnp.pi)
    m = M - turns  # in [-pi, pi]
    E = m + 0.85 * e * jnp.sign(jnp.sin(m))
    for _ in range(KEPLER_ITERATIONS):
        E = E - (E - e * jnp.sin(E) - m) / (1 - e * jnp.cos(E))
    return E + turns


@eccentric_anomaly.defjvp
def _eccentric_anomaly_jvp(primals, tangents):
    (M, e), (dM, de) = primals, tangents
    E = eccentric_anomaly(M, e)
    return E, (dM + jnp.sin(E) * de) / (1 - e * jnp.cos(E))


@pytree_dataclass
class KeplerOrbit:
    """An elliptic Keplerian orbit, with the secular drift of J2 if asked: the spacecraft's
    position and velocity at any ``t``.

    The mean anomaly is ``M = M0 + M' t``, solved for the eccentric anomaly
    (``eccentric_anomaly``), and the position is ``a (cos E - e) P + a sqrt(1 - e^2) sin E Q``
    with ``P``, ``Q`` the perifocal unit vectors of ``raan``, ``argp`` and ``inclination``.
    Without ``j2``, ``M' = n = sqrt(mu / a^3)`` and the ellipse is fixed. With it, the node,
    the perigee and the mean anomaly drift at the secular rates of the oblate central body
    (Vallado, *Fundamentals of Astrodynamics and Applications*, 4th ed., eq. 9-41), with ``p =
    a (1 - e^2)`` and ``k = 3/2 J2 (R / p)^2 n``:
    ``raan' = -k cos i``, ``argp' = k (2 - 5/2 sin^2 i)``, ``M' = n + k sqrt(1 - e^2) (1 -
    3/2 sin^2 i)``. The short-period terms (tens of km for J2) are not modelled.

    ``velocity(t)`` is the position's derivative (the drift included). The orbit frame
    ``frame(t)`` has rows ``h x r_hat`` (roll), ``-h`` (pitch) and ``-r_hat`` (nadir), as
    ``CircularOrbit``'s. Each element may be an array carrying the ensemble's batch axes.

    Arguments:
        a: the semi-major axis, m.
        e: the eccentricity, ``0 <= e < 1``.
        inclination, raan, argp: rad.
        M0: the mean anomaly at ``t = 0``, rad.
        mu: the gravitational parameter, m^3/s^2 (the Earth's, ``EARTH_MU``, by default).
        j2: the central body's J2 (``EARTH_J2`` for the Earth), or ``None`` for none.
        body_radius: the central body's radius, m (``EARTH_RADIUS`` by default): J2's reference
            radius, and the least perigee.

    Raises:
        ValueError: for elements that are not finite, ``e`` outside ``[0, 1)``, ``a``, ``mu``
            or ``body_radius`` that are not positive, or a perigee ``a (1 - e)`` inside the
            central body.

    >>> orbit = KeplerOrbit(7.0e6, 0.01, 0.9, 0.3, 0.5, 0.0)
    >>> round(float(jnp.linalg.norm(orbit.position(0.0))), 3)  # perigee: a (1 - e)
    6930000.0
    >>> sso = KeplerOrbit(7.078e6, 0.0, 98.19 * jnp.pi / 180, 0.0, 0.0, 0.0, j2=EARTH_J2)
    >>> round(float(sso.rates()[0]) * 86400 * 180 / jnp.pi, 3)  # deg/day: sun-synchronous
    0.986
    """

    a: object
    e: object
    inclination: object = 0.0
    raan: object = 0.0
    argp: object = 0.0
    M0: object = 0.0
    mu: object = EARTH_MU
    j2: object = None
    body_radius: object = EARTH_RADIUS
    event_ndim: ClassVar = {name: 0 for name in ("a", "e", "inclination", "raan", "argp", "M0", "mu", "j2",
                                                 "body_radius")}  # fmt: skip

    def __post_init__(self):
        names = ("a", "e", "inclination", "raan", "argp", "M0", "mu", "body_radius")
        values = concrete(*(getattr(self, name) for name in names))
        j2 = None if self.j2 is None else concrete(self.j2)
        if values is None or (self.j2 is not None and j2 is None):
            return
        for name, value in zip(names, values, strict=True):
            check_finite(f"KeplerOrbit.{name}", value)
        if j2 is not None:
            check_finite("KeplerOrbit.j2", j2[0])
        a, e, mu, radius = values[0], values[1], values[6], values[7]
        for name, value in (("a", a), ("mu", mu), ("body_radius", radius)):
            _check_positive(f"KeplerOrbit.{name}", value)
        bad = (e < 0) | (e >= 1)
        if bad.any():
            i = first_bad(bad)
            raise ValueError(
                f"KeplerOrbit.e must be in [0, 1) (an ellipse), got {e[i] if e.ndim else e}{where_text(i)}"
            )
        perigee, radius = np.broadcast_arrays(a * (1 - e), radius)
        inside = perigee < radius
        if inside.any():
            i = first_bad(inside)
            perigee, radius = (float(x[i] if x.ndim else x) for x in (perigee, radius))
            raise ValueError(
                f"KeplerOrbit's perigee a (1 - e) = {perigee:g} m lies inside the central body (radius "
                f"{radius:g} m){where_text(i)}: a is in metres, from the body's centre"
            )
        batch_shape_of(self)

    @property
    def mean_motion(self):
        """``n = sqrt(mu / a^3)``, rad/s (the two-body rate)."""
        return jnp.sqrt(self.mu / jnp.asarray(self.a) ** 3)

    @property
    def period(self):
        """``2 pi / n``, s (the two-body period)."""
        return 2 * jnp.pi / self.mean_motion

    def rates(self):
        """``(raan', argp', M')``, rad/s: J2's secular rates (zero without ``j2``) and the mean
        motion."""
        n = self.mean_motion
        if self.j2 is None:
            zero = jnp.zeros_like(n)
            return zero, zero, n
        e, i = jnp.asarray(self.e), jnp.asarray(self.inclination)
        p = jnp.asarray(self.a) * (1 - e * e)
        k = 1.5 * self.j2 * (self.body_radius / p) ** 2 * n
        s2 = jnp.sin(i) ** 2
        return -k * jnp.cos(i), k * (2 - 2.5 * s2), n + k * jnp.sqrt(1 - e * e) * (1 - 1.5 * s2)

    def _perifocal(self, t, raan_rate, argp_rate):
        """``(P, Q, W)`` at ``t``: the unit vectors to the perigee, 90 degrees ahead of it in the
        plane, and along the orbit normal, each ``(..., 3)``, for the node's and the perigee's
        rates (``rates``)."""
        t = jnp.asarray(t)
        raan, argp, i = self.raan + raan_rate * t, self.argp + argp_rate * t, jnp.asarray(self.inclination)
        cO, sO, cw, sw, ci, si = (
            jnp.cos(raan),
            jnp.sin(raan),
            jnp.cos(argp),
            jnp.sin(argp),
            jnp.cos(i),
            jnp.sin(i),
        )
        P = (cO * cw - sO * sw * ci, sO * cw + cO * sw * ci, sw * si)
        Q = (-cO * sw - sO * cw * ci, -sO * sw + cO * cw * ci, cw * si)
        W = (sO * si, -cO * si, ci)
        return tuple(jnp.stack(jnp.broadcast_arrays(*v), -1) for v in (P, Q, W))

    def position(self, t):
        """Position (m, inertial), ``(..., 3)``."""
        t = jnp.asarray(t)
        raan_rate, argp_rate, mean_rate = self.rates()
        E = eccentric_anomaly(self.M0 + mean_rate * t, self.e)
        a, e = jnp.asarray(self.a), jnp.asarray(self.e)
        P, Q, _ = self._perifocal(t, raan_rate, argp_rate)
        x, y = a * (jnp.cos(E) - e), a * jnp.sqrt(1 - e * e) * jnp.sin(E)
        return x[..., None] * P + y[..., None] * Q

    def velocity(self, t):
        """Velocity (m/s, inertial), ``(..., 3)``: the derivative of ``position``."""
        t = jnp.asarray(t, jnp.result_type(self.a, float))
        return jax.jvp(self.position, (t,), (jnp.ones_like(t),))[1]

    def radial(self, t):
        """``r_hat`` (inertial), ``(..., 3)``."""
        return unit(self.position(t))

    def normal(self, t=0.0):
        """``h_hat`` (inertial), the orbit normal along ``r x v``, at ``t`` (it drifts with J2)."""
        return self._perifocal(t, *self.rates()[:2])[2]

    def frame(self, t):
        """The local orbit frame's attitude ``A_ON`` (inertial to orbit), ``(..., 3, 3)``: rows
        ``h_hat x r_hat``, ``-h_hat``, ``-r_hat``, as ``CircularOrbit.frame``."""
        return orbit_frame(self.radial(t), self.normal(t))


def _check_tle(line1, line2):
    """``ValueError`` naming the line of a TLE that is not one: 69 characters, starting ``1 `` and
    ``2 `` with one satellite number, and each line's checksum (its digits, and 1 per minus
    sign, modulo 10) in its last column."""
    refused = "SGP4 cannot read this TLE:"
    for k, line in enumerate((line1, line2), 1):
        if not isinstance(line, str) or len(line.rstrip()) != 69 or not line.startswith(f"{k} "):
            raise ValueError(f"{refused} line {k} must be 69 characters starting '{k} ', got {line!r}")
        total = sum(int(c) if c.isdigit() else c == "-" for c in line[:68]) % 10
        if not line[68].isdigit() or total != int(line[68]):
            raise ValueError(f"{refused} line {k}'s checksum is {total}, not {line[68]!r}")
    if line1[2:7] != line2[2:7]:
        raise ValueError(f"{refused} its lines are of satellites {line1[2:7]!r} and {line2[2:7]!r}")


@pytree_dataclass
class EphemerisOrbit:
    """An orbit given by samples of its position and velocity, interpolated by cubic Hermite
    segments: on each interval the cubic through both ends' positions and velocities (exact
    for cubic motion; for an orbit sampled every ``h`` seconds the error is about ``h^4 a n^4 /
    384``: 0.02 m at 30 s in LEO). Outside the samples' times it is NaN, which a run's status
    reports.

    Arguments:
        t: the sample times, s after the run's epoch, ``(N,)``, increasing, ``N >= 2``.
        r: positions, m, inertial, ``(..., N, 3)`` (leading axes: one ephemeris per body).
        v: velocities, m/s, ``(..., N, 3)``.
        mu: the central body's gravitational parameter, m^3/s^2 (for gravity gradient).

    Raises:
        ValueError: for times that do not increase, fewer than 2 samples, shapes that do not
            match, or values that are not finite.

    >>> import numpy as np
    >>> circle = CircularOrbit(7.0e6)
    >>> t = np.arange(0.0, 600.0, 30.0)
    >>> ephemeris = EphemerisOrbit(t, circle.position(t), circle.velocity(t))
    >>> bool(np.abs(ephemeris.position(100.0) - circle.position(100.0)).max() < 0.1)  # m
    True
    """

    t: object
    r: object
    v: object
    mu: object = EARTH_MU
    event_ndim: ClassVar = {"t": 1, "r": 2, "v": 2, "mu": 0}

    def __post_init__(self):
        values = concrete(self.t, self.r, self.v, self.mu)
        if values is None:
            return
        t, r, v, mu = values
        if t.ndim != 1 or len(t) < 2:
            raise ValueError(f"EphemerisOrbit.t must be 1-D with at least 2 samples, got shape {t.shape}")
        for name, x in (("r", r), ("v", v)):
            if x.ndim < 2 or x.shape[-2:] != (len(t), 3):
                raise ValueError(f"EphemerisOrbit.{name} must have shape (..., {len(t)}, 3), got {x.shape}")
        for name, x in zip(("t", "r", "v", "mu"), values, strict=True):
            check_finite(f"EphemerisOrbit.{name}", x)
        check_increasing("EphemerisOrbit's times", "t", t)
        _check_positive("EphemerisOrbit.mu", mu)
        batch_shape_of(self)

    @classmethod
    def from_tle(cls, line1, line2, t, epoch):
        """The orbit of a two-line element set, sampled by SGP4 (the ``sgp4`` package) at the
        times ``t`` (s after ``epoch``) and rotated from SGP4's TEME into attjax's inertial
        frame (``teme_to_inertial``).

        Arguments:
            line1, line2: the TLE's two lines.
            t: the sample times, s after ``epoch``, increasing (spacings of 30-60 s keep the
                interpolation under a metre in LEO).
            epoch: the run's epoch (anything ``Epoch.of`` reads).

        Returns:
            An ``EphemerisOrbit``.

        Raises:
            ImportError: without the ``sgp4`` package (``pip install 'attjax[environment]'``).
            ValueError: for a TLE that SGP4 refuses, or one it cannot propagate to some ``t``
                (its error code and the time are named).
        """
        try:
            from sgp4.api import Satrec
        except ImportError:
            raise ImportError(
                "EphemerisOrbit.from_tle samples SGP4 through the sgp4 package: "
                "pip install 'attjax[environment]'"
            ) from None
        epoch = Epoch.of(epoch)
        t = np.asarray(t, float)
        if t.ndim != 1 or len(t) < 2:
            raise ValueError(f"from_tle needs 1-D times, at least 2, got shape {t.shape}")
        check_increasing("from_tle's times", "t", t)
        _check_tle(line1, line2)
        satellite = Satrec.twoline2rv(line1, line2)
        if satellite.error:
            raise ValueError(f"SGP4 cannot read this TLE (error code {satellite.error}): {line1!r} {line2!r}")
        day = np.full(len(t), float(epoch.day))
        codes, r, v = satellite.sgp4_array(day, (float(epoch.seconds) + t) / 86400.0)
        if np.any(codes != 0):
            k = int(np.flatnonzero(codes)[0])
            raise ValueError(
                f"SGP4 fails at t = {t[k]} s (error code {int(codes[k])}, see sgp4.api.SGP4_ERRORS)"
            )
        r = np.asarray(teme_to_inertial(epoch, t, 1e3 * r))  # km -> m
        v = np.asarray(teme_to_inertial(epoch, t, 1e3 * v))
        return cls(t, r, v)

    @classmethod
    def from_oem(cls, path, epoch):
        """The orbit of a CCSDS Orbit Ephemeris Message (KVN or XML), read by the ``oem`` package,
        its states interpolated by cubic Hermite segments (``EphemerisOrbit``).

        Times: the message's own time system (``UTC``, ``TAI``, ``TT``, ``GPS``, ...), converted
        by astropy into SI seconds after ``epoch``, as a run's ``t``. Frames: ``EME2000`` is
        attjax's inertial frame (the mean equator and equinox of J2000); ``GCRF`` and ``ICRF``
        differ from it by the frame bias, 0.02 arcseconds, which is neglected; ``TEME`` is
        rotated by ``teme_to_inertial``. Every segment must be centred on the Earth; their states
        are joined in time order (a state repeated at a segment boundary is kept once).

        Arguments:
            path: the message's file.
            epoch: the run's epoch (anything ``Epoch.of`` reads).

        Returns:
            An ``EphemerisOrbit``.

        Raises:
            ImportError: without the ``oem`` package (``pip install 'attjax[environment]'``).
            ValueError: for a segment of another centre or frame, or times that do not
                increase.
        """
        try:
            from astropy.time import Time
            from oem import OrbitEphemerisMessage
        except ImportError:
            raise ImportError(
                "EphemerisOrbit.from_oem reads the message through the oem package: "
                "pip install 'attjax[environment]'"
            ) from None
        epoch = Epoch.of(epoch)
        message = OrbitEphemerisMessage.open(path)
        origin = Time(float(epoch.day), float(epoch.seconds) / SECONDS_PER_DAY, format="jd", scale="utc")
        times, r, v = [], [], []
        for segment in message.segments:
            centre, frame = segment.metadata["CENTER_NAME"], segment.metadata["REF_FRAME"]
            if centre.upper() != "EARTH":
                raise ValueError(
                    f"{path}: a segment is centred on {centre!r}; attjax's orbits are the Earth's"
                )
            if frame.upper() not in ("EME2000", "GCRF", "ICRF", "TEME"):
                raise ValueError(
                    f"{path}: a segment's REF_FRAME is {frame!r}; attjax reads EME2000, GCRF, ICRF and TEME"
                )
            states = list(segment.states)
            t = np.array([(state.epoch - origin).sec for state in states])
            position = 1e3 * np.array([state.position for state in states])  # km -> m
            velocity = 1e3 * np.array([state.velocity for state in states])
            if frame.upper() == "TEME":
                position, velocity = (np.asarray(teme_to_inertial(epoch, t, x)) for x in (position, velocity))
            keep = np.ones(len(t), bool) if not times else t > times[-1][-1]
            times.append(t[keep])
            r.append(position[keep])
            v.append(velocity[keep])
        t = np.concatenate(times)
        check_increasing("the message's times", "t", t)
        return cls(t, np.concatenate(r), np.concatenate(v))

    def _segment(self, t):
        t = jnp.asarray(t)
        knots = jnp.asarray(self.t)
        k = jnp.clip(jnp.searchsorted(knots, t, side="right") - 1, 0, knots.shape[-1] - 2)
        h = knots[k + 1] - knots[k]
        s = (t - knots[k]) / h
        inside = (t >= knots[0]) & (t <= knots[-1])
        r, v = jnp.asarray(self.r), jnp.asarray(self.v)
        ends = tuple(jnp.take(x, k + j, axis=-2) for x in (r, v) for j in (0, 1))
        return s[..., None], h[..., None], ends, inside[..., None]

    def position(self, t):
        """Position (m, inertial), ``(..., 3)``; NaN outside the samples' times."""
        s, h, (r0, r1, v0, v1), inside = self._segment(t)
        return jnp.where(inside, hermite(s, h, r0, v0, r1, v1), jnp.nan)

    def velocity(self, t):
        """Velocity (m/s, inertial), the interpolant's derivative, ``(..., 3)``; NaN outside."""
        s, h, (r0, r1, v0, v1), inside = self._segment(t)
        s2 = s * s
        v = (6 * s2 - 6 * s) * (r0 - r1) / h + (3 * s2 - 4 * s + 1) * v0 + (3 * s2 - 2 * s) * v1
        return jnp.where(inside, v, jnp.nan)

    def radial(self, t):
        """``r_hat`` (inertial), ``(..., 3)``."""
        return unit(self.position(t))

    def normal(self, t):
        """``h_hat`` (inertial), along ``r x v`` at ``t``."""
        return unit(jnp.cross(self.position(t), self.velocity(t)))

    def frame(self, t):
        """The local orbit frame's attitude ``A_ON``, ``(..., 3, 3)``, as ``CircularOrbit.frame``."""
        return orbit_frame(self.radial(t), self.normal(t))
