"""Independent references for torqued bodies: Basilisk (the AVS Lab's simulator: hub with
products of inertia and its GravityGradientEffector on the same orbit) and scipy DOP853."""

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
    from Basilisk.simulation import magneticFieldCenteredDipole

    field = magneticFieldCenteredDipole.MagneticFieldCenteredDipole()
    field.g10, field.g11, field.h11 = (1e-9 * c for c in coefficients)  # nT -> T: its unit
    field.planetRadius = 6371.2e3
    planet = messaging.SpicePlanetStateMsgPayload()
    planet.J20002Pfix = np.eye(3).tolist()
    planet_msg = messaging.SpicePlanetStateMsg().write(planet)
    field.planetPosInMsg.subscribeTo(planet_msg)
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
