"""The epoch, Earth rotation and TEME against ERFA (the IAU's SOFA, as astropy ships it): the
GMST formula to rounding, the whole rotation to the model's stated accuracy."""

import datetime

import erfa
import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj

ARCSECOND = np.pi / (180 * 3600)
RNG_DATES = np.random.default_rng(2030).uniform(2451545.0, 2451545.0 + 30 * 365.25, 200)  # 2000-2030, UTC


def erfa_terrestrial(epoch, t):
    """ERFA's IAU 2006/2000A celestial-to-terrestrial matrix at ``t`` s after ``epoch``, with
    UT1 = UTC and no polar motion (what attjax's ``EarthRotation`` models, at ``dut1 = 0``)."""
    utc1, utc2 = float(epoch.day), (float(epoch.seconds) + t) / 86400.0
    tt1, tt2 = erfa.taitt(*erfa.utctai(utc1, utc2))
    return erfa.c2t06a(tt1, tt2, utc1, utc2, 0.0, 0.0), erfa.gmst82(utc1, utc2)


def angle(A, B):
    """The rotation angle between two rotation matrices, rad."""
    return np.arccos(np.clip((np.trace(A @ B.T) - 1) / 2, -1, 1))


@pytest.mark.filterwarnings("ignore::erfa.ErfaWarning")  # dates past ERFA's own leap-second table
def test_gmst_is_the_iau_1982_formula_and_the_rotation_is_within_its_stated_accuracy():
    """Over 2000-2030: GMST as ERFA's gmst82 to rounding, and A_EI = R3(GAST) N P within 0.3
    arcseconds of the full IAU 2006/2000A reduction (measured: 0.15), 2 hours after each epoch
    as at it."""
    worst = 0.0
    for jd in RNG_DATES:
        epoch = aj.Epoch.of(float(jd))
        for t in (0.0, 7200.0):
            A = np.asarray(aj.EarthRotation(epoch)(t))
            R, gmst = erfa_terrestrial(epoch, t)
            assert abs(np.angle(np.exp(1j * (float(aj.gmst(epoch, t)) - gmst)))) < 1e-12
            np.testing.assert_allclose(A @ A.T, np.eye(3), atol=1e-15)
            worst = max(worst, angle(A, R))
    assert worst < 0.3 * ARCSECOND, worst / ARCSECOND


@pytest.mark.filterwarnings("ignore::erfa.ErfaWarning")
def test_teme_to_inertial_matches_erfa_through_the_earth_fixed_frame():
    """r = A_EI^T R3(GMST) r_TEME, with ERFA's matrix and GMST: within 0.3 arcseconds."""
    epoch = aj.Epoch.of("2026-12-22T13:00:00Z")
    r_teme = np.array([[6.8e6, 1.2e6, -0.4e6], [-1.0e6, 3.0e6, 6.0e6]])
    t = np.array([0.0, 5400.0])
    got = np.asarray(aj.teme_to_inertial(epoch, t, r_teme))
    for k in range(2):
        R, gmst = erfa_terrestrial(epoch, t[k])
        c, s = np.cos(gmst), np.sin(gmst)
        want = R.T @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) @ r_teme[k]
        assert np.linalg.norm(np.cross(got[k], want)) / np.linalg.norm(want) ** 2 < 0.3 * ARCSECOND
        np.testing.assert_allclose(np.linalg.norm(got[k]), np.linalg.norm(want), rtol=1e-15)


def test_epochs_read_iso_strings_datetimes_and_julian_dates_with_their_leap_seconds():
    iso = aj.Epoch.of("2024-03-20T03:06:00Z")
    assert (float(iso.day), float(iso.seconds), float(iso.tai_utc)) == (2460389.5, 11160.0, 37.0)
    offset = aj.Epoch.of("2024-03-20T05:06:00+02:00")  # the same instant
    naive = aj.Epoch.of(datetime.datetime(2024, 3, 20, 3, 6))  # naive: UTC
    jd = aj.Epoch.of(2460389.5 + 11160.0 / 86400)
    for other in (offset, naive):
        assert (float(other.day), float(other.seconds)) == (2460389.5, 11160.0)
    # one float64 Julian date resolves 5e-10 days, 40 microseconds
    assert float(jd.day) == 2460389.5 and abs(float(jd.seconds) - 11160.0) < 1e-4
    # TAI - UTC as ERFA's table, at the leap seconds' dates and between them
    for date in ("1972-01-01", "1999-06-30T23:59:59", "1999-01-01", "2016-12-31T23:00:00", "2017-01-01"):
        e = aj.Epoch.of(date)
        assert float(e.tai_utc) == erfa.dat(*map(int, date[:10].split("-")), float(e.seconds) / 86400)


@pytest.mark.bad_input
@pytest.mark.parametrize(
    ("value", "kwargs", "message"),
    [
        ("1969-07-20T20:17:00Z", {}, "before 1972"),
        ("not a date", {}, "not an ISO 8601"),
        ([2451545.0], {}, "ISO 8601 string, a datetime or a UTC Julian date"),
        (float("nan"), {}, "must be finite"),
        ("2024-01-01", {"dut1": 1.5}, "within 0.9 s"),
    ],
)
def test_bad_epochs_are_refused_naming_the_value(value, kwargs, message):
    with pytest.raises((ValueError, TypeError), match=message):
        aj.Epoch.of(value, **kwargs)


def test_the_earth_rotation_is_batched_over_times_and_float32_keeps_its_dtype():
    rotation = aj.EarthRotation("2024-06-01")
    t = jnp.array([0.0, 100.0, 86164.0905])  # a sidereal day: back to the start, bar precession
    A = np.asarray(rotation(t))
    assert A.shape == (3, 3, 3)
    assert angle(A[0], A[2]) < 1e-6  # precession over a day: 50 arcseconds a year, 0.14 a day
    single = rotation(jnp.float32(100.0))
    assert single.dtype == jnp.float32
    # float32: GMST's polynomial, 2e6 s two decades from J2000, rounds to 0.25 s: 2e-5 rad
    np.testing.assert_allclose(np.asarray(single), A[1], atol=4e-5)
