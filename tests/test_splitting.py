"""Splitting solvers (the exact free flow and torque kicks): observed order against DOP853,
exactness torque-free, bounded Jacobi integral over long horizons, gyrostats and
rate-dependent torques, batches, gradients, float32 and bad input.

Each run of the exact flow is a large program (2-6 s to compile here), so the order runs
share one: ``n_steps = 4N`` saving every ``N`` steps, run at ``h``, ``h/2`` and ``h/4``,
reaches ``T = N h`` at its first, second and fourth sample.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_torques import INCLINED, ORBIT, PITCH_BODY, TENSOR, TUMBLE, orbit_aligned

import attjax as aj
from conftest import as_state, dop853_reference

HORIZON = 6000.0
ROTOR = np.array([0.0005, -0.0003, 0.001])  # kg m^2 rad/s, about half of J omega
DAMPING = 1e-4  # N m s: a time constant of about 1e4 s
STRANG = aj.Splitting("strang")


def damping(t, state, args):
    return -DAMPING * state.omega


def state_error(omega, A, omega_ref, A_ref):
    """The larger of the relative rate error and the attitude matrix error."""
    return max(np.abs(omega - omega_ref).max() / np.abs(omega_ref).max(), np.abs(A - A_ref).max())


def errors_at_horizon(solver, n, gyrostat=False):
    """State errors at ``HORIZON`` with steps ``h, h/2, h/4`` (``h = HORIZON / n``), one program:
    under gravity gradient, and with ``gyrostat`` also ``ROTOR`` and the ``damping`` torque."""
    rotor = ROTOR if gyrostat else None
    omega_ref, A_ref = dop853_reference(
        TUMBLE, TENSOR.matrix, INCLINED, [HORIZON], rotor=rotor, damping=DAMPING if gyrostat else 0.0
    )
    torque = [aj.GravityGradient(INCLINED), *([damping] if gyrostat else [])]
    errors = []
    for refine in (1, 2, 4):  # the refine-th sample is at HORIZON
        traj = aj.propagate(
            TUMBLE, TENSOR, dt=HORIZON / (n * refine), n_steps=4 * n, saveat=aj.SaveAt(every=n),
            torque=torque, rotor_momentum=rotor, solver=solver,
        ).ys  # fmt: skip
        omega, A = np.asarray(traj.omega[refine]), np.asarray(aj.attitude_matrix(traj)[refine])
        errors.append(state_error(omega, A, omega_ref[-1], A_ref[-1]))
    return np.array(errors)


def observed_orders(errors):
    return np.log2(errors[:-1] / errors[1:])


@pytest.mark.parametrize(
    "scheme, free_flow, n",
    [("strang", "exact", 40), ("yoshida", "exact", 80), ("blanes-moan", "exact", 64),
     ("strang", "rotations", 40), ("yoshida", "rotations", 80)],
)  # fmt: skip
def test_observed_order_against_dop853(scheme, free_flow, n):
    """A tumbler with products of inertia under gravity gradient: order 2 or 4, measured
    2.02 / 2.00, 3.97 / 3.99 and 4.05 / 4.01 (steps from 150, 75 and 94 s, where the errors
    are 9e-3, 6e-5 and 1.4e-7: Blanes-Moan's error constant is about 500 times Yoshida's
    smaller), all far above DOP853's 1e-13. With the free flow split into rotations about
    the axes: 1.99 / 2.00 (Strang, errors from 0.13) and 4.07 / 4.02 (Yoshida, from 3.3e-4)."""
    solver = aj.Splitting(scheme, free_flow=free_flow)
    errors = errors_at_horizon(solver, n)
    assert errors[-1] > 1e-10, errors  # the reference's error is not what is measured
    np.testing.assert_allclose(observed_orders(errors), solver.order, atol=0.1)


def test_gyrostat_and_rate_dependent_torque_keep_the_order():
    """A rotor momentum (omega x h) and a damping torque of one's own make the kick depend on
    omega: one RK4 step per kick keeps the scheme's order (measured 4.05 / 4.01 here, and
    2.01 / 2.00 with Strang's)."""
    solver = aj.Splitting("blanes-moan")
    errors = errors_at_horizon(solver, 64, gyrostat=True)
    assert errors[-1] > 1e-10, errors
    np.testing.assert_allclose(observed_orders(errors), solver.order, atol=0.1)


@functools.cache
def free_case():
    """Three tumblers with products of inertia, and ``exact`` at 11 samples 2000 s apart."""
    q = np.random.default_rng(12).normal(size=(3, 4))
    state = as_state(
        [[0.002, -0.001, 0.0015], [0.01, 0.0, 0.0], [0.004, 0.004, -0.001]],
        q / np.linalg.norm(q, axis=-1, keepdims=True),
    )
    return state, aj.exact(state, TENSOR, 2000.0 * np.arange(11))


@pytest.mark.parametrize("dtype", [jnp.float64, jnp.float32])
def test_torque_free_equals_exact_at_any_step(dtype):
    """No torque, no rotor: each step is the exact flow, so 10 steps of 2000 s (several radians
    of phase each, about 200 in all) are ``exact`` to rounding, for a tensor and a batch, and
    |q| stays 1. Rounding grows with the phase: measured 470 and 950 eps at the horizon; the
    bound is 2000 eps (the float32 run is compared with the float64 solution)."""
    state, reference = free_case()
    state = jax.tree.map(lambda x: jnp.asarray(x, dtype), state)
    inertia = aj.InertiaTensor(jnp.asarray(TENSOR.matrix, dtype))
    traj = aj.propagate(state, inertia, dt=2000.0, n_steps=10, solver=aj.Splitting("strang")).ys
    assert traj.q.dtype == dtype
    tolerance = 2000 * float(jnp.finfo(dtype).eps)
    A, A_ref = aj.attitude_matrix(traj), aj.attitude_matrix(reference)
    np.testing.assert_allclose(A, A_ref, rtol=0, atol=tolerance)
    np.testing.assert_allclose(traj.omega, reference.omega, rtol=0, atol=tolerance * 0.01)  # |omega| <= 0.01
    np.testing.assert_allclose(jnp.linalg.norm(traj.q, axis=-1), 1.0, rtol=0, atol=tolerance)


def _rotation(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    i, j = [k for k in range(3) if k != axis]
    R = np.eye(3)
    R[i, i] = R[j, j] = c
    R[i, j], R[j, i] = s, -s
    return R


# a gravity-gradient libration about the stable equilibrium: roll 0.1, pitch 0.3, yaw 0.1 rad
# from the orbit frame, at rest in it (the libration periods are about 5300 s)
LIBRATION = orbit_aligned(_rotation(0, 0.1) @ _rotation(1, 0.3) @ _rotation(2, 0.1))
LONG_HORIZONS = {
    # case: (state, inertia, horizon (s), step (s), splitting)
    "tumbler, 200 orbits": (TUMBLE, TENSOR, 200 * float(ORBIT.period), 200.0, aj.Splitting()),
    "libration, 1e8 s": (LIBRATION, PITCH_BODY, 1e8, 200.0, STRANG),
}


@pytest.mark.parametrize("case", LONG_HORIZONS)
def test_jacobi_integral_stays_bounded_where_rk4_drifts(case):
    """At a step where RK4's Jacobi integral drifts, the splitting's stays bounded with no
    trend, and |q| = 1 to rounding. Measured, Jacobi error in the first and second halves:
    the tumbler over 200 orbits (1.2e6 s) at 200 s, RK4 0.057 then 0.14, Blanes-Moan 3.7e-6
    in both; the libration over 1e8 s (5e5 steps of 200 s), RK4 0.18 then 36, Strang 2.8e-3
    then 2.6e-3, with |q| - 1 at 2e-16."""
    state, inertia, horizon, dt, splitting = LONG_HORIZONS[case]
    n_steps = round(horizon / dt)
    runs = {}
    for name, solver in (("rk4", aj.RK4()), ("splitting", splitting)):
        solution = aj.propagate(
            state,
            inertia,
            dt=dt,
            n_steps=n_steps,
            saveat=aj.SaveAt(every=n_steps // 100),
            torque=aj.GravityGradient(ORBIT),
            solver=solver,
        )
        t, traj = solution.ts, solution.ys  # fmt: skip
        E = np.asarray(aj.jacobi_integral(traj, inertia, ORBIT, t))
        runs[name] = np.abs(E / E[0] - 1), traj
    rk4, _ = runs["rk4"]
    split, traj = runs["splitting"]
    assert rk4[51:].max() > 2 * rk4[:51].max()  # RK4 drifts
    assert split[51:].max() < 1.1 * split[:51].max()  # no trend
    assert split.max() < 1e-3 * rk4.max()
    np.testing.assert_allclose(jnp.linalg.norm(traj.q, axis=-1), 1.0, rtol=0, atol=1e-14)


def test_rotation_free_flow_keeps_momentum_and_a_bounded_energy():
    """Torque-free, the rotations about the axes are a Poisson map: ``|G|`` is kept to rounding
    and the energy error is bounded, with no trend (5000 steps of 20 s on a tensor, a phase of
    about 0.05-0.2 rad per step). Measured: ``|G|`` to 1.3e-14; the energy error 1.5e-4, 5.5e-4
    and 3.7e-5 for the three bodies, the same to 1% in both halves."""
    state, inertia = free_case()[0], TENSOR
    rotations = aj.Splitting("strang", free_flow="rotations")
    traj = aj.propagate(
        state, inertia, dt=20.0, n_steps=5000, saveat=aj.SaveAt(every=50), solver=rotations
    ).ys
    G = np.linalg.norm(np.asarray(aj.angular_momentum_body(traj, inertia)), axis=-1)
    E = np.asarray(aj.kinetic_energy(traj, inertia))
    energy = np.abs(E / E[:, :1] - 1)
    np.testing.assert_allclose(G, np.broadcast_to(G[:, :1], G.shape), rtol=1e-13)
    assert np.all(energy[:, 51:].max(1) < 1.1 * energy[:, :51].max(1))
    np.testing.assert_allclose(jnp.linalg.norm(traj.q, axis=-1), 1.0, rtol=0, atol=1e-14)


def test_batch_equals_single_runs(rng):
    omega = rng.normal(size=(2, 3)) * 0.003
    q = rng.normal(size=(2, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    kw = dict(
        dt=100.0, n_steps=6, saveat=aj.SaveAt(every=3), torque=aj.GravityGradient(INCLINED), solver=STRANG
    )
    batch = aj.propagate(as_state(omega, q), TENSOR, **kw).ys
    for i in range(2):
        one = aj.propagate(as_state(omega[i], q[i]), TENSOR, **kw).ys
        np.testing.assert_allclose(batch.omega[i], one.omega, rtol=1e-14, atol=1e-18)
        np.testing.assert_allclose(batch.q[i], one.q, rtol=0, atol=1e-14)


def test_derivative_matches_central_differences():
    """d(final omega)/d(omega0) through two exact flows and three kicks (forward mode)."""
    kw = dict(
        dt=300.0, n_steps=2, saveat=aj.SaveAt(every=2), torque=aj.GravityGradient(INCLINED), solver=STRANG
    )

    def final(omega0):
        traj = aj.propagate(aj.QuaternionState(omega0, TUMBLE.q), TENSOR, **kw).ys
        return traj.omega[-1]

    omega0 = jnp.asarray(TUMBLE.omega)
    jacobian = jax.jacfwd(final)(omega0)
    step = 1e-4 * jnp.abs(omega0).max()
    central = jnp.stack(
        [(final(omega0 + step * e) - final(omega0 - step * e)) / (2 * step) for e in jnp.eye(3)], -1
    )
    # central differences: O(step^2) = 1e-8 relative truncation, O(eps / 1e-4) rounding
    np.testing.assert_allclose(jacobian, central, rtol=0, atol=1e-7 * np.abs(jacobian).max())


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="'rk5'"):
        aj.Splitting("rk5")
    with pytest.raises(ValueError, match="'euler'"):
        aj.Splitting("strang", free_flow="euler")
    with pytest.raises(ValueError, match="needs the exact free flow"):
        aj.Splitting("blanes-moan", free_flow="rotations")
    euler = aj.EulerState([0.0, 0.0, 0.1], [0.1, 0.5, 0.2])
    with pytest.raises(TypeError, match="QuaternionState, got EulerState"):
        aj.propagate(euler, TENSOR, dt=1.0, n_steps=2, solver=aj.Splitting())
    assert (aj.Splitting().order, aj.Splitting("yoshida").order, aj.Splitting("strang").order) == (4, 4, 2)


def test_first_try_without_the_exact_map(monkeypatch):
    """At top level the splitting runs first without ``exact``'s map (``WithinReach``), where the
    first step is within half the series' reach; a run that goes beyond it after all (here a
    torque spins the body up over tenfold) is flagged and repeated with the full program, whose
    result it then returns bit for bit. A run that stays within reach equals the full
    program's to rounding (the same arithmetic, compiled in another program: measured, equal
    rates and quaternions 1 ulp apart; the bound is 4 ulp)."""
    from attjax.solvers import _integrate, _splitting

    attempts = []
    loop = _integrate.LOOP

    def spy(*args, solver, **kwargs):
        out, failed = loop(*args, solver=solver, **kwargs)
        attempts.append((type(solver).__name__, None if failed is None else bool(failed)))
        return out, failed

    monkeypatch.setattr(_integrate, "LOOP", spy)
    axis = TENSOR.matrix @ np.array([0.3, 0.5, 0.8])  # spins up about all three axes

    def run():
        runs = {}
        for name, size in (("weak", 1e-9), ("strong", 1e-4)):
            torque = aj.ConstantTorque(body=size * axis / np.linalg.norm(axis))
            runs[name] = aj.propagate(
                TUMBLE, TENSOR, dt=100.0, n_steps=6, saveat=aj.SaveAt(every=3), torque=torque, solver=STRANG
            ).ys
        return runs

    tried = run()
    assert attempts == [("WithinReach", False), ("WithinReach", True), ("Splitting", None)]
    assert np.linalg.norm(tried["strong"].omega[-1]) > 10 * np.linalg.norm(TUMBLE.omega)
    attempts.clear()
    monkeypatch.setattr(_splitting.Splitting, "first_try", lambda self, *args: None)
    full = run()
    assert attempts == [("Splitting", None), ("Splitting", None)]
    np.testing.assert_array_equal(tried["strong"].omega, full["strong"].omega)
    np.testing.assert_array_equal(tried["strong"].q, full["strong"].q)
    eps = np.finfo(float).eps
    rate = np.abs(full["weak"].omega).max()
    np.testing.assert_allclose(tried["weak"].omega, full["weak"].omega, rtol=0, atol=4 * eps * rate)
    np.testing.assert_allclose(tried["weak"].q, full["weak"].q, rtol=0, atol=4 * eps)
