"""External torques: circular-orbit geometry, gravity gradient against its physics (pitch
libration, Jacobi integral, equilibria), the three representations, constant torques,
functions of one's own, sums, gradients, batches, diffrax interoperability and bad input."""

import functools

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.special import ellipk
from test_tensor import rotation

import attjax as aj
from attjax.base._compile import carry_layout
from attjax.dynamics._state import to_rows
from attjax.solvers._solvers import rk4_step
from conftest import as_state, cpu_only

MU = aj.EARTH_MU
ORBIT = aj.CircularOrbit(7.0e6)  # 5828.5 s
N = float(ORBIT.mean_motion)
PITCH_BODY = aj.Inertia(0.9, 1.0, 0.5)  # roll, pitch, yaw moments: the torques notes' case
TENSOR = aj.InertiaTensor(
    rotation([0.3, -0.2, 0.5]).T @ np.diag([0.9, 1.0, 0.5]) @ rotation([0.3, -0.2, 0.5])
)
TUMBLE = as_state(
    [0.002, -0.001, 0.0015], np.array([0.1, 0.2, -0.3, 0.9]) / np.linalg.norm([0.1, 0.2, -0.3, 0.9])
)
INCLINED = aj.CircularOrbit(7.0e6, inclination=0.5, raan=0.3, arg_lat0=0.1)


def orbit_aligned(A_BO, orbit=ORBIT, rate=None):
    """A state whose attitude is ``A_BO`` relative to the orbit frame at ``t = 0``, at rest in
    that frame (``omega = A_BO (0, -n, 0)``: the orbit frame turns at ``n`` about ``-o2``)."""
    A = np.asarray(A_BO) @ np.asarray(orbit.frame(0.0))
    omega = np.asarray(A_BO) @ np.array([0.0, -float(orbit.mean_motion), 0.0]) if rate is None else rate
    return as_state(omega, aj.matrix_to_quaternion(A))


def relative_attitude(t, traj, orbit=ORBIT):
    return np.asarray(aj.attitude_matrix(traj)) @ np.swapaxes(np.asarray(orbit.frame(t)), -1, -2)


# --- orbit geometry ------------------------------------------------------------------
def test_circular_orbit_geometry():
    t = jnp.linspace(0.0, 6000.0, 7)
    r, h = INCLINED.radial(t), INCLINED.normal()
    np.testing.assert_allclose(jnp.linalg.norm(r, axis=-1), 1.0, atol=1e-15)
    np.testing.assert_allclose(r @ h, 0.0, atol=1e-15)
    # the velocity is the derivative of the position (a check of the mean motion's use)
    velocity = jax.vmap(jax.jacfwd(INCLINED.position))(t)
    np.testing.assert_allclose(velocity, INCLINED.velocity(t), rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(
        jnp.linalg.norm(INCLINED.velocity(t), axis=-1), np.sqrt(MU / 7.0e6), rtol=1e-15
    )
    # the orbit frame is a rotation with rows (along-track, -normal, nadir)
    F = INCLINED.frame(t)
    np.testing.assert_allclose(F @ jnp.swapaxes(F, -1, -2), np.broadcast_to(np.eye(3), F.shape), atol=1e-15)
    np.testing.assert_allclose(jnp.linalg.det(F), 1.0, atol=1e-15)
    np.testing.assert_allclose(F[:, 2], -r, atol=1e-16)
    np.testing.assert_allclose(float(ORBIT.period), 2 * np.pi * np.sqrt(7.0e6**3 / MU), rtol=1e-15)


def test_gravity_gradient_is_the_point_mass_formula():
    """3 mu / |r|^5  r_B x (J r_B) from the position (torques notes), against the model."""
    t = 1234.5
    q = np.asarray(TUMBLE.q)
    A = np.asarray(aj.quaternion_to_matrix(q))
    for inertia in (PITCH_BODY, TENSOR):
        J = np.asarray(inertia.matrix)
        r_B = A @ np.asarray(INCLINED.position(t))
        expected = 3 * MU / np.linalg.norm(r_B) ** 5 * np.cross(r_B, J @ r_B)
        got = aj.GravityGradient(INCLINED)(t, TUMBLE, aj.Dynamics(inertia))
        np.testing.assert_allclose(got, expected, rtol=1e-13, atol=1e-30)


def test_gravity_gradient_derives_from_its_potential():
    """tau = -dV/dtheta for a small body rotation theta, A -> (I - [theta x]) A (the sense of
    dA/dt = -[omega x] A, so that the torque's work is tau . theta)."""
    gg, t, args = aj.GravityGradient(INCLINED), 500.0, aj.Dynamics(TENSOR)

    def potential(theta):
        # A((theta / 2, 1)) = I - [theta x] to first order
        q = aj.quaternion_multiply(
            jnp.concatenate([0.5 * theta, jnp.ones(1)]) / jnp.sqrt(1 + 0.25 * theta @ theta), TUMBLE.q
        )
        return gg.potential(t, aj.QuaternionState(TUMBLE.omega, q), args)

    np.testing.assert_allclose(
        -jax.grad(potential)(jnp.zeros(3)), gg(t, TUMBLE, args), rtol=1e-12, atol=1e-30
    )


# --- gravity-gradient physics --------------------------------------------------------
def pitch_period(theta0, dt=5.0, n_steps=4000):
    c, s = np.cos(theta0), np.sin(theta0)
    state = orbit_aligned([[c, 0, -s], [0, 1, 0], [s, 0, c]])  # pitch theta0 about o2
    solution = aj.propagate(state, PITCH_BODY, dt=dt, n_steps=n_steps, torque=aj.GravityGradient(ORBIT))
    t, traj = solution.ts, solution.ys
    t = np.asarray(t)
    pitch = np.arcsin(-relative_attitude(t, traj)[:, 0, 2])  # the 3-2-1 pitch angle
    crossings = []
    for i in np.flatnonzero(np.signbit(pitch[1:]) != np.signbit(pitch[:-1])):
        if 1 <= i < len(t) - 2:  # the cubic through four samples: O(dt^4) in the time
            coefficients = np.polyfit(t[i - 1 : i + 3] - t[i], pitch[i - 1 : i + 3], 3)
            roots = np.roots(coefficients)
            roots = roots[np.isreal(roots)].real
            crossings.append(t[i] + roots[(roots >= 0) & (roots <= dt)][0])
    return 2 * np.mean(np.diff(crossings))


def test_pitch_libration_has_the_linear_frequency_at_small_amplitude():
    omega_p = N * np.sqrt(3 * (0.9 - 0.5) / 1.0)  # n sqrt(3 (Ix - Iz) / Iy)
    period = pitch_period(0.01)
    # the amplitude lengthens the period by theta_max^2 / 4 = 2.5e-5
    assert abs(period * omega_p / (2 * np.pi) - 1) < 1e-4


def test_pitch_libration_period_at_large_amplitude_is_elliptic():
    theta0 = 0.3
    omega_p = N * np.sqrt(3 * (0.9 - 0.5) / 1.0)
    exact = 4 * ellipk(np.sin(theta0) ** 2) / omega_p  # the pendulum in 2 theta
    # measured 1.1e-11: RK4 at 5 s and the cubic crossings are both far below 1e-8
    assert abs(pitch_period(theta0) / exact - 1) < 1e-8


def test_jacobi_integral_drifts_only_at_rk4_order():
    horizon = 20 * float(ORBIT.period)
    dts = np.array([40.0, 20.0, 10.0])
    slopes, worst = [], []
    for dt in dts:
        n_steps = round(horizon / dt)
        solution = aj.propagate(TUMBLE, TENSOR, dt=dt, n_steps=n_steps, torque=aj.GravityGradient(ORBIT))
        t, traj = solution.ts, solution.ys
        E = np.asarray(aj.jacobi_integral(traj, TENSOR, ORBIT, t))
        worst.append(np.abs(E / E[0] - 1).max())
        slopes.append(np.polyfit(np.asarray(t), E - E[0], 1)[0])  # the secular drift rate
    order = np.polyfit(np.log(dts), np.log(worst), 1)[0]
    secular_order = np.polyfit(np.log(dts), np.log(np.abs(slopes)), 1)[0]
    # RK4's global order is 4; on this near-linear libration its energy error is O(h^5)
    # (|R(i w h)|^2 = 1 - (w h)^6 / 72): measured 4.84 and 4.89
    assert 3.8 < order < 5.2, order
    assert 3.8 < secular_order < 5.2, secular_order
    assert worst[-1] < 1e-8


def equilibrium_excursion(inertia, orbits=10):
    A_BO = rotation([1e-3, -1e-3, 1e-3])  # a small error from the orbit frame
    horizon = orbits * float(ORBIT.period)
    solution = aj.propagate(
        orbit_aligned(A_BO),
        inertia,
        dt=10.0,
        n_steps=round(horizon / 10),
        saveat=aj.SaveAt(every=10),
        torque=aj.GravityGradient(ORBIT),
    )
    t, traj = solution.ts, solution.ys
    R = relative_attitude(np.asarray(t), traj)
    return np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)).max()


def test_stable_gravity_gradient_equilibrium_stays():
    # Iy > Ix > Iz: largest moment about the orbit normal, smallest along nadir
    assert equilibrium_excursion(PITCH_BODY) < 3 * np.sqrt(3) * 1e-3


def test_unstable_gravity_gradient_equilibrium_is_left():
    # the smallest moment about the orbit normal
    assert equilibrium_excursion(aj.Inertia(1.0, 0.5, 0.9)) > 0.5


def test_three_representations_agree_under_gravity_gradient():
    kw = dict(dt=1.0, n_steps=6000, saveat=aj.SaveAt(every=1000), torque=aj.GravityGradient(INCLINED))
    quaternion = aj.propagate(TUMBLE, TENSOR, **kw).ys
    euler = aj.propagate(aj.to_euler(TUMBLE), TENSOR, **kw).ys
    andoyer = aj.propagate(aj.to_andoyer(TUMBLE, TENSOR), TENSOR, **kw).ys
    A = aj.attitude_matrix(quaternion)
    # three integrations of one motion at dt = 1 s over 6000 s, each with RK4's own truncation
    # in its own variables: measured 5.0e-12 and 1.1e-12 apart in A, 5.8e-15 and 7.5e-16 rad/s
    # in omega; bounded at 10x the larger
    for other in (euler, aj.to_quaternion(andoyer, TENSOR)):
        np.testing.assert_allclose(aj.attitude_matrix(other), A, rtol=0, atol=5e-11)
        np.testing.assert_allclose(other.omega, quaternion.omega, rtol=0, atol=6e-14)


def test_andoyer_hamiltonian_and_momentum_routes_agree():
    """Gravity gradient through its potential in the Hamiltonian, and the same torque as a
    plain function (no potential: the generalised equations through the momentum)."""
    gg = aj.GravityGradient(INCLINED)
    a0 = aj.to_andoyer(TUMBLE, PITCH_BODY)
    kw = dict(dt=2.0, n_steps=600, saveat=aj.SaveAt(every=600))
    hamiltonian = aj.propagate(a0, PITCH_BODY, torque=gg, **kw).ys
    momentum = aj.propagate(a0, PITCH_BODY, torque=lambda t, s, args: gg(t, s, args), **kw).ys
    for f in ("G", "L", "H", "g", "l", "h"):
        np.testing.assert_allclose(getattr(momentum, f), getattr(hamiltonian, f), rtol=0, atol=1e-13)
    # G is not conserved under the torque
    assert abs(float(hamiltonian.G[-1] / a0.G - 1)) > 1e-6


# --- constant torques, functions of one's own, sums ----------------------------------
def test_constant_inertial_torque_adds_momentum_linearly():
    tau = np.array([1e-6, -2e-6, 5e-7])

    def deviation(dt):
        solution = aj.propagate(
            TUMBLE,
            TENSOR,
            dt=dt,
            n_steps=round(3000 / dt),
            saveat=aj.SaveAt(every=round(500 / dt)),
            torque=aj.ConstantTorque(inertial=tau),
        )
        t, traj = solution.ts, solution.ys
        G = aj.angular_momentum_inertial(traj, TENSOR)
        return np.abs(G - (G[0] + np.asarray(t)[:, None] * tau)).max() / np.linalg.norm(G[0])

    # G_I' = tau_N exactly: what is left is RK4's error, shrinking as dt^4 (measured 1.9e-10 at 1 s)
    coarse, fine = deviation(1.0), deviation(0.5)
    assert coarse / fine > 2**3.7, (coarse, fine)


def test_torque_history_converges_at_order_4_to_dop853_on_its_spline():
    """A sampled torque (31 samples over 600 s) on a tensor body: RK4 on the not-a-knot spline
    converges at order 4 to DOP853 on scipy's not-a-knot spline of the same samples, and a
    batch of histories equals single runs."""
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline

    J = np.array([[0.030, 0.002, -0.001], [0.002, 0.025, 0.0015], [-0.001, 0.0015, 0.012]])  # a CubeSat
    cubesat = aj.InertiaTensor(jnp.asarray(J))
    tk = np.linspace(0.0, 600.0, 31)
    tau = np.stack([2e-6 * np.sin(tk / 60), 1e-6 * np.cos(tk / 90), 5e-7 * tk / 600], -1)
    spline = CubicSpline(tk, tau)  # not-a-knot by default

    def f(t, w):
        return np.linalg.solve(J, spline(t) - np.cross(w, J @ w))

    samples = np.arange(0.0, 601.0, 60.0)
    w0 = np.array([0.004, -0.006, 0.008])
    ref = solve_ivp(f, (0, 600), w0, method="DOP853", t_eval=samples, rtol=1e-13, atol=1e-16).y.T
    state = as_state(np.stack([w0, w0]), np.tile([0.0, 0, 0, 1], (2, 1)))
    history = aj.TorqueHistory(tk, np.stack([tau, 2 * tau]))
    errors = []
    for dt in (4.0, 2.0, 1.0):
        traj = aj.propagate(
            state, cubesat, dt=dt, n_steps=int(600 / dt), saveat=aj.SaveAt(every=int(60 / dt)), torque=history
        ).ys
        errors.append(np.abs(np.asarray(traj.omega[0]) - ref).max())
    order = np.log2(np.array(errors[:-1]) / errors[1:])
    assert np.all(order > 3.7) and errors[-1] < 1e-10, errors  # measured 1.1e-8, 6.4e-10, 4.6e-11
    double = aj.propagate(
        as_state(w0, [0.0, 0, 0, 1]),
        cubesat,
        dt=1.0,
        n_steps=600,
        saveat=aj.SaveAt(every=60),
        torque=aj.TorqueHistory(tk, 2 * tau),
    ).ys
    np.testing.assert_allclose(traj.omega[1], double.omega, rtol=0, atol=1e-15)


def test_constant_body_torque_on_a_sphere_is_uniform_acceleration():
    tau = np.array([1e-4, 0.0, -2e-4])
    n = 100
    solution = aj.propagate(
        TUMBLE,
        aj.Inertia(2.0, 2.0, 2.0),
        dt=1.0,
        n_steps=n,
        saveat=aj.SaveAt(every=50),
        torque=aj.ConstantTorque(body=tau),
    )
    t, traj = solution.ts, solution.ys
    # omega' = tau / I exactly (a sphere has no omega x J omega): RK4 is exact, up to the
    # rounding of n additions
    expected = TUMBLE.omega + np.asarray(t)[:, None] * tau / 2.0
    np.testing.assert_allclose(traj.omega, expected, rtol=0, atol=n * 2.3e-16 * np.abs(expected).max())


def test_functions_of_ones_own_match_the_built_ins_and_add():
    gg, ct = aj.GravityGradient(INCLINED), aj.ConstantTorque(body=[1e-7, 0.0, 0.0], inertial=[0.0, 1e-7, 0.0])
    kw = dict(dt=1.0, n_steps=600, saveat=aj.SaveAt(every=600))

    def my_gravity_gradient(t, state, args):
        """The notes' formula, written by a user for one body."""
        r_B = aj.quaternion_to_matrix(state.q) @ INCLINED.position(t)
        J = args.inertia.matrix
        return 3 * MU / jnp.linalg.norm(r_B) ** 5 * jnp.cross(r_B, J @ r_B)

    built_in = aj.propagate(TUMBLE, TENSOR, torque=gg + ct, **kw).ys
    as_list = aj.propagate(TUMBLE, TENSOR, torque=[my_gravity_gradient, ct], **kw).ys
    np.testing.assert_allclose(as_list.omega, built_in.omega, rtol=0, atol=1e-16)
    np.testing.assert_allclose(as_list.q, built_in.q, rtol=0, atol=1e-13)
    # the right-hand side adds the torques too
    d = aj.quaternion_rhs(TUMBLE, TENSOR, t=3.0, torque=[gg, ct])
    tau = gg(3.0, TUMBLE, aj.Dynamics(TENSOR)) + ct(3.0, TUMBLE, None)
    J = np.asarray(TENSOR.matrix)
    w = np.asarray(TUMBLE.omega)
    np.testing.assert_allclose(d.omega, np.linalg.solve(J, tau - np.cross(w, J @ w)), rtol=1e-12)


def test_a_dynamics_keeps_its_functions_static_and_traces_its_arrays():
    """Plain functions (a torque, a rotor momentum h(t)) are part of the compiled program; the
    models' arrays are its leaves, so that jit, vmap and grad see them."""

    def spin_up(t):
        return jnp.array([0.0, 0.0, 1e-3]) * t

    def drag(t, state, args):
        return -1e-4 * state.omega

    ct = aj.ConstantTorque(body=[1e-7, 0.0, 0.0])
    dynamics = aj.Dynamics(TENSOR, torque=[drag, ct], rotor_momentum=spin_up)
    leaves, treedef = jax.tree_util.tree_flatten(dynamics)
    n_inertia = len(jax.tree_util.tree_leaves(TENSOR))
    assert len(leaves) == n_inertia + len(jax.tree_util.tree_leaves(ct))  # no function among them
    rebuilt = jax.tree_util.tree_unflatten(treedef, leaves)
    assert rebuilt.rotor_momentum is spin_up and rebuilt.torque.terms[0] is drag
    assert rebuilt.torque.terms[1].body is leaves[n_inertia]
    # the treedef compares the functions by identity: another function is another program
    other = aj.Dynamics(TENSOR, torque=[drag, ct], rotor_momentum=lambda t: spin_up(t))
    assert jax.tree_util.tree_structure(other) != treedef
    # a Dynamics crosses jit and grad as an argument: d(omega_x')/d(tau_x) is (J^-1)_xx
    rate = jax.jit(lambda d: aj.quaternion_rhs(TUMBLE, d, t=2.0).omega)
    np.testing.assert_allclose(rate(dynamics), aj.quaternion_rhs(TUMBLE, dynamics, t=2.0).omega, rtol=1e-15)
    cotangent = jax.grad(lambda d: rate(d)[0])(dynamics)
    assert cotangent.rotor_momentum is spin_up
    J_inv = np.linalg.inv(np.asarray(TENSOR.matrix))
    np.testing.assert_allclose(cotangent.torque.terms[1].body, J_inv[0], rtol=1e-12)


def _damped_final(coefficient):
    """A torque of one's own with a traced parameter: a functools.partial is a pytree."""

    def damping(c, t, state, args):
        return -c * state.omega

    traj = aj.propagate(
        TUMBLE,
        PITCH_BODY,
        dt=1.0,
        n_steps=200,
        saveat=aj.SaveAt(every=200),
        torque=functools.partial(damping, coefficient),
    ).ys
    return traj.omega[-1]


def test_gradient_through_a_torque_parameter():
    c = jnp.asarray(1e-3)
    jac = jax.jacfwd(_damped_final)(c)
    h = 1e-7
    fd = (_damped_final(c + h) - _damped_final(c - h)) / (2 * h)
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-12)


def _final_for_radius(radius):
    orbit = aj.CircularOrbit(radius, inclination=0.5, raan=0.3, arg_lat0=0.1)
    traj = aj.propagate(
        TUMBLE, TENSOR, dt=2.0, n_steps=500, saveat=aj.SaveAt(every=500), torque=aj.GravityGradient(orbit)
    ).ys
    return jnp.concatenate([traj.omega[-1], traj.q[-1]])


def test_gradient_in_orbit_radius_matches_central_differences():
    radius = jnp.asarray(7.0e6)
    jac = jax.jacfwd(_final_for_radius)(radius)
    h = 1.0  # m: truncation h^2 |f'''| ~1e-10 relative; rounding eps |f| / h ~1e-16 absolute
    fd = (_final_for_radius(radius + h) - _final_for_radius(radius - h)) / (2 * h)
    # measured: 2.6e-7 relative at most (the smallest component, 1.3e-11, carries the rounding)
    np.testing.assert_allclose(jac, fd, rtol=3e-6, atol=1e-17)
    assert np.abs(jac).max() > 0


def test_batched_orbits_equal_single_runs():
    radii = np.array([6.8e6, 7.0e6, 7.5e6])
    orbits = aj.CircularOrbit(radii, inclination=0.5, raan=0.3, arg_lat0=0.1)
    kw = dict(dt=2.0, n_steps=500, saveat=aj.SaveAt(every=500))
    batch = aj.propagate(TUMBLE, TENSOR, torque=aj.GravityGradient(orbits), **kw).ys
    assert batch.omega.shape == (3, 2, 3)
    mapped = jax.jit(jax.vmap(_final_for_radius))(jnp.asarray(radii))  # the caller's jit and vmap
    for i, radius in enumerate(radii):
        single = _final_for_radius(radius)
        np.testing.assert_allclose(batch.omega[i, -1], single[:3], rtol=0, atol=1e-16)
        np.testing.assert_allclose(batch.q[i, -1], single[3:], rtol=0, atol=1e-14)
        np.testing.assert_allclose(mapped[i], single, rtol=0, atol=1e-14)


# --- the loop's carry ----------------------------------------------------------------
@cpu_only
@pytest.mark.parametrize("dtype", [jnp.float64, jnp.float32])
def test_the_loop_carries_the_state_in_complex_pairs_exactly(dtype):
    """On a CPU the loop carries the rates as a complex pair and a real, the quaternion as two
    (attjax.base._compile.carry_layout): the storage is exact, and the run equals step-by-step RK4
    on the vector field with no such layout, to rounding."""
    rng = np.random.default_rng(3)
    q = rng.normal(size=(5, 4))
    unit = jnp.asarray(q / np.linalg.norm(q, axis=1, keepdims=True), dtype)
    y = to_rows(aj.QuaternionState(jnp.asarray(rng.normal(size=(5, 3)), dtype), unit), (5,), 5)
    pack, unpack = carry_layout(y)
    packed = pack(y)
    complex_dtype = jnp.complex128 if dtype == jnp.float64 else jnp.complex64
    assert [x.dtype for f in packed for x in f] == [complex_dtype, dtype, complex_dtype, complex_dtype]
    for a, b in zip(jax.tree_util.tree_leaves(unpack(packed)), jax.tree_util.tree_leaves(y), strict=True):
        assert a.dtype == dtype and (a == b).all()
    pack, unpack = carry_layout((jnp.zeros(3), jnp.zeros(2)))  # leaves that differ: carried as they are
    assert pack((1.0, 2.0)) == (1.0, 2.0)

    args = aj.Dynamics(
        TENSOR, torque=aj.GravityGradient(INCLINED), rotor_momentum=jnp.array([0.0, 0.0, 1e-3])
    )
    args = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), args)
    state = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), TUMBLE)
    dt, n = 20.0, 30
    traj = aj.propagate(state, args.inertia, dt=dt, n_steps=n, saveat=aj.SaveAt(every=n), torque=args.torque,
                           rotor_momentum=args.rotor_momentum).ys  # fmt: skip
    field = aj.vector_field(aj.QuaternionState)
    step = jax.jit(lambda t, y: rk4_step(field, t, y, jnp.asarray(dt, dtype), args))
    for i in range(n):
        state = step(jnp.asarray(i * dt, dtype), state)
    eps = float(jnp.finfo(dtype).eps)
    np.testing.assert_allclose(traj.q[-1], state.q, rtol=0, atol=4 * n * eps)
    np.testing.assert_allclose(traj.omega[-1], state.omega, rtol=0, atol=4 * n * eps * 3e-3)


# --- diffrax -------------------------------------------------------------------------
def test_vector_field_under_diffrax_matches_rk4():
    args = aj.Dynamics(
        TENSOR, torque=aj.GravityGradient(INCLINED), rotor_momentum=jnp.array([0.0, 0.0, 1e-3])
    )
    ts = jnp.linspace(0.0, 3000.0, 4)
    solution = diffrax.diffeqsolve(
        diffrax.ODETerm(aj.vector_field(aj.QuaternionState)),
        diffrax.Dopri8(),
        0.0,
        3000.0,
        10.0,
        TUMBLE,
        args=args,
        saveat=diffrax.SaveAt(ts=ts),
        max_steps=10_000,
        stepsize_controller=diffrax.PIDController(rtol=1e-13, atol=1e-15),
    )
    errors = []
    for dt in (20.0, 10.0):  # RK4's error (1e-8, 1e-9) far above Dopri8's at rtol 1e-13 (2e-12)
        run = aj.propagate(
            TUMBLE,
            args.inertia,
            dt=dt,
            n_steps=round(3000 / dt),
            saveat=aj.SaveAt(every=round(1000 / dt)),
            torque=args.torque,
            rotor_momentum=args.rotor_momentum,
        )
        t, traj = run.ts, run.ys
        np.testing.assert_allclose(t, ts)
        errors.append(np.abs(solution.ys.q - traj.q).max())
    # RK4 converges to diffrax's Dopri8 solution of the same vector field at order 4
    assert errors[0] / errors[1] > 2**3.7, errors


def test_vector_field_of_each_representation_is_its_rhs():
    args = aj.Dynamics(PITCH_BODY, torque=aj.GravityGradient(INCLINED))
    d = aj.vector_field(aj.EulerState)(5.0, aj.to_euler(TUMBLE), args)
    np.testing.assert_allclose(d.omega, aj.quaternion_rhs(TUMBLE, args, t=5.0).omega, rtol=1e-13)
    a = aj.to_andoyer(TUMBLE, PITCH_BODY)
    da = aj.vector_field(aj.AndoyerState)(5.0, a, args)
    np.testing.assert_allclose(da.G, aj.andoyer_rhs(a, PITCH_BODY, t=5.0, torque=args.torque).G, rtol=1e-13)
    assert abs(float(da.G)) > 0


# --- float32, bad input --------------------------------------------------------------
def test_float32_with_gravity_gradient():
    orbit32 = aj.CircularOrbit(jnp.float32(7.0e6))
    s32 = aj.QuaternionState(jnp.asarray(TUMBLE.omega, jnp.float32), jnp.asarray(TUMBLE.q, jnp.float32))
    I32 = aj.Inertia(*(jnp.float32(x) for x in (0.9, 1.0, 0.5)))
    n = 1000
    traj32 = aj.propagate(
        s32, I32, dt=1.0, n_steps=n, saveat=aj.SaveAt(every=n), torque=aj.GravityGradient(orbit32)
    ).ys
    traj64 = aj.propagate(
        TUMBLE, PITCH_BODY, dt=1.0, n_steps=n, saveat=aj.SaveAt(every=n), torque=aj.GravityGradient(ORBIT)
    ).ys
    assert traj32.q.dtype == jnp.float32 and traj32.omega.dtype == jnp.float32
    eps32 = float(np.finfo(np.float32).eps)
    np.testing.assert_allclose(traj32.q, traj64.q, atol=n * eps32)
    np.testing.assert_allclose(traj32.omega, traj64.omega, atol=n * eps32 * 0.003)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: aj.CircularOrbit(-7.0e6), r"CircularOrbit.radius must be positive, got -7000000.0"),
        (lambda: aj.CircularOrbit(np.array([7e6, 0.0])), r"radius must be positive, got 0.0 at index \(1,\)"),
        (
            lambda: aj.CircularOrbit(7e6, inclination=np.nan),
            r"CircularOrbit.inclination must be finite, got nan",
        ),
        (lambda: aj.CircularOrbit(7e6, mu=0.0), r"CircularOrbit.mu must be positive"),
        (lambda: aj.CircularOrbit(1e3), r"at least the Earth's radius, 6378137 m, .* got 1000 m: inside"),
        (lambda: aj.CircularOrbit(np.array([7e6, 6e6])), r"Earth's radius.*got 6e\+06 m at index \(1,\)"),
        (lambda: aj.CircularOrbit(np.ones(2) * 7e6, raan=np.zeros(3)), r"batch shapes do not broadcast"),
        (lambda: aj.ConstantTorque(), r"needs body=... or inertial=..."),
        (lambda: aj.ConstantTorque(body=[1.0, 2.0]), r"ConstantTorque.body must have shape \(..., 3\)"),
        (lambda: aj.ConstantTorque(inertial=[1.0, np.inf, 0.0]), r"ConstantTorque.inertial must be finite"),
        (lambda: aj.TorqueHistory([0.0, 2.0, 1.0], np.zeros((3, 3))), r"t must increase, but t\[2\] = 1.0"),
        (lambda: aj.TorqueHistory([0.0, 1.0], np.zeros((3, 3))), r"values must have shape \(..., 2, 3\)"),
        (lambda: aj.TorqueHistory([0.0], np.zeros((1, 3))), r"at least 2 samples"),
        (lambda: aj.TorqueHistory([0.0, 1.0], [[0, 0, 0], [0, np.nan, 0]]), r"values must be finite"),
    ],
)
def test_bad_torque_models(make, message):
    with pytest.raises(ValueError, match=message):
        make()


@pytest.mark.bad_input
def test_torque_of_the_wrong_shape_is_named_at_trace_time():
    def wrong(t, state, args):
        return jnp.zeros(2)

    with pytest.raises(
        ValueError, match=r"torque wrong must return .* shape \(3,\) per body, got shape \(2,\)"
    ):
        aj.propagate(TUMBLE, PITCH_BODY, dt=1.0, n_steps=10, torque=wrong)
    with pytest.raises(TypeError, match="a torque must be callable"):
        aj.propagate(TUMBLE, PITCH_BODY, dt=1.0, n_steps=10, torque=[1.0, 2.0, 3.0])
    not_an_orbit = r"GravityGradient needs an orbit \(CircularOrbit, KeplerOrbit, .*got float"
    with pytest.raises(TypeError, match=not_an_orbit):
        aj.GravityGradient(7.0e6)


def test_t0_continues_a_time_dependent_run():
    """The torque sees t = t0 + i dt: a run split in two at t0 continues the whole one."""
    kw = dict(dt=2.0, saveat=aj.SaveAt(every=250), torque=aj.GravityGradient(INCLINED))
    solution = aj.propagate(TUMBLE, TENSOR, n_steps=500, **kw)
    t, whole = solution.ts, solution.ys
    middle = aj.QuaternionState(whole.omega[1], whole.q[1])
    solution = aj.propagate(middle, TENSOR, n_steps=250, t0=t[1], **kw)
    t2, second = solution.ts, solution.ys
    np.testing.assert_allclose(t2, t[1:], rtol=0, atol=0)
    np.testing.assert_allclose(second.omega[-1], whole.omega[-1], rtol=0, atol=1e-18)
    np.testing.assert_allclose(second.q[-1], whole.q[-1], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="t0 must be finite"):
        aj.propagate(TUMBLE, TENSOR, n_steps=500, t0=np.nan, **kw)
