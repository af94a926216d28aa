"""The epoch: the UTC instant from which a run's ``t`` counts seconds, and its time scales.

A run keeps ``t`` in seconds from an epoch. The environment's models need a date: the Earth's
rotation angle (UT1), precession and nutation (TT), and later the Sun. ``Epoch`` holds the
instant as a UTC Julian date, split into the Julian date of its day's midnight and the
seconds since (so that the seconds keep their precision), with the scales' offsets:

- TAI - UTC, the leap seconds in force at the epoch (``LEAP_SECONDS``, from the IERS table;
  the last was inserted on 2017-01-01, and none has been announced since);
- TT = TAI + 32.184 s;
- UT1 = UTC + ``dut1``, which the IERS publishes (|UT1 - UTC| < 0.9 s); 0 by default. Left
  at 0, the Earth's rotation angle is off by up to 0.9 s of rotation, 13.5 arcseconds.

Within a run ``t`` counts SI seconds: the scales advance together from the epoch, so a leap
second inserted during a run is not applied (UTC would lag the run's clock by 1 s after it),
and ``dut1`` is held at its epoch value (it drifts by about 1-3 ms per day).
"""

import datetime

import jax.numpy as jnp
import numpy as np

from ..base._checks import check_finite, concrete
from ..base._pytree import pytree_dataclass

SECONDS_PER_DAY = 86400.0
J2000 = 2451545.0  # the Julian date of 2000-01-01 12:00 TT
TT_MINUS_TAI = 32.184  # s

# TAI - UTC (s) from each date on (UTC, at 0h), the IERS table since UTC took leap seconds
LEAP_SECONDS = (
    ((1972, 1, 1), 10), ((1972, 7, 1), 11), ((1973, 1, 1), 12), ((1974, 1, 1), 13), ((1975, 1, 1), 14),
    ((1976, 1, 1), 15), ((1977, 1, 1), 16), ((1978, 1, 1), 17), ((1979, 1, 1), 18), ((1980, 1, 1), 19),
    ((1981, 7, 1), 20), ((1982, 7, 1), 21), ((1983, 7, 1), 22), ((1985, 7, 1), 23), ((1988, 1, 1), 24),
    ((1990, 1, 1), 25), ((1991, 1, 1), 26), ((1992, 7, 1), 27), ((1993, 7, 1), 28), ((1994, 7, 1), 29),
    ((1996, 1, 1), 30), ((1997, 7, 1), 31), ((1999, 1, 1), 32), ((2006, 1, 1), 33), ((2009, 1, 1), 34),
    ((2012, 7, 1), 35), ((2015, 7, 1), 36), ((2017, 1, 1), 37),
)  # fmt: skip


def _julian_day(year, month, day):
    """The Julian date of ``year-month-day`` at 0h (Gregorian calendar; Fliegel and Van Flandern)."""
    a = (14 - month) // 12
    y, m = year + 4800 - a, month + 12 * a - 3
    return day + (153 * m + 2) // 5 + 365 * y + y // 4 - y // 100 + y // 400 - 32045 - 0.5


_LEAP_DAYS = np.array([_julian_day(*date) for date, _ in LEAP_SECONDS])
_LEAP_VALUES = np.array([float(value) for _, value in LEAP_SECONDS])


def tai_minus_utc(jd_utc):
    """TAI - UTC (s) at the UTC Julian date ``jd_utc``, from ``LEAP_SECONDS``.

    Raises:
        ValueError: before 1972, when UTC had no leap seconds (its offset from TAI was fractional).
    """
    jd = np.asarray(jd_utc, float)
    if np.any(jd < _LEAP_DAYS[0]):
        raise ValueError(
            f"epochs before 1972-01-01 UTC are not supported (no leap-second UTC), got JD {jd.min()}"
        )
    return _LEAP_VALUES[np.searchsorted(_LEAP_DAYS, jd, side="right") - 1]


@pytree_dataclass
class Epoch:
    """A UTC instant, the origin of a run's ``t`` (seconds), with its time scales (see the module
    notes). Build one with ``Epoch.of``.

    Arguments:
        day: the UTC Julian date of the epoch's midnight (it ends in .5).
        seconds: UTC seconds since that midnight.
        tai_utc: TAI - UTC at the epoch, s (the leap seconds).
        dut1: UT1 - UTC, s (0 by default; the IERS publishes it, within 0.9 s).

    >>> epoch = Epoch.of("2024-03-20T03:06:00Z")
    >>> float(epoch.day), float(epoch.seconds), float(epoch.tai_utc)
    (2460389.5, 11160.0, 37.0)
    >>> round(float(epoch.julian_date_utc()), 6)
    2460389.629167
    """

    day: object
    seconds: object
    tai_utc: object
    dut1: object = 0.0

    def __post_init__(self):
        values = concrete(self.day, self.seconds, self.tai_utc, self.dut1)
        if values is None:
            return
        for name, value in zip(("day", "seconds", "tai_utc", "dut1"), values, strict=True):
            check_finite(f"Epoch.{name}", value)
        if np.any(np.abs(values[3]) > 0.9):
            raise ValueError(f"Epoch.dut1 is UT1 - UTC, within 0.9 s by definition, got {self.dut1} s")

    @classmethod
    def of(cls, value, dut1=0.0):
        """The epoch of ``value``: an ISO 8601 string (``"2024-03-20T03:06:00Z"``; without an
        offset it is read as UTC), a ``datetime`` (naive: UTC), a UTC Julian date (a number),
        or an ``Epoch`` (returned as it is).

        Arguments:
            value: the instant.
            dut1: UT1 - UTC at the epoch, s.

        Returns:
            An ``Epoch``.

        Raises:
            TypeError, ValueError: for a value that is none of these, or not a date from 1972 on.

        >>> Epoch.of(2451545.0).seconds  # J2000's Julian date, read as UTC
        43200.0
        """
        if isinstance(value, Epoch):
            return value
        if isinstance(value, str):
            try:
                value = datetime.datetime.fromisoformat(value.strip().replace("Z", "+00:00"))
            except ValueError as error:
                raise ValueError(f"epoch {value!r} is not an ISO 8601 date and time: {error}") from None
        if isinstance(value, datetime.date) and not isinstance(value, datetime.datetime):
            value = datetime.datetime(value.year, value.month, value.day)
        if isinstance(value, datetime.datetime):
            if value.tzinfo is not None:
                value = value.astimezone(datetime.UTC).replace(tzinfo=None)
            day = _julian_day(value.year, value.month, value.day)
            seconds = value.hour * 3600.0 + value.minute * 60.0 + value.second + value.microsecond * 1e-6
        elif isinstance(value, int | float | np.floating | np.integer):
            jd = float(value)
            check_finite("epoch (Julian date)", np.asarray(jd))
            day = np.floor(jd - 0.5) + 0.5
            seconds = (jd - day) * SECONDS_PER_DAY
        else:
            raise TypeError(
                f"an epoch is an ISO 8601 string, a datetime or a UTC Julian date, got {type(value).__name__}"
            )
        return cls(float(day), float(seconds), float(tai_minus_utc(day + seconds / SECONDS_PER_DAY)), dut1)

    def julian_date_utc(self, t=0.0):
        """The UTC Julian date ``t`` seconds after the epoch (one number: for display, not
        for arithmetic at the microsecond)."""
        return self.day + (self.seconds + t) / SECONDS_PER_DAY

    def ut1_days(self, t):
        """``(day, fraction)``: UT1 at ``t`` s after the epoch as the Julian date of the epoch's
        midnight and the days since (which may exceed 1)."""
        return self.day, (self.seconds + self.dut1 + jnp.asarray(t)) / SECONDS_PER_DAY

    def tt_centuries(self, t):
        """Julian centuries of TT from J2000 at ``t`` s after the epoch."""
        offset = self.tai_utc + TT_MINUS_TAI
        return ((self.day - J2000) + (self.seconds + offset + jnp.asarray(t)) / SECONDS_PER_DAY) / 36525.0
