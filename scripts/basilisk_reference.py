"""Basilisk (the AVS Lab's spacecraft simulator, ``bsk`` on PyPI) as an independent reference.

One rigid ``Spacecraft`` hub (products of inertia in ``IHubPntBc_B``, centre of mass at the
body origin) on a circular orbit about a point-mass Earth with a ``GravityGradientEffector``,
integrated by Basilisk's RK4 or RKF78 at a fixed task step. Basilisk's attitude is the MRP
``sigma_BN`` (switched to the shadow set after each step); its DCM ``[BN]`` is attjax's ``A``.

    from basilisk_reference import simulate
    t, omega, A, seconds = simulate(J, omega0, A0, radius=7.0e6, inclination=0.5, dt=1.0, n_steps=6000)
"""

import time

import numpy as np

EARTH_MU = 3.986004418e14  # attjax's; Basilisk's createEarth uses 3.986004415e14, so it is set here


def available():
    """Whether Basilisk can be imported here."""
    try:
        import Basilisk  # noqa: F401
    except ImportError:
        return False
    return True


def matrix_to_mrp(A):
    """MRP ``sigma`` of a DCM (the short rotation, ``|sigma| <= 1``)."""
    A = np.asarray(A, float)
    q4 = 0.5 * np.sqrt(max(1.0 + np.trace(A), 0.0))
    if q4 > 1e-6:
        e = np.array([A[1, 2] - A[2, 1], A[2, 0] - A[0, 2], A[0, 1] - A[1, 0]]) / (4 * q4)
    else:  # a half turn: the axis from the symmetric part
        w, V = np.linalg.eigh(0.5 * (A + A.T))
        e = V[:, np.argmax(w)]
    return e / (1 + q4)


def mrp_to_matrix(sigma):
    """DCM ``[BN]`` of MRPs ``(..., 3)``."""
    s = np.asarray(sigma, float)
    s2 = np.sum(s * s, axis=-1)[..., None, None]
    x = np.zeros(s.shape[:-1] + (3, 3))
    x[..., 0, 1], x[..., 0, 2], x[..., 1, 2] = -s[..., 2], s[..., 1], -s[..., 0]
    x[..., 1, 0], x[..., 2, 0], x[..., 2, 1] = s[..., 2], -s[..., 1], s[..., 0]
    eye = np.broadcast_to(np.eye(3), x.shape)
    return eye + (8 * x @ x - 4 * (1 - s2) * x) / (1 + s2) ** 2


def orbit_state(radius, inclination, raan, arg_lat0, mu=EARTH_MU):
    """Inertial position and velocity at ``t = 0`` of attjax's ``CircularOrbit``."""
    co, so, ci, si = np.cos(raan), np.sin(raan), np.cos(inclination), np.sin(inclination)
    cu, su = np.cos(arg_lat0), np.sin(arg_lat0)
    r_hat = np.array([co * cu - so * su * ci, so * cu + co * su * ci, su * si])
    h_hat = np.array([so * si, -co * si, ci])
    n = np.sqrt(mu / radius**3)
    return radius * r_hat, radius * n * np.cross(h_hat, r_hat)


def centred_dipole(coefficients):
    """Basilisk's ``magneticFieldCenteredDipole`` of IGRF's first degree (``(g10, g11, h11)``,
    nT), with the planet-fixed frame the inertial one (``J20002Pfix = I``: no SPICE kernels
    here), and the message that holds it: ``(field, planet_msg)``."""
    from Basilisk.architecture import messaging
    from Basilisk.simulation import magneticFieldCenteredDipole

    field = magneticFieldCenteredDipole.MagneticFieldCenteredDipole()
    field.g10, field.g11, field.h11 = (1e-9 * c for c in coefficients)  # nT -> T: its unit
    field.planetRadius = 6371.2e3
    planet = messaging.SpicePlanetStateMsgPayload()
    planet.J20002Pfix = np.eye(3).tolist()
    planet_msg = messaging.SpicePlanetStateMsg().write(planet)
    field.planetPosInMsg.subscribeTo(planet_msg)
    return field, planet_msg


def add_constant_dipole(sim, sc, moment, coefficients):
    """A dipole fixed in the body of ``sc``: three rods of an ``MtbEffector`` along the body
    axes, commanded to ``moment`` (A m^2, no saturation), in ``centred_dipole``'s field. Returns
    ``(mtb, field, messages)``; keep the messages alive as long as the simulation."""
    from Basilisk.architecture import messaging
    from Basilisk.simulation import MtbEffector

    field, planet_msg = centred_dipole(coefficients)
    field.addSpacecraftToModel(sc.scStateOutMsg)
    sim.AddModelToTask("task", field)
    params = messaging.MTBArrayConfigMsgPayload()
    params.numMTB = 3
    params.GtMatrix_B = list(np.eye(3).ravel()) + [0.0] * (108 - 9)  # row-major, padded
    params.maxMtbDipoles = [1e3] * 3 + [0.0] * 33
    params_msg = messaging.MTBArrayConfigMsg().write(params)
    command = messaging.MTBCmdMsgPayload()
    command.mtbDipoleCmds = list(map(float, moment)) + [0.0] * 33
    command_msg = messaging.MTBCmdMsg().write(command)
    mtb = MtbEffector.MtbEffector()
    mtb.mtbCmdInMsg.subscribeTo(command_msg)
    mtb.mtbParamsInMsg.subscribeTo(params_msg)
    mtb.magInMsg.subscribeTo(field.envOutMsgs[0])
    sc.addDynamicEffector(mtb)
    sim.AddModelToTask("task", mtb)
    return mtb, field, (planet_msg, params_msg, command_msg)


def simulate(J, omega0, A0, *, radius, inclination=0.0, raan=0.0, arg_lat0=0.0, dt, n_steps,
             save_every=None, integrator="rk4", mu=EARTH_MU, gravity_gradient=True, dipole=None):  # fmt: skip
    """Run Basilisk; returns ``(t, omega (n, 3), A (n, 3, 3), seconds)``, sampled every
    ``save_every`` steps (the final state only by default), ``seconds`` the wall time of
    ``ExecuteSimulation``. ``dipole``: ``(moment, coefficients)``, a constant dipole in the
    centred dipole field (``add_constant_dipole``)."""
    from Basilisk.simulation import GravityGradientEffector, spacecraft, svIntegrators
    from Basilisk.utilities import SimulationBaseClass, macros, simIncludeGravBody

    save_every = save_every or n_steps
    sim = SimulationBaseClass.SimBaseClass()
    process = sim.CreateNewProcess("dynamics")
    process.addTask(sim.CreateNewTask("task", macros.sec2nano(dt)))
    sc = spacecraft.Spacecraft()
    sc.ModelTag = "body"
    sc.hub.mHub = 100.0
    sc.hub.r_BcB_B = [[0.0], [0.0], [0.0]]
    sc.hub.IHubPntBc_B = np.asarray(J, float).tolist()
    r0, v0 = orbit_state(radius, inclination, raan, arg_lat0, mu)
    sc.hub.r_CN_NInit = r0.reshape(3, 1).tolist()
    sc.hub.v_CN_NInit = v0.reshape(3, 1).tolist()
    sc.hub.sigma_BNInit = matrix_to_mrp(A0).reshape(3, 1).tolist()
    sc.hub.omega_BN_BInit = np.asarray(omega0, float).reshape(3, 1).tolist()
    step = {"rk4": svIntegrators.svIntegratorRK4, "rkf78": svIntegrators.svIntegratorRKF78}[integrator](sc)
    sc.setIntegrator(step)
    sim.AddModelToTask("task", sc)
    gravity = simIncludeGravBody.gravBodyFactory()
    earth = gravity.createEarth()
    earth.isCentralBody = True
    earth.mu = mu
    gravity.addBodiesTo(sc)
    if gravity_gradient:
        gg = GravityGradientEffector.GravityGradientEffector()
        gg.ModelTag = "gravityGradient"
        gg.addPlanetName(earth.planetName)
        sc.addDynamicEffector(gg)
        sim.AddModelToTask("task", gg)
    if dipole is not None:
        kept = add_constant_dipole(sim, sc, *dipole)  # noqa: F841 (its messages must outlive the run)
    recorder = sc.scStateOutMsg.recorder(macros.sec2nano(save_every * dt))
    sim.AddModelToTask("task", recorder)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(macros.sec2nano(n_steps * dt))
    start = time.perf_counter()
    sim.ExecuteSimulation()
    seconds = time.perf_counter() - start
    t = np.asarray(recorder.times()) * macros.NANO2SEC
    return t, np.asarray(recorder.omega_BN_B), mrp_to_matrix(np.asarray(recorder.sigma_BN)), seconds
