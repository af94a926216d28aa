"""The geomagnetic field against ppigrf (the same IGRF-14 coefficients), at the poles, its
dipole in closed form, and the magnetic dipole torque."""

import datetime

import jax
import jax.numpy as jnp
import numpy as np
import ppigrf
import pytest

import attjax as aj
from conftest import as_state, dop853_reference, random_unit_quaternions, representations_disagree

YEAR = 365.25 * 86400.0


def spherical(B, theta, phi):
    """Earth-fixed Cartesian components ``B`` ``(n, 3)`` as ``(B_r, B_theta, B_phi)``."""
    st, ct, sp, cp = np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi)
    unit = [np.stack(v, -1) for v in ((st * cp, st * sp, ct), (ct * cp, ct * sp, -st), (-sp, cp, 0 * sp))]
    return np.stack([np.sum(B * u, -1) for u in unit], -1)


def at(r_km, theta, phi):
    st = np.sin(theta)
    return 1e3 * r_km[:, None] * np.stack([st * np.cos(phi), st * np.sin(phi), np.cos(theta)], -1)


def reference(r_km, theta, phi, date):
    """ppigrf's ``(B_r, B_theta, B_phi)`` (nT) at geocentric ``r`` (km), ``theta``, ``phi`` (rad)."""
    parts = ppigrf.igrf_gc(r_km, np.degrees(theta), np.degrees(phi), date)
    return np.stack([x[0] for x in parts], -1)


def relative(got, want):
    return np.max(np.linalg.norm(got - want, axis=-1) / np.linalg.norm(want, axis=-1))


def test_igrf_is_ppigrfs_field_at_1000_random_points_and_dates(rng):
    """20 dates from 1972 (the epochs' first year) to 2030, 50 points each from the surface to
    geostationary altitude: 1e-9 relative (measured: 1.8e-15)."""
    worst = 0.0
    for _ in range(20):
        date = datetime.datetime(1972, 1, 1) + datetime.timedelta(seconds=float(rng.uniform(0, 57.9 * YEAR)))
        r, phi = rng.uniform(6371.2, 42164.0, 50), rng.uniform(-np.pi, np.pi, 50)
        theta = np.arccos(rng.uniform(-1, 1, 50))
        B = 1e9 * np.asarray(aj.IGRF(date).earth_fixed(0.0, at(r, theta, phi)))
        worst = max(worst, relative(spherical(B, theta, phi), reference(r, theta, phi, date)))
    assert worst < 1e-9, worst


def test_the_field_is_finite_and_continuous_at_the_poles():
    """At colatitudes 1e-8 and 180 - 1e-8 degrees the field is ppigrf's (1e-9), and it joins the
    field on the axis itself, which attjax evaluates without dividing by sin(theta)."""
    date = datetime.datetime(2020, 6, 1)
    field = aj.IGRF(date)
    for pole in (1e-8, 180 - 1e-8):
        theta, phi = np.radians(np.array([pole, pole])), np.radians(np.array([0.0, 123.0]))
        r = np.array([6371.2, 7000.0])
        B = 1e9 * np.asarray(field.earth_fixed(0.0, at(r, theta, phi)))
        assert relative(spherical(B, theta, phi), reference(r, theta, phi, date)) < 1e-9
        on_axis = np.array([[0.0, 0.0, 1e3 * 6371.2 * np.cos(theta[0])]])
        axis = 1e9 * np.asarray(field.earth_fixed(0.0, on_axis))
        assert np.isfinite(axis).all()
        # 1e-10 rad from the axis: the field changes by about that fraction
        np.testing.assert_allclose(B[0], axis[0], rtol=0, atol=1e-8 * np.linalg.norm(axis))


def test_the_field_turns_with_the_earth_and_is_differentiable_in_time_and_position():
    field = aj.IGRF("2024-03-20T03:06:00Z")
    r = jnp.array([5.0e6, -3.0e6, 3.5e6])
    A = aj.EarthRotation(field.epoch)(600.0)
    np.testing.assert_allclose(field(600.0, r), A.T @ field.earth_fixed(600.0, A @ r), rtol=1e-14)
    dB_dt = jax.jacfwd(field, 0)(600.0, r)
    central = (field(601.0, r) - field(599.0, r)) / 2.0  # the Earth's turn: (7e-5 rad/s)^2 h^2, 5e-9
    np.testing.assert_allclose(dB_dt, central, rtol=1e-6)
    dB_dr = jax.jacfwd(field, 1)(600.0, r)
    columns = [(field(600.0, r + e) - field(600.0, r - e)) / 2.0 for e in jnp.eye(3)]  # 1 m steps
    np.testing.assert_allclose(
        dB_dr, jnp.stack(columns, -1), rtol=1e-7, atol=1e-7 * float(jnp.abs(dB_dr).max())
    )
    # a potential field: curl-free (a symmetric gradient) and divergence-free
    gradient = np.asarray(jax.jacfwd(field.earth_fixed, 1)(0.0, A @ r))
    np.testing.assert_allclose(gradient, gradient.T, rtol=0, atol=1e-12 * np.abs(gradient).max())
    assert abs(np.trace(gradient)) < 1e-12 * np.abs(gradient).max()


def test_the_dipole_is_igrfs_first_degree_in_closed_form(rng):
    dipole, first_degree = aj.DipoleField("2025-06-01"), aj.IGRF("2025-06-01", degree=1)
    g, h = (np.asarray(x) for x in first_degree.coefficients(0.0))
    np.testing.assert_array_equal(dipole.coefficients, [g[1, 0], g[1, 1], h[1, 1]])
    r = rng.normal(size=(100, 3)) * 7e6
    np.testing.assert_allclose(dipole(0.0, r), first_degree(0.0, r), rtol=1e-13, atol=1e-13 * 6e-5)


def test_the_dipole_torque_is_m_cross_the_body_field_batched_per_body(rng):
    field, orbit = aj.IGRF("2025-01-01"), aj.KeplerOrbit(6.9e6, 0.001, 1.7, 0.4, 0.0, 0.0, j2=aj.EARTH_J2)
    dipole = aj.DipoleField("2025-01-01")
    q = random_unit_quaternions(rng, 2)
    moment = jnp.array([[0.0, 0.0, 0.01], [0.02, -0.01, 0.005]])
    state = as_state(np.zeros((2, 3)), q)
    args = aj.Dynamics(aj.Inertia(0.03, 0.03, 0.01))
    t = 250.0
    B = np.asarray(field(t, orbit.position(t)))
    want = np.cross(np.asarray(moment), np.asarray(aj.attitude_matrix(state)) @ B)
    got = jax.vmap(lambda m, s: aj.MagneticDipole(field, orbit, m)(t, s, args))(moment, state)
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * np.abs(want).max())

    def run(state, m):  # one run with a moment per body equals each body's own run (the dipole
        torque = aj.MagneticDipole(dipole, orbit, m)  # compiles in 4 s, IGRF's degree 13 in 10 s
        final = aj.SaveAt(final=True)
        return aj.propagate(
            state, aj.Inertia(0.03, 0.03, 0.01), dt=1.0, n_steps=300, saveat=final, torque=torque
        ).ys

    start = as_state(np.array([[0.01, -0.02, 0.005], [0.0, 0.01, 0.02]]), q)
    both = run(start, moment)
    for k in range(2):
        alone = run(as_state(np.asarray(start.omega)[k], q[k]), moment[k])
        np.testing.assert_allclose(np.asarray(both.omega)[k, -1], np.asarray(alone.omega)[-1], rtol=1e-13)


@pytest.mark.bad_input
def test_bad_fields_and_dipoles_are_refused_naming_the_value():
    with pytest.raises(ValueError, match="IGRF.degree must be an integer from 1 to 13, got 14"):
        aj.IGRF("2025-01-01", degree=14)
    with pytest.raises(ValueError, match="IGRF-14 spans 1900.0 to 2030.0"):
        aj.IGRF("2031-01-01")
    with pytest.raises(ValueError, match="DipoleField.coefficients must be 3 finite numbers"):
        aj.DipoleField("2025-01-01", coefficients=np.array([np.nan, 0.0, 0.0]))
    orbit, dipole = aj.CircularOrbit(7e6), aj.DipoleField("2025-01-01")
    with pytest.raises(ValueError, match="MagneticDipole.moment must be finite, got nan"):
        aj.MagneticDipole(dipole, orbit, np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match=r"MagneticDipole.moment must have shape \(..., 3\)"):
        aj.MagneticDipole(dipole, orbit, np.array([0.0, 1.0]))
    with pytest.raises(TypeError, match="MagneticDipole.orbit must have position"):
        aj.MagneticDipole(dipole, 7e6, np.zeros(3))


def test_a_residual_dipole_over_an_orbit_matches_dop853():
    """A 3U CubeSat with a 0.02 A m^2 residual dipole in the IGRF dipole, on a J2 orbit at
    500 km, over one orbit: RK4 against DOP853 of the same equations (conftest's, the field and
    the orbit evaluated by attjax, each checked above and in test_orbits): the attitude to
    1e-9. RK4's error is 1.5e-9 at dt = 1 s, so dt = 0.5 s (measured: 9.7e-11)."""
    orbit = aj.KeplerOrbit(aj.EARTH_RADIUS + 5e5, 0.001, 1.7, 0.4, 0.0, 0.0, j2=aj.EARTH_J2)
    field = aj.DipoleField("2025-01-01")
    moment, inertia = np.array([0.005, -0.01, 0.02]), np.array([0.03, 0.03, 0.01])
    q0 = np.array([0.1, -0.2, 0.3, 0.927])
    state0 = as_state(np.array([0.002, -0.003, 0.004]), q0 / np.linalg.norm(q0))
    horizon = round(float(orbit.period))
    torque, final = aj.MagneticDipole(field, orbit, moment), aj.SaveAt(final=True)
    sol = aj.propagate(state0, aj.Inertia(*inertia), dt=0.5, n_steps=2 * horizon, saveat=final, torque=torque)
    field_along = jax.jit(lambda t: field(t, orbit.position(t)))

    def residual(t, w, A):
        return np.cross(moment, A @ np.asarray(field_along(t)))

    omega_ref, A_ref = dop853_reference(state0, np.diag(inertia), None, [0.0, horizon], torque=residual)
    A = np.asarray(aj.attitude_matrix(sol.ys))[-1]
    assert np.abs(A - A_ref[-1]).max() < 1e-9, np.abs(A - A_ref[-1]).max()
    np.testing.assert_allclose(np.asarray(sol.ys.omega)[-1], omega_ref[-1], rtol=0, atol=1e-11)


def uniform_field(t, r):
    return jnp.array([3e-5, -1e-5, 2e-5])  # T, the same everywhere (a static function)


def test_eddy_currents_only_remove_kinetic_energy_in_a_uniform_field(rng):
    """omega . tau = -(omega x B) . M (omega x B) at random states, for an anisotropic positive
    definite M; along a tumbling run the kinetic energy falls at every sample."""
    L = rng.normal(size=(3, 3))
    M = 1e5 * (L @ L.T + 0.1 * np.eye(3))
    damping = aj.EddyCurrentDamping(uniform_field, aj.CircularOrbit(7e6), M)
    inertia = aj.Inertia(2.0, 3.0, 4.0)
    omega = rng.normal(size=(5, 3)) * 0.1
    state = as_state(omega, random_unit_quaternions(rng, 5))
    tau = np.asarray(jax.vmap(lambda s: damping(0.0, s, aj.Dynamics(inertia)))(state))
    B_body = np.einsum(
        "nij,j->ni", np.asarray(aj.attitude_matrix(state)), np.asarray(uniform_field(0.0, 0.0))
    )
    u = np.cross(omega, B_body)
    np.testing.assert_allclose(np.sum(omega * tau, 1), -np.einsum("ni,ij,nj->n", u, M, u), rtol=1e-12)
    run = aj.propagate(state, inertia, dt=0.5, n_steps=2000, saveat=aj.SaveAt(every=100), torque=damping).ys
    w = np.asarray(run.omega)
    energy = 0.5 * np.sum(np.array([2.0, 3.0, 4.0]) * w * w, -1)
    assert np.all(np.diff(energy, axis=1) < 0)


def test_a_conducting_sphere_spins_down_with_its_time_constant():
    """An aluminium sphere (R = 0.5 m) spinning across a uniform 30 uT field: |omega| decays as
    exp(-t / T) with T = I / (M B^2), M = (2 pi / 15) sigma R^5 (here T = 3.4e5 s). Over 1e5 s
    at 1 s, RK4's quaternion leaves the unit sphere by 5.1e-6 (0.1 rad a step), which the field
    in the body feels: the rates follow the closed form to 1e-5 (measured 3.8e-6; 1.2e-7 at
    0.5 s), and the time constant fitted to them to 1e-4."""
    radius, sigma, density = 0.5, 3.5e7, 2700.0
    mass = density * 4 / 3 * np.pi * radius**3
    moment_of_inertia = 0.4 * mass * radius**2
    field = lambda t, r: jnp.array([3e-5, 0.0, 0.0])  # noqa: E731
    M = aj.conducting_sphere(radius, sigma)
    damping = aj.EddyCurrentDamping(field, aj.CircularOrbit(7e6), M)
    T = moment_of_inertia / (M[0, 0] * 3e-5**2)
    state0 = as_state(np.array([0.0, 0.06, 0.08]), np.array([0.0, 0.0, 0.0, 1.0]))
    body = aj.Inertia(moment_of_inertia, moment_of_inertia, moment_of_inertia)
    every = aj.SaveAt(every=20_000)
    sol = aj.propagate(state0, body, dt=1.0, n_steps=100_000, saveat=every, torque=damping)
    rate = np.linalg.norm(np.asarray(sol.ys.omega), axis=-1)
    np.testing.assert_allclose(rate, 0.1 * np.exp(-np.asarray(sol.ts) / T), rtol=1e-5)
    fitted = -1 / np.polyfit(np.asarray(sol.ts), np.log(rate), 1)[0]
    assert fitted == pytest.approx(T, rel=1e-4)
    assert 3.3e5 < T < 3.5e5


@pytest.mark.bad_input
def test_bad_eddy_current_tensors_are_refused_naming_the_value():
    orbit = aj.CircularOrbit(7e6)
    with pytest.raises(ValueError, match="must be symmetric"):
        aj.EddyCurrentDamping(
            uniform_field, orbit, np.array([[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        )
    with pytest.raises(ValueError, match="positive semi-definite .* eigenvalue -1"):
        aj.EddyCurrentDamping(uniform_field, orbit, np.diag([1.0, -1.0, 2.0]))
    with pytest.raises(ValueError, match=r"must have shape \(..., 3, 3\), got \(3,\)"):
        aj.EddyCurrentDamping(uniform_field, orbit, np.ones(3))
    with pytest.raises(TypeError, match="field must be a field model"):
        aj.EddyCurrentDamping(3.0, orbit, np.eye(3))


def test_the_three_representations_and_the_splitting_take_magnetic_torques():
    """A residual dipole and eddy currents in the dipole field on a J2 orbit, a body spinning
    about its x axis at 45 degrees from the inertial z axis (away from both the ZXZ angles' and
    Andoyer's singularities): ZXZ angles and Andoyer variables (through the momentum: these
    torques have no potential) follow the quaternion run to their RK4 truncation, and the
    splitting (its kick is first order with eddy currents, which read the rates) to its own.
    Measured: 1.1e-9, 1.2e-10 and 1.3e-10 in A after 1,000 s at 0.5 s; bounded at 1e-8."""
    orbit = aj.KeplerOrbit(aj.EARTH_RADIUS + 5e5, 0.001, 1.7, 0.4, 0.0, 0.0, j2=aj.EARTH_J2)
    field = aj.DipoleField("2025-01-01")
    eddy = aj.EddyCurrentDamping(field, orbit, 1e3 * np.diag([1.0, 2.0, 1.5]))
    torque = aj.MagneticDipole(field, orbit, np.array([0.01, -0.02, 0.015])) + eddy
    body = aj.Inertia(0.03, 0.025, 0.01)
    s = np.sin(np.pi / 4)
    q0 = np.asarray(aj.matrix_to_quaternion(np.array([[0, s, s], [1, 0, 0], [0, s, -s]])))
    start = as_state(np.array([0.02, 0.001, -0.0015]), q0)
    assert max(representations_disagree(start, body, torque, 0.5, 2000)) < 1e-8


def test_a_sweep_takes_a_residual_dipole_per_body():
    """The sweep's grid with one moment per initial condition: each body's summaries are those
    of its own sweep."""
    orbit = aj.KeplerOrbit(aj.EARTH_RADIUS + 5e5, 0.001, 1.7, 0.4, 0.0, 0.0)
    field = aj.DipoleField("2025-01-01")
    omega0 = np.array([[0.01, 0.002, 0.02], [0.005, -0.01, 0.015]])
    moments = np.array([[0.0, 0.0, 0.05], [0.03, -0.02, 0.0]])
    kw = dict(dt=1.0, n_steps=400, summary_every=10)

    def dipole(moment):
        return aj.MagneticDipole(field, orbit, moment)

    both = aj.sweep(np.array([1.5]), 2.0, omega0, torque=dipole(moments[None, None]), **kw)
    for k in range(2):
        alone = aj.sweep(np.array([1.5]), 2.0, omega0[k : k + 1], torque=dipole(moments[k]), **kw)
        np.testing.assert_allclose(both.nutation_mean[..., k], alone.nutation_mean[..., 0], rtol=1e-12)
        np.testing.assert_allclose(both.energy_drift[..., k], alone.energy_drift[..., 0], rtol=1e-9)
