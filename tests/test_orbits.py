"""Orbits: Kepler's equation to rounding, the two-body ellipse against a tight DOP853
integration, J2's secular drift against an integration of the J2 acceleration, and gravity
gradient on any orbit with the actual radius."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import attjax as aj
from conftest import as_state, dop853_reference, gravity_gradient_np, random_unit_quaternions

MU, RE, J2 = aj.EARTH_MU, aj.EARTH_RADIUS, aj.EARTH_J2
J_BODY = np.array([[0.030, 0.002, -0.001], [0.002, 0.025, 0.0015], [-0.001, 0.0015, 0.012]])


@pytest.mark.parametrize("e", [0.0, 0.3, 0.9, 0.99, 0.999])
def test_keplers_equation_is_solved_to_rounding_with_the_implicit_derivatives(e):
    M = jnp.linspace(-20.0, 20.0, 40_001)
    E = aj.eccentric_anomaly(M, e)
    assert float(jnp.abs(E - e * jnp.sin(E) - M).max()) < 8 * np.finfo(float).eps * 20
    dE_dM, dE_de = jax.vmap(jax.grad(aj.eccentric_anomaly, (0, 1)), (0, None))(M[::997], e)
    np.testing.assert_allclose(dE_dM, 1 / (1 - e * np.cos(E[::997])), rtol=1e-12)
    np.testing.assert_allclose(dE_de, np.sin(E[::997]) / (1 - e * np.cos(E[::997])), rtol=1e-12, atol=1e-15)


def two_body_reference(r0, v0, t, j2=0.0):
    """The point mass (and J2's acceleration) integrated by DOP853 at rtol 1e-13."""

    def rhs(_, y):
        r, v = y[:3], y[3:]
        rn = np.linalg.norm(r)
        a = -MU * r / rn**3
        if j2:
            z2 = (r[2] / rn) ** 2
            k = 1.5 * j2 * MU * RE**2 / rn**5
            a = a + k * r * np.array([5 * z2 - 1, 5 * z2 - 1, 5 * z2 - 3])
        return np.concatenate([v, a])

    out = solve_ivp(rhs, (0, t[-1]), np.concatenate([r0, v0]), "DOP853", t_eval=t, rtol=1e-13, atol=1e-6)
    return out.y[:3].T, out.y[3:].T


@pytest.mark.parametrize("e", [0.001, 0.2, 0.7])
def test_the_ellipse_is_the_two_body_motion(e):
    """Three periods against DOP853 of r'' = -mu r / |r|^3 from the orbit's own state at t = 0:
    positions to 2e-10 of a (the reference's own error is about 1e-11), velocities as the
    position's derivative, the energy -mu / 2a and the momentum's direction held."""
    orbit = aj.KeplerOrbit(RE / (1 - e) + 5e5, e, 0.9, 0.4, 1.1, 0.3)
    t = np.linspace(0.0, 3 * float(orbit.period), 301)
    r, v = np.asarray(orbit.position(t)), np.asarray(orbit.velocity(t))
    r_ref, v_ref = two_body_reference(r[0], v[0], t)
    a = float(orbit.a)
    assert np.abs(r - r_ref).max() < 2e-10 * a
    assert np.abs(v - v_ref).max() < 2e-10 * a * float(orbit.mean_motion)
    energy = 0.5 * np.sum(v * v, 1) - MU / np.linalg.norm(r, axis=1)
    np.testing.assert_allclose(energy, -MU / (2 * a), rtol=1e-13)
    np.testing.assert_allclose(np.cross(r, v) / np.linalg.norm(np.cross(r, v), axis=1, keepdims=True),
                               np.broadcast_to(np.asarray(orbit.normal()), r.shape), atol=1e-14)  # fmt: skip


def test_j2_drift_is_the_secular_rate_of_the_j2_acceleration():
    """The node and the perigee of the J2 acceleration integrated over 40 orbits (osculating
    elements, fitted by a line: their short-period terms average out) drift at KeplerOrbit's
    secular rates, to 1% (the fit's scatter); a sun-synchronous orbit's node turns 0.9856 deg a
    day."""
    elements = (RE + 1.5e6, 0.1, 0.5, 0.3, 0.8, 0.0)  # e = 0.1: the perigee's short-period terms stay small
    orbit, two_body = aj.KeplerOrbit(*elements, j2=J2), aj.KeplerOrbit(*elements)
    t = np.linspace(0.0, 40 * float(orbit.period), 4001)
    r, v = two_body_reference(np.asarray(two_body.position(0.0)), np.asarray(two_body.velocity(0.0)), t, J2)
    h = np.cross(r, v)
    node = np.unwrap(np.arctan2(h[:, 0], -h[:, 1]))
    eccentricity = np.cross(v, h) / MU - r / np.linalg.norm(r, axis=1, keepdims=True)
    n_hat = np.stack([np.cos(node), np.sin(node), 0 * node], 1)
    perigee = np.unwrap(np.arctan2(np.sum(np.cross(n_hat, eccentricity) * h, 1) / np.linalg.norm(h, axis=1),
                                   np.sum(n_hat * eccentricity, 1)))  # fmt: skip
    raan_rate, argp_rate, _ = (float(x) for x in orbit.rates())
    np.testing.assert_allclose(np.polyfit(t, node, 1)[0], raan_rate, rtol=0.01)
    np.testing.assert_allclose(np.polyfit(t, perigee, 1)[0], argp_rate, rtol=0.01)
    # sun-synchronous: cos i = -(2 pi / 365.2422 d) / (3/2 J2 (R / a)^2 n)
    a = RE + 7e5
    k = 1.5 * J2 * (RE / a) ** 2 * np.sqrt(MU / a**3)
    sso = aj.KeplerOrbit(a, 0.0, np.arccos(-2 * np.pi / (365.2422 * 86400) / k), j2=J2)
    assert float(sso.rates()[0]) * 86400 * 180 / np.pi == pytest.approx(0.98565, rel=1e-4)


def test_a_circular_kepler_orbit_is_the_circular_orbit_and_batches_like_one():
    circular = aj.CircularOrbit(7.0e6, 0.9, 0.4, 0.3)
    kepler = aj.KeplerOrbit(7.0e6, 0.0, 0.9, 0.4, 0.0, 0.3)
    t = np.linspace(0.0, 6000.0, 7)
    np.testing.assert_allclose(kepler.position(t), circular.position(t), rtol=0, atol=1e-8)
    np.testing.assert_allclose(kepler.velocity(t), circular.velocity(t), rtol=0, atol=1e-11)
    np.testing.assert_allclose(kepler.frame(t), circular.frame(t), rtol=0, atol=1e-14)
    both = aj.KeplerOrbit(jnp.array([7.0e6, 8.0e6]), jnp.array([0.0, 0.1]), 0.9, 0.4, 0.0, 0.3, j2=J2)
    single = aj.KeplerOrbit(8.0e6, 0.1, 0.9, 0.4, 0.0, 0.3, j2=J2)
    np.testing.assert_array_equal(both.position(100.0)[1], single.position(100.0))


def test_gravity_gradient_takes_the_actual_radius_of_any_orbit(rng):
    """On an ellipse the torque is 3 mu / |r|^3 c x Jc at each t (a numpy reference); on a circle
    through KeplerOrbit it is the CircularOrbit's, to rounding."""
    orbit = aj.KeplerOrbit(8.0e6, 0.15, 0.7, 0.2, 0.5, 1.0, j2=J2)
    q = random_unit_quaternions(rng, 3)
    state = as_state(np.zeros((3, 3)), q)
    args = aj.Dynamics(aj.InertiaTensor(J_BODY))
    A = np.asarray(aj.attitude_matrix(state))
    for t in (0.0, 1234.0):
        tau = np.asarray(jax.vmap(lambda s, t=t: aj.GravityGradient(orbit)(t, s, args))(state))
        r = np.asarray(orbit.position(t))
        want = np.stack([gravity_gradient_np(A[k] @ r, J_BODY) for k in range(3)])
        np.testing.assert_allclose(tau, want, rtol=1e-13, atol=1e-13 * np.abs(want).max())
    circle, kepler = aj.CircularOrbit(7.0e6, 0.9, 0.4, 0.3), aj.KeplerOrbit(7.0e6, 0.0, 0.9, 0.4, 0.0, 0.3)
    one = jax.vmap(lambda s: aj.GravityGradient(circle)(500.0, s, args))(state)
    other = jax.vmap(lambda s: aj.GravityGradient(kepler)(500.0, s, args))(state)
    np.testing.assert_allclose(other, one, rtol=1e-13, atol=1e-13 * float(jnp.abs(one).max()))


def test_a_tumbling_body_on_an_ellipse_matches_dop853():
    """RK4 (dt = 1 s, 2,000 s) with gravity gradient on an eccentric J2 orbit, through the
    torque's fast rows, against DOP853 of the same equations (conftest's): RK4's error."""
    orbit = aj.KeplerOrbit(7.2e6, 0.05, 0.9, 0.1, 0.2, 0.0, j2=J2)
    q0 = np.array([0.1, -0.2, 0.3, 0.927])
    state0 = as_state(np.array([0.002, -0.001, 0.0015]), q0 / np.linalg.norm(q0))
    sol = aj.propagate(state0, aj.InertiaTensor(J_BODY), dt=1.0, n_steps=2000, saveat=aj.SaveAt(final=True),
                       torque=aj.GravityGradient(orbit))  # fmt: skip
    omega_ref, A_ref = dop853_reference(state0, J_BODY, orbit, [0.0, 2000.0])
    np.testing.assert_allclose(np.asarray(sol.ys.omega)[-1], omega_ref[-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(aj.attitude_matrix(sol.ys))[-1], A_ref[-1], rtol=0, atol=1e-10)


@pytest.mark.bad_input
@pytest.mark.parametrize(
    ("elements", "message"),
    [
        (dict(a=-7e6, e=0.0), "KeplerOrbit.a must be positive, got -7000000.0"),
        (dict(a=7e6, e=1.0), r"KeplerOrbit.e must be in \[0, 1\) \(an ellipse\), got 1.0"),
        (dict(a=7e6, e=-0.1), "got -0.1"),
        (dict(a=7e6, e=0.2), "perigee a \\(1 - e\\) = 5.6e\\+06 m lies inside the central body"),
        (dict(a=7000.0, e=0.0), "perigee .* = 7000 m lies inside"),
        (dict(a=np.array([7e6, np.nan]), e=0.0), "KeplerOrbit.a must be finite, got nan at index \\(1,\\)"),
        (dict(a=7e6, e=0.0, j2=np.inf), "KeplerOrbit.j2 must be finite"),
    ],
)
def test_bad_orbits_are_refused_naming_the_value(elements, message):
    with pytest.raises(ValueError, match=message):
        aj.KeplerOrbit(**elements)


@pytest.mark.bad_input
def test_gravity_gradient_refuses_what_is_not_an_orbit_and_jacobi_a_non_circular_one():
    with pytest.raises(TypeError, match="GravityGradient needs an orbit"):
        aj.GravityGradient(7.0e6)
    with pytest.raises(TypeError, match="conserved on a CircularOrbit only"):
        aj.jacobi_integral(as_state(np.zeros(3), np.array([0.0, 0, 0, 1])), aj.Inertia(1.0, 2.0, 3.0),
                           aj.KeplerOrbit(8e6, 0.1), 0.0)  # fmt: skip


ISS = (
    "1 25544U 98067A   19343.69339541  .00001764  00000-0  38792-4 0  9991",
    "2 25544  51.6439 211.2001 0007417  17.6667  85.6398 15.50103472202482",
)  # the sgp4 package's own example


def test_the_ephemeris_is_exact_for_cubic_motion_at_uneven_times(rng):
    knots = np.cumsum(np.r_[0.0, rng.uniform(5.0, 40.0, 30)])
    c = rng.normal(size=(4, 3)) * np.array([[7e6], [7e3], [1.0], [1e-3]])
    r = lambda t: c[0] + c[1] * t[:, None] + c[2] * t[:, None] ** 2 + c[3] * t[:, None] ** 3  # noqa: E731
    v = lambda t: c[1] + 2 * c[2] * t[:, None] + 3 * c[3] * t[:, None] ** 2  # noqa: E731
    orbit = aj.EphemerisOrbit(knots, r(knots), v(knots))
    t = rng.uniform(knots[0], knots[-1], 200)
    np.testing.assert_allclose(orbit.position(t), r(t), rtol=1e-14, atol=1e-14 * 7e6)
    np.testing.assert_allclose(orbit.velocity(t), v(t), rtol=1e-12, atol=1e-12 * 7e3)
    assert np.isnan(np.asarray(orbit.position(np.array([-1.0, knots[-1] + 1])))).all()


def test_an_ellipse_sampled_every_30_s_is_interpolated_to_centimetres_and_batches_per_body():
    """Hermite's error, h^4 a n^4 / 384 (0.02 m at h = 30 s in LEO); gravity gradient on one
    ephemeris per body, in one run, equals each body's own run bit for bit."""
    kepler = aj.KeplerOrbit(7.0e6, 0.05, 0.9, 0.1, 0.2, 0.0, j2=J2)
    knots = np.arange(0.0, 3001.0, 30.0)
    ephemeris = aj.EphemerisOrbit(knots, kepler.position(knots), kepler.velocity(knots))
    t = np.linspace(0.0, 3000.0, 1001)
    assert np.abs(np.asarray(ephemeris.position(t) - kepler.position(t))).max() < 0.05
    other = aj.KeplerOrbit(7.5e6, 0.01, 0.3, 0.1, 0.2, 1.0)
    both = aj.EphemerisOrbit(knots, np.stack([kepler.position(knots), other.position(knots)]),
                             np.stack([kepler.velocity(knots), other.velocity(knots)]))  # fmt: skip
    state0 = as_state(np.array([[0.002, -0.001, 0.0015], [0.001, 0.002, -0.003]]), np.array([0.0, 0, 0, 1]))

    def run(state, orbit):
        torque = aj.GravityGradient(orbit)
        final = aj.SaveAt(final=True)
        return aj.propagate(
            state, aj.InertiaTensor(J_BODY), dt=1.0, n_steps=600, saveat=final, torque=torque
        ).ys

    batch = run(state0, both)
    singles = (ephemeris, aj.EphemerisOrbit(knots, other.position(knots), other.velocity(knots)))
    for k, single in enumerate(singles):
        alone = run(as_state(np.asarray(state0.omega)[k], np.array([0.0, 0, 0, 1])), single)
        np.testing.assert_allclose(np.asarray(batch.omega)[k, -1], np.asarray(alone.omega)[-1], rtol=1e-14)


def test_a_tle_is_sampled_by_sgp4_and_rotated_into_the_inertial_frame():
    epoch = aj.Epoch.of("2019-12-09T16:38:29Z")
    t = np.arange(0.0, 5401.0, 60.0)
    orbit = aj.EphemerisOrbit.from_tle(*ISS, t, epoch)
    from sgp4.api import Satrec

    codes, r_teme, _ = Satrec.twoline2rv(*ISS).sgp4_array(np.full(len(t), 2458826.5), (59909.0 + t) / 86400)
    assert not codes.any()
    r = np.asarray(orbit.r)
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), 1e3 * np.linalg.norm(r_teme, axis=1), rtol=1e-15)
    np.testing.assert_allclose(r, np.asarray(aj.teme_to_inertial(epoch, t, 1e3 * r_teme)), rtol=1e-15)
    h = np.cross(r[0], np.asarray(orbit.v)[0])
    inclination = np.degrees(np.arccos(h[2] / np.linalg.norm(h)))
    assert abs(inclination - 51.64) < 0.15  # TEME of 2019 against J2000's equator: precession's 0.1 deg


@pytest.mark.bad_input
def test_bad_ephemerides_and_tles_are_refused_naming_the_value():
    t, r = np.array([0.0, 10.0, 5.0]), np.ones((3, 3)) * 7e6
    with pytest.raises(ValueError, match=r"must increase, but t\[2\] = 5.0 follows t\[1\] = 10.0"):
        aj.EphemerisOrbit(t, r, r)
    with pytest.raises(ValueError, match=r"EphemerisOrbit.v must have shape \(..., 3, 3\), got \(2, 3\)"):
        aj.EphemerisOrbit(np.arange(3.0), r, r[:2])
    with pytest.raises(ValueError, match="EphemerisOrbit.r must be finite, got nan at index"):
        aj.EphemerisOrbit(np.arange(3.0), np.where(np.eye(3) > 0, np.nan, r), r)
    with pytest.raises(ValueError, match="line 1 must be 69 characters starting '1 ', got '1 25544U'"):
        aj.EphemerisOrbit.from_tle("1 25544U", ISS[1], np.arange(2.0), "2019-12-09")
    with pytest.raises(ValueError, match="line 2's checksum is 4, not '2'"):
        aj.EphemerisOrbit.from_tle(ISS[0], ISS[1].replace("51.6439", "51.6440"), np.arange(2.0), "2019-12-09")
    decayed = r"SGP4 fails at t = 30000000000.0 s \(error code 1"  # a millennium on
    with pytest.raises(ValueError, match=decayed):
        aj.EphemerisOrbit.from_tle(*ISS, np.array([0.0, 3e10]), "2019-12-09")


def oem_text(t, r, v, time_system="UTC", frame="EME2000", centre="EARTH", offset=0.0):
    """A CCSDS OEM (KVN) of states ``r``, ``v`` (m, m/s) at ``t`` s after 2025-01-01T00:00:00 UTC,
    its time tags written ``offset`` s later (the time system's lead on UTC)."""
    import datetime

    origin = datetime.datetime(2025, 1, 1)

    def stamp(s):
        return (origin + datetime.timedelta(seconds=float(s) + offset)).strftime("%Y-%m-%dT%H:%M:%S.%f")

    lines = ["CCSDS_OEM_VERS = 2.0", "CREATION_DATE = 2025-01-01T00:00:00", "ORIGINATOR = attjax tests", "",
             "META_START", "OBJECT_NAME = CUBESAT", "OBJECT_ID = 2025-001A", f"CENTER_NAME = {centre}",
             f"REF_FRAME = {frame}", f"TIME_SYSTEM = {time_system}", f"START_TIME = {stamp(t[0])}",
             f"STOP_TIME = {stamp(t[-1])}", "META_STOP", ""]  # fmt: skip
    for s, x, y in zip(t, r / 1e3, v / 1e3, strict=True):
        lines.append(stamp(s) + " " + " ".join(f"{c:.9f}" for c in (*x, *y)))
    return "\n".join(lines) + "\n"


def test_a_ccsds_oem_is_read_in_its_time_system_and_frame(tmp_path):
    """An OEM of a J2 Kepler orbit every 60 s: read back at its own states to the text's
    precision (1e-6 m and m/s), in UTC and in TAI (tags 37 s ahead: the same times), and in TEME
    (rotated by teme_to_inertial)."""
    kepler = aj.KeplerOrbit(6.878e6, 0.001, 1.7, 0.3, 0.2, 0.1, j2=J2)
    t = np.arange(0.0, 3601.0, 60.0)
    r, v = np.asarray(kepler.position(t)), np.asarray(kepler.velocity(t))
    for name, kwargs in (("utc", {}), ("tai", dict(time_system="TAI", offset=37.0))):
        path = tmp_path / f"{name}.oem"
        path.write_text(oem_text(t, r, v, **kwargs))
        orbit = aj.EphemerisOrbit.from_oem(path, "2025-01-01")
        np.testing.assert_allclose(np.asarray(orbit.t), t, rtol=0, atol=1e-6)
        np.testing.assert_allclose(np.asarray(orbit.r), r, rtol=0, atol=2e-6)
        np.testing.assert_allclose(np.asarray(orbit.v), v, rtol=0, atol=1e-6)
    path = tmp_path / "teme.oem"
    path.write_text(oem_text(t, r, v, frame="TEME"))
    teme = aj.EphemerisOrbit.from_oem(path, "2025-01-01")
    np.testing.assert_allclose(
        np.asarray(teme.r), np.asarray(aj.teme_to_inertial("2025-01-01", t, r)), atol=2e-6
    )
    assert np.abs(np.asarray(teme.r) - r).max() > 1e3  # 25 years of precession: kilometres


@pytest.mark.bad_input
def test_an_oem_of_another_centre_or_frame_is_refused_naming_it(tmp_path):
    t = np.arange(0.0, 601.0, 60.0)
    r, v = np.tile([7e6, 0.0, 0.0], (len(t), 1)), np.tile([0.0, 7.5e3, 0.0], (len(t), 1))
    path = tmp_path / "other.oem"
    for kwargs, message in (
        (dict(centre="MOON"), "centred on 'MOON'"),
        (dict(frame="ITRF"), "REF_FRAME is 'ITRF'"),
    ):
        path.write_text(oem_text(t, r, v, **kwargs))
        with pytest.raises(ValueError, match=message):
            aj.EphemerisOrbit.from_oem(path, "2025-01-01")
