"""Independent references for torqued bodies: Basilisk (the AVS Lab's simulator: hub with
products of inertia and its GravityGradientEffector on the same orbit; its centred dipole
field and MtbEffector) and scipy DOP853."""

import sys
from pathlib import Path

import numpy as np
from test_torques import INCLINED, TENSOR, TUMBLE

import attjax as aj
from conftest import dop853_reference

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import basilisk_reference  # noqa: E402

HORIZON = 6000.0
SAMPLES = np.arange(0.0, HORIZON + 1, 600.0)


def test_attjax_matches_basilisk_and_dop853_under_gravity_gradient():
    # bsk is a test dependency (pyproject's test extra): missing, this fails instead of skipping
    assert basilisk_reference.available(), "Basilisk (bsk) is not installed: pip install -e '.[test]'"
    omega_ref, A_ref = dop853_reference(TUMBLE, TENSOR.matrix, INCLINED, SAMPLES)
    orbit = dict(radius=7.0e6, inclination=0.5, raan=0.3, arg_lat0=0.1)
    # Basilisk's RKF78 restarts at the task step, which sets its accuracy (torques notes)
    t_b, omega_b, A_b, _ = basilisk_reference.simulate(
        TENSOR.matrix,
        TUMBLE.omega,
        aj.quaternion_to_matrix(TUMBLE.q),
        dt=0.5,
        n_steps=12_000,
        save_every=1200,
        integrator="rkf78",
        **orbit,
    )
    np.testing.assert_allclose(t_b, SAMPLES)
    traj = aj.propagate(
        TUMBLE,
        TENSOR,
        dt=0.5,
        n_steps=12_000,
        saveat=aj.SaveAt(every=1200),
        torque=aj.GravityGradient(INCLINED),
    ).ys
    A = np.asarray(aj.attitude_matrix(traj))
    basilisk_error = np.abs(A_b - A_ref).max()
    attjax_error = np.abs(A - A_ref).max()
    # Basilisk at this task step: 1e-13 in the notes, measured 7e-14 (its flown orbit stays
    # within 4e-7 m of the analytic one); attjax's RK4 at 0.5 s: 1.1e-12 at 1 s / 2^4 = 7e-14,
    # measured 6e-14. Both sit at the rounding floor of 12,000 steps.
    assert basilisk_error < 2e-13
    assert attjax_error < 2e-13
    np.testing.assert_allclose(A, A_b, rtol=0, atol=basilisk_error + attjax_error)
    np.testing.assert_allclose(traj.omega, omega_b, rtol=0, atol=1e-15)
    np.testing.assert_allclose(traj.omega, omega_ref, rtol=0, atol=1e-15)


def test_mrp_conversions_round_trip(rng):
    for q in rng.normal(size=(5, 4)):
        A = np.asarray(aj.quaternion_to_matrix(q / np.linalg.norm(q)))
        np.testing.assert_allclose(
            basilisk_reference.mrp_to_matrix(basilisk_reference.matrix_to_mrp(A)), A, atol=1e-14
        )


def basilisk_dipole_field(coefficients, positions):
    """Basilisk's ``magneticFieldCenteredDipole`` (IGRF's first degree, in tesla) at inertial
    positions, with the planet-fixed frame set to the inertial one (``J20002Pfix = I``)."""
    from Basilisk.architecture import messaging

    field, planet_msg = basilisk_reference.centred_dipole(coefficients)
    state = messaging.SCStatesMsgPayload()
    state_msg = messaging.SCStatesMsg()
    field.addSpacecraftToModel(state_msg)
    out = []
    for r in positions:
        state.r_BN_N = list(map(float, r))
        state_msg.write(state)
        field.Reset(0)
        field.UpdateState(0)
        out.append(field.envOutMsgs[0].read().magField_N)
    return np.array(out)


def test_the_dipole_field_is_basilisks_centred_dipole(rng):
    """IGRF-14's 2025 dipole at 20 random positions from 6,400 to 42,000 km: 1e-12 relative."""
    coefficients = np.array([-29350.0, -1410.3, 4545.5])  # g10, g11, h11, nT
    positions = rng.normal(size=(20, 3))
    positions *= rng.uniform(6.4e6, 4.2e7, (20, 1)) / np.linalg.norm(positions, axis=1, keepdims=True)
    field = aj.DipoleField("2025-01-01", coefficients=coefficients, rotation=lambda t: np.eye(3))
    np.testing.assert_array_equal(aj.DipoleField("2025-01-01").coefficients, coefficients)  # the 2025 column
    want = basilisk_dipole_field(coefficients, positions)
    got = np.asarray(field(0.0, positions))
    assert np.max(np.linalg.norm(got - want, axis=1) / np.linalg.norm(want, axis=1)) < 1e-12


def one_step_spacecraft(J, omega0, A0, r0, v0, dt):
    """A Basilisk simulation of one rigid hub (4 kg, tensor ``J``) about a point-mass Earth,
    starting from the state given, on a task of step ``dt``: ``(sim, sc, kept)``, ``kept``
    what must outlive the run."""
    from Basilisk.simulation import spacecraft
    from Basilisk.utilities import SimulationBaseClass, macros, simIncludeGravBody

    sim = SimulationBaseClass.SimBaseClass()
    sim.CreateNewProcess("dynamics").addTask(sim.CreateNewTask("task", macros.sec2nano(dt)))
    sc = spacecraft.Spacecraft()
    sc.ModelTag = "body"
    sc.hub.mHub = 4.0
    sc.hub.r_BcB_B = [[0.0], [0.0], [0.0]]
    sc.hub.IHubPntBc_B = np.asarray(J, float).tolist()
    sc.hub.r_CN_NInit = np.asarray(r0, float).reshape(3, 1).tolist()
    sc.hub.v_CN_NInit = np.asarray(v0, float).reshape(3, 1).tolist()
    sc.hub.sigma_BNInit = basilisk_reference.matrix_to_mrp(A0).reshape(3, 1).tolist()
    sc.hub.omega_BN_BInit = np.asarray(omega0, float).reshape(3, 1).tolist()
    sim.AddModelToTask("task", sc)
    gravity = simIncludeGravBody.gravBodyFactory()
    earth = gravity.createEarth()
    earth.isCentralBody, earth.mu = True, basilisk_reference.EARTH_MU
    gravity.addBodiesTo(sc)
    return sim, sc, gravity


def basilisk_mtb_torque(J, omega0, A0, r0, v0, moment, coefficients, dt=0.1):
    """Basilisk's ``MtbEffector`` torque (three rods along the body axes, commanded to
    ``moment``) in its ``magneticFieldCenteredDipole`` after one task step from the state given,
    with the state and the field it used: ``(tau, sigma_BN, r_BN_N, B_N)``."""
    from Basilisk.utilities import macros

    sim, sc, kept = one_step_spacecraft(J, omega0, A0, r0, v0, dt)
    mtb, field, messages = basilisk_reference.add_constant_dipole(sim, sc, moment, coefficients)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(macros.sec2nano(dt))
    sim.ExecuteSimulation()
    state = sc.scStateOutMsg.read()
    B_N = np.array(field.envOutMsgs[0].read().magField_N)
    mtb.computeForceTorque(dt, dt)  # its recorder reads zero at t = 0: the torque after one step
    return np.array(mtb.torqueExternalPntB_B).ravel(), np.array(state.sigma_BN), np.array(state.r_BN_N), B_N


def test_the_magnetic_dipole_torque_is_basilisks_mtb_effector(rng):
    """At 5 random states on a 6,900 km orbit, a constant dipole of three rods in Basilisk's
    centred dipole: attjax's MagneticDipole at Basilisk's own state and position gives its
    torque to 1e-12 relative."""
    import types

    coefficients = np.array([-29350.0, -1410.3, 4545.5])
    J = np.array([[0.03, 0.001, 0.0], [0.001, 0.025, -0.002], [0.0, -0.002, 0.01]])
    field = aj.DipoleField("2025-01-01", coefficients=coefficients, rotation=lambda t: np.eye(3))
    worst = 0.0
    for _ in range(5):
        q0 = rng.normal(size=4)
        A0 = np.asarray(aj.quaternion_to_matrix(q0 / np.linalg.norm(q0)))
        direction = rng.normal(size=3)
        r0 = 6.9e6 * direction / np.linalg.norm(direction)
        v0 = 7600.0 * np.cross(r0, rng.normal(size=3))
        v0 = 7600.0 * v0 / np.linalg.norm(v0)
        moment = rng.normal(size=3) * 0.02
        omega0 = rng.normal(size=3) * 0.02
        tau_b, sigma, r, _ = basilisk_mtb_torque(J, omega0, A0, r0, v0, moment, coefficients)
        q = np.asarray(aj.matrix_to_quaternion(basilisk_reference.mrp_to_matrix(sigma)))
        orbit = types.SimpleNamespace(position=lambda t, r=r: r)  # where Basilisk evaluated its field
        torque = aj.MagneticDipole(field, orbit, moment)
        state = aj.QuaternionState(np.zeros(3), q)
        tau = np.asarray(torque(0.1, state, aj.Dynamics(aj.InertiaTensor(J))))
        worst = max(worst, np.linalg.norm(tau - tau_b) / np.linalg.norm(tau_b))
    assert worst < 1e-12, worst  # measured: 8.5e-16


def basilisk_drag_torque(J, omega0, A0, r0, v0, facets, density, scale_height, dt=0.1):
    """Basilisk's ``facetDragDynamicEffector`` torque in its ``exponentialAtmosphere`` (one band:
    ``density`` at the surface and ``scale_height``, m) after one task step from the state given,
    with the state it used: ``(tau, sigma_BN, r_BN_N, v_BN_N)``. No wind message: Basilisk's
    flow is the hub's inertial velocity."""
    from Basilisk.simulation import exponentialAtmosphere, facetDragDynamicEffector
    from Basilisk.utilities import macros

    sim, sc, kept = one_step_spacecraft(J, omega0, A0, r0, v0, dt)
    atmosphere = exponentialAtmosphere.ExponentialAtmosphere()
    atmosphere.ModelTag = "atmosphere"
    atmosphere.planetRadius = aj.EARTH_RADIUS
    atmosphere.baseDensity = density
    atmosphere.scaleHeight = scale_height
    atmosphere.addSpacecraftToModel(sc.scStateOutMsg)
    sim.AddModelToTask("task", atmosphere)
    drag = facetDragDynamicEffector.FacetDragDynamicEffector()
    drag.ModelTag = "drag"
    for n, area, c in zip(np.asarray(facets.normals), np.asarray(facets.areas), np.asarray(facets.centroids),
                          strict=True):  # fmt: skip
        drag.addFacet(float(area), 2.2, n.tolist(), c.tolist())
    drag.atmoDensInMsg.subscribeTo(atmosphere.envOutMsgs[0])
    sc.addDynamicEffector(drag)
    sim.AddModelToTask("task", drag)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(macros.sec2nano(dt))
    sim.ExecuteSimulation()
    state = sc.scStateOutMsg.read()
    drag.computeForceTorque(0.0, 0.0)
    tau = np.array(drag.torqueExternalPntB_B).ravel()
    return tau, np.array(state.sigma_BN), np.array(state.r_BN_N), np.array(state.v_BN_N)


def test_the_drag_torque_is_basilisks_facet_drag_effector(rng):
    """At 10 random attitudes and rates on a 400 km orbit, a 3U CubeSat's six faces with its
    centre of mass 2 cm off, in Basilisk's one-band exponential atmosphere: attjax's
    AerodynamicTorque with the air at rest (``air_rate=0``, Basilisk's flow without a wind
    message), at Basilisk's own state, gives its torque to 1e-12 relative."""
    import types

    half = np.array([0.05, 0.05, 0.17])
    normals = np.concatenate([np.eye(3), -np.eye(3)])
    facets = aj.Facets(normals, np.array([0.034, 0.034, 0.01] * 2), normals * half - [0.01, -0.02, 0.02])
    density, scale_height = 1.217, 8500.0  # Basilisk's own defaults
    atmosphere = aj.ExponentialAtmosphere(table=((0.0, density, scale_height / 1e3),))
    J = np.diag([0.035, 0.036, 0.008])
    worst = 0.0
    for _ in range(10):
        q0 = rng.normal(size=4)
        A0 = np.asarray(aj.quaternion_to_matrix(q0 / np.linalg.norm(q0)))
        direction = rng.normal(size=3)
        r0 = (aj.EARTH_RADIUS + 4e5) * direction / np.linalg.norm(direction)
        v0 = np.cross(r0, rng.normal(size=3))
        v0 = 7670.0 * v0 / np.linalg.norm(v0)
        tau_b, sigma, r, v = basilisk_drag_torque(J, rng.normal(size=3) * 0.02, A0, r0, v0, facets, density,
                                                  scale_height)  # fmt: skip
        q = np.asarray(aj.matrix_to_quaternion(basilisk_reference.mrp_to_matrix(sigma)))
        orbit = types.SimpleNamespace(
            position=lambda t, r=r: np.asarray(r), velocity=lambda t, v=v: np.asarray(v)
        )
        drag = aj.AerodynamicTorque(facets, orbit, atmosphere, air_rate=0.0)
        tau = np.asarray(drag(0.1, aj.QuaternionState(np.zeros(3), q), aj.Dynamics(aj.InertiaTensor(J))))
        worst = max(worst, np.linalg.norm(tau - tau_b) / np.linalg.norm(tau_b))
    assert worst < 1e-12, worst  # measured: 1.1e-15
