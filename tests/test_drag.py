"""Aerodynamic drag on flat facets: the atmosphere, the facets' checks, the torque against its
formula and Basilisk's (in test_basilisk), symmetry, the co-rotating air, the smooth variant and
the weathercock's frequency."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
from attjax.base._pytree import pytree_dataclass
from conftest import attitude_matrix_np, random_unit_quaternions, representations_disagree

ORBIT = aj.KeplerOrbit(aj.EARTH_RADIUS + 4.0e5, 0.002, np.radians(51.6), 0.3, 0.2, 0.1, j2=aj.EARTH_J2)


def cubesat(offset=(0.0, 0.0, 0.0)):
    """A 3U CubeSat's six faces (0.1 x 0.1 x 0.34 m), its centre of mass ``offset`` from its
    geometric centre (body axes, m)."""
    half = np.array([0.05, 0.05, 0.17])
    normals = np.concatenate([np.eye(3), -np.eye(3)])
    areas = np.array([0.034, 0.034, 0.01] * 2)
    centroids = normals * half - np.asarray(offset)
    return aj.Facets(normals, areas, centroids)


def drag_np(facets, r, v, rho, A, cd=2.2, rate=aj.EARTH_ROTATION_RATE):
    """The drag torque's formula in numpy, facet by facet: the air co-rotating about the z axis."""
    v_rel = v - np.cross([0.0, 0.0, rate], r)
    v_body = A @ v_rel
    speed = np.linalg.norm(v_body)
    tau = np.zeros(3)
    for n, area, c in zip(np.asarray(facets.normals), np.asarray(facets.areas), np.asarray(facets.centroids),
                          strict=True):  # fmt: skip
        force = -0.5 * rho * speed**2 * cd * area * max(0.0, n @ v_body / speed) * v_body / speed
        tau += np.cross(c, force)
    return tau


def test_the_exponential_atmosphere_is_vallados_table():
    """At each band's base the density is the table's, its log slope is -1/H inside the band, and
    at each band's top it meets the next band's base density to within the table's rounding
    (measured: at most 2.3%, at 150 km; 0.6% above 200 km)."""
    atmosphere = aj.ExponentialAtmosphere()
    table = np.asarray(atmosphere.table)
    radius = aj.EARTH_RADIUS + 1e3 * table[:, 0]
    at_base = np.asarray(atmosphere(0.0, jnp.asarray(np.stack([radius, 0 * radius, 0 * radius], -1))))
    np.testing.assert_allclose(at_base, table[:, 1], rtol=1e-14)
    below_top = np.asarray(
        atmosphere(0.0, jnp.asarray(np.stack([radius[1:] - 1e-3, 0 * radius[1:], 0 * radius[1:]], -1)))
    )
    jump = below_top / table[1:, 1] - 1
    assert np.abs(jump).max() < 0.025 and np.abs(jump[table[1:, 0] > 200]).max() < 0.007, jump
    h = aj.EARTH_RADIUS + np.array([4.1e5, 4.2e5])
    rho = np.asarray(atmosphere(0.0, jnp.asarray(np.stack([h, 0 * h, 0 * h], -1))))
    np.testing.assert_allclose(np.log(rho[1] / rho[0]), -10.0 / 58.515, rtol=1e-12)


def test_a_sampled_atmosphere_is_exact_for_an_exponential_history():
    t = np.linspace(0.0, 600.0, 7)
    rho = 3e-12 * np.exp(-t / 250.0)
    atmosphere = aj.SampledAtmosphere(t, rho)
    s = np.linspace(0.0, 600.0, 101)
    np.testing.assert_allclose(
        np.asarray(atmosphere(jnp.asarray(s), None)), 3e-12 * np.exp(-s / 250.0), rtol=1e-13
    )


def test_the_drag_torque_is_its_formula_facet_by_facet(rng):
    """attjax's rows against the formula in numpy, at 30 random attitudes on a J2 orbit, with a
    centre of mass 2 cm off the geometric centre: to 1e-13 relative, facets facing away
    included (they feel nothing)."""
    facets = cubesat(offset=(0.01, -0.02, 0.03))
    drag = aj.AerodynamicTorque(facets, ORBIT, aj.ExponentialAtmosphere())
    args = aj.Dynamics(aj.InertiaTensor(np.diag([0.035, 0.036, 0.008])))
    worst = 0.0
    for q in random_unit_quaternions(rng, 30):
        t = float(rng.uniform(0.0, 5000.0))
        tau = np.asarray(drag(t, aj.QuaternionState(jnp.zeros(3), jnp.asarray(q)), args))
        r, v = np.asarray(ORBIT.position(t)), np.asarray(ORBIT.velocity(t))
        rho = float(aj.ExponentialAtmosphere()(t, jnp.asarray(r)))
        want = drag_np(facets, r, v, rho, attitude_matrix_np(q))
        worst = max(worst, np.linalg.norm(tau - want) / np.linalg.norm(want))
    assert worst < 1e-13, worst


def test_a_body_symmetric_about_its_centre_of_mass_feels_no_drag_torque(rng):
    """Every facet has its mirror through the centre of mass: the torques cancel to rounding,
    at any attitude; moved 2 cm off, the same body feels 2 cm times the drag force."""
    drag = aj.AerodynamicTorque(cubesat(), ORBIT, aj.ExponentialAtmosphere())
    args = aj.Dynamics(aj.Inertia(0.035, 0.036, 0.008))
    states = aj.QuaternionState(jnp.zeros((20, 3)), jnp.asarray(random_unit_quaternions(rng, 20)))
    tau = np.asarray(jax.vmap(lambda s: drag(100.0, s, args))(states))
    off = aj.AerodynamicTorque(cubesat(offset=(0.0, 0.0, 0.02)), ORBIT, aj.ExponentialAtmosphere())
    tau_off = np.asarray(jax.vmap(lambda s: off(100.0, s, args))(states))
    assert np.abs(tau).max() < 1e-15 * np.abs(tau_off).max()


def test_the_air_co_rotates_with_the_earth_fixed_frame():
    """With ``rotation=EarthRotation(epoch)`` the flow is the spacecraft's velocity relative to the
    Earth-fixed frame, ``R^T d/dt (R r)``, to 1e-8 (measured 2e-9: the frame's precession,
    ``|omega_p x r| / |v|`` = 6e-9, is not in the model's ``omega_E x r``); the default z pole
    tilts it by at most 4e-4 (25 years of precession from J2000). At rest (``air_rate=0``) the
    flow turns by up to ``asin(omega_E r / v)`` (3.7 degrees here), and the torque changes by
    more than 1% (measured 8-41% at 7 random attitudes: the facets' projections and the
    torque's direction move with the flow)."""
    epoch = "2025-06-01"
    rotation = aj.EarthRotation(epoch)
    atmosphere = aj.ExponentialAtmosphere()
    facets = cubesat(offset=(0.01, 0.0, 0.02))
    drag = aj.AerodynamicTorque(facets, ORBIT, atmosphere, rotation=rotation)
    t = jnp.linspace(0.0, 5400.0, 7)
    _, flow = drag.flow(t)

    def earth_fixed(s):
        return jnp.asarray(rotation(s)) @ ORBIT.position(s)

    for k, s in enumerate(t):
        _, rate = jax.jvp(earth_fixed, (s,), (jnp.ones_like(s),))
        relative = np.asarray(jnp.asarray(rotation(s)).T @ rate)
        np.testing.assert_allclose(
            np.asarray(flow[k]), relative / np.linalg.norm(relative), rtol=0, atol=1e-8
        )
    _, default = aj.AerodynamicTorque(facets, ORBIT, atmosphere).flow(t)
    assert np.abs(np.asarray(default - flow)).max() < 4e-4
    q = jnp.asarray(random_unit_quaternions(np.random.default_rng(3), 7))
    args = aj.Dynamics(aj.Inertia(0.035, 0.036, 0.008))
    at_rest = aj.AerodynamicTorque(facets, ORBIT, atmosphere, rotation=rotation, air_rate=0.0)

    def along(model):
        return np.asarray(jax.vmap(lambda s, x: model(s, aj.QuaternionState(jnp.zeros(3), x), args))(t, q))

    tau, tau_rest = along(drag), along(at_rest)
    change = np.linalg.norm(tau - tau_rest, axis=1) / np.linalg.norm(tau, axis=1)
    assert np.all(change > 0.01), change
    _, inertial = at_rest.flow(t)
    turn = np.arccos(np.clip(np.sum(np.asarray(inertial * flow), -1), -1, 1))
    r, v = np.asarray(ORBIT.position(t)), np.asarray(ORBIT.velocity(t))
    bound = np.arcsin(aj.EARTH_ROTATION_RATE * np.linalg.norm(r, axis=1) / np.linalg.norm(v, axis=1))
    assert np.all((0 < turn) & (turn <= bound)), (turn, bound)


def test_the_smooth_variant_has_the_exact_gradient_away_from_the_kink_and_its_documented_error_at_it():
    """``smooth=w`` against the exact ``max``: a facet at 30 deg to the flow, where the kink is
    far (|cos| = 0.5 >> w = 1e-3), has the exact torque to w^2 / (4 cos^2) = 1e-6 relative and
    the exact gradient in the attitude to 2e-6; edge-on, it feels w / 2 of its area."""
    plate = aj.Facets(np.array([[1.0, 0.0, 0.0]]), np.array([0.03]), np.array([[0.0, 0.0, 0.1]]))
    orbit = aj.CircularOrbit(aj.EARTH_RADIUS + 4e5)
    exact = aj.AerodynamicTorque(plate, orbit, aj.ExponentialAtmosphere(), air_rate=0.0)
    smooth = aj.AerodynamicTorque(plate, orbit, aj.ExponentialAtmosphere(), air_rate=0.0, smooth=1e-3)
    args = aj.Dynamics(aj.Inertia(0.03, 0.03, 0.01))

    def torque(model, angle):  # the body turned about z so that the flow meets the plate at angle
        half = 0.5 * (jnp.pi / 2 - angle)
        q = jnp.stack([0.0, 0.0, jnp.sin(half), jnp.cos(half)])
        return model(0.0, aj.QuaternionState(jnp.zeros(3), q), args)

    angle = jnp.radians(60.0)  # cos = 0.5 between the normal and the flow
    a, b = (np.asarray(torque(m, angle)) for m in (exact, smooth))
    np.testing.assert_allclose(b, a, rtol=(1e-3) ** 2 / (4 * 0.5**2) * 1.01)
    ga, gb = (np.asarray(jax.jacfwd(lambda x, m=m: torque(m, x))(angle)) for m in (exact, smooth))
    np.testing.assert_allclose(gb, ga, rtol=2e-6)
    edge = np.asarray(torque(smooth, jnp.asarray(np.pi / 2)))
    face = np.asarray(torque(exact, jnp.asarray(0.0)))
    np.testing.assert_allclose(np.linalg.norm(edge) / np.linalg.norm(face), 0.5e-3, rtol=1e-9)


@pytest.mark.bad_input
def test_bad_facets_and_drag_models_are_refused_naming_the_facet():
    n, a, c = np.eye(3), np.ones(3) * 0.01, np.zeros((3, 3))
    with pytest.raises(ValueError, match="facet 1's normal is not a unit vector: 1.1"):
        aj.Facets(n * np.array([[1.0], [1.1], [1.0]]), a, c)
    with pytest.raises(ValueError, match="facet 2's area is negative: -0.01"):
        aj.Facets(n, np.array([0.01, 0.01, -0.01]), c)
    with pytest.raises(ValueError, match=r"facet 0's specular \+ diffuse exceeds 1: 1.2"):
        aj.Facets(n, a, c, specular=np.array([0.6, 0.1, 0.1]), diffuse=np.array([0.6, 0.1, 0.1]))
    with pytest.raises(ValueError, match=r"facet 0's diffuse coefficient is outside \[0, 1\]: -0.1"):
        aj.Facets(n, a, c, diffuse=np.array([-0.1, 0.1, 0.1]))
    with pytest.raises(ValueError, match=r"Facets.centroids must have shape \(..., 3, 3\)"):
        aj.Facets(n, a, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="Facets.normals must be finite"):
        aj.Facets(n * np.nan, a, c)
    plate = aj.Facets(n[:1], a[:1], c[:1])
    with pytest.raises(TypeError, match="AerodynamicTorque.facets must be Facets"):
        aj.AerodynamicTorque(n, ORBIT, aj.ExponentialAtmosphere())
    with pytest.raises(TypeError, match="AerodynamicTorque.atmosphere must be a density model"):
        aj.AerodynamicTorque(plate, ORBIT, 1e-12)
    with pytest.raises(ValueError, match=r"AerodynamicTorque.cd must be positive, got -2.2"):
        aj.AerodynamicTorque(plate, ORBIT, aj.ExponentialAtmosphere(), cd=-2.2)
    with pytest.raises(ValueError, match="SampledAtmosphere.rho must be positive, got 0.0 at t = 1.0"):
        aj.SampledAtmosphere(np.array([0.0, 1.0]), np.array([1e-12, 0.0]))
    with pytest.raises(ValueError, match="base altitudes"):
        aj.ExponentialAtmosphere(table=((100.0, 1e-7, 6.0), (90.0, 1e-6, 5.0)))


def test_the_three_representations_and_the_splitting_take_the_drag_torque():
    """A CubeSat with its centre of mass 2 cm off, under smooth drag at 400 km (the kink would
    cost RK4 its order), spinning about x at 45 degrees from the inertial z axis: ZXZ angles,
    Andoyer variables and the splitting follow the quaternion run to their truncation errors.
    Measured: 1.1e-9, 2.9e-11 and 5.4e-10 in A after 1,000 s at 0.5 s, 16 and 15 times less
    for the angles and Andoyer's at 0.25 s (RK4's fourth order); bounded at 1e-8."""
    drag = aj.AerodynamicTorque(
        cubesat(offset=(0.01, -0.01, 0.02)), ORBIT, aj.ExponentialAtmosphere(), smooth=0.01
    )
    body = aj.Inertia(0.035, 0.036, 0.008)
    s = np.sin(np.pi / 4)
    q0 = np.asarray(aj.matrix_to_quaternion(np.array([[0, s, s], [1, 0, 0], [0, s, -s]])))
    start = aj.QuaternionState(jnp.array([0.02, 0.001, -0.0015]), jnp.asarray(q0))
    assert max(representations_disagree(start, body, drag, 0.5, 2000)) < 1e-8


@pytree_dataclass
class UniformFlow:
    """A spacecraft held at ``r`` moving at ``v`` (an orbit's ``position`` and ``velocity``): a
    uniform flow of constant density."""

    r: object
    v: object

    def position(self, t):
        return jnp.broadcast_to(self.r, (*jnp.shape(t), 3))

    def velocity(self, t):
        return jnp.broadcast_to(self.v, (*jnp.shape(t), 3))


def test_a_weathercock_oscillates_at_the_linear_theorys_frequency():
    """A 3U CubeSat flying nose first in a uniform flow (400 km's density at 7.67 km/s, the air
    at rest), its centre of mass ``d`` = 5 cm towards the nose, turned by ``phi`` about x. The
    nose face (area ``A_f``, ``h - d`` ahead of the centre of mass) and the side face that turns
    into the flow (``A_s``, at ``w`` to the side) give, to first order in ``phi``,
    ``tau_x = -q (A_s w - A_f (h - d)) phi``, ``q = 1/2 rho v^2 C_D``: a restoring torque, and
    small oscillations at ``omega^2 = q (A_s w - A_f (h - d)) / I_x``. The side faces' kink
    adds a ``phi |phi|`` term, so the amplitude is 1e-6 rad; RK4 at 10 s (0.02 rad of phase a
    step) over five periods: the period from the zero crossings matches to 1e-4 (measured
    1.4e-6)."""
    velocity = np.array([0.0, 0.0, 7670.0])  # inertial, along z: the body's nose is +z
    position = np.array([aj.EARTH_RADIUS + 4e5, 0.0, 0.0])
    uniform = UniformFlow(jnp.asarray(position), jnp.asarray(velocity))
    nose = 0.05
    drag = aj.AerodynamicTorque(
        cubesat(offset=(0.0, 0.0, nose)), uniform, aj.ExponentialAtmosphere(), air_rate=0.0
    )
    rho = float(aj.ExponentialAtmosphere()(0.0, jnp.asarray(position)))
    q_dyn = 0.5 * rho * 7670.0**2 * 2.2
    side, front, width, length = 0.034, 0.01, 0.05, 0.17
    inertia = aj.Inertia(0.035, 0.036, 0.008)
    omega = np.sqrt(q_dyn * (side * width - front * (length - nose)) / 0.035)
    period = 2 * np.pi / omega
    phi0 = 1e-6
    q0 = jnp.array([np.sin(phi0 / 2), 0.0, 0.0, np.cos(phi0 / 2)])
    steps = int(5 * period / 10.0)
    state0 = aj.QuaternionState(jnp.zeros(3), q0)
    sol = aj.propagate(state0, inertia, dt=10.0, n_steps=steps, saveat=aj.SaveAt(every=1), torque=drag)
    phi = 2 * np.arctan2(np.asarray(sol.ys.q)[:, 0], np.asarray(sol.ys.q)[:, 3])
    t = np.asarray(sol.ts)
    up = np.flatnonzero((phi[:-1] < 0) & (phi[1:] >= 0))  # upward zero crossings, interpolated
    crossings = t[up] - phi[up] * (t[up + 1] - t[up]) / (phi[up + 1] - phi[up])
    measured = np.mean(np.diff(crossings))
    assert len(crossings) >= 4 and np.abs(phi).max() < 1.01 * phi0
    assert abs(measured / period - 1) < 1e-4, measured / period - 1
