"""RK4 propagation: convergence order, independent reference, invariants, batching, gradients."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import attjax as aj
import attjax.solvers._integrate
import conftest
from conftest import EPS32, SEED_IX, SEED_IZ, as_state, cpu_only, random_bodies, random_unit_quaternions

OMEGA0 = np.array([0.0246, 0.01, 0.003])  # the seed's rates with r0 != 0 (nutation)
Q0 = np.array([0.1, -0.2, 0.3, 0.9]) / np.linalg.norm([0.1, -0.2, 0.3, 0.9])


def reference_dop853(inertia, omega0, q0, t_eval):
    """Independent numpy right-hand side, scipy DOP853 at rtol 1e-13."""
    Ix, Iy, Iz = (float(x) for x in (inertia.Ix, inertia.Iy, inertia.Iz))

    def f(_, y):
        p, q, r, q1, q2, q3, q4 = y
        return [
            q * r * (Iy - Iz) / Ix,
            p * r * (Iz - Ix) / Iy,
            p * q * (Ix - Iy) / Iz,
            (p * q4 - q * q3 + r * q2) / 2,
            (q * q4 - r * q1 + p * q3) / 2,
            (r * q4 - p * q2 + q * q1) / 2,
            -(p * q1 + q * q2 + r * q3) / 2,
        ]

    sol = solve_ivp(
        f,
        (0, t_eval[-1]),
        np.concatenate([omega0, q0]),
        method="DOP853",
        t_eval=t_eval,
        rtol=1e-13,
        atol=1e-15,
    )
    return sol.y[:3].T, sol.y[3:].T


def final_state(state0, inertia, dt, T):
    n = round(T / dt)
    return aj.propagate(state0, inertia, dt=dt, n_steps=n, saveat=aj.SaveAt(every=n)).ys


def test_rk4_is_fourth_order(seed_asymmetric):
    T = 400.0
    omega_ref, q_ref = reference_dop853(seed_asymmetric, OMEGA0, Q0, np.array([0.0, T]))
    dts = np.array([4.0, 2.0, 1.0, 0.5])
    errors = []
    for dt in dts:
        s = final_state(as_state(OMEGA0, Q0), seed_asymmetric, dt, T)
        errors.append(max(np.abs(s.omega[-1] - omega_ref[-1]).max(), np.abs(s.q[-1] - q_ref[-1]).max()))
    slope = np.polyfit(np.log(dts), np.log(errors), 1)[0]
    # The errors (2.6e-7 ... 6e-11) sit far above the reference's 1e-13, so the fit sees
    # only RK4's truncation error, whose order is 4.
    assert abs(slope - 4) < 0.1, (slope, errors)


def test_matches_scipy_dop853_on_an_asymmetric_body(rng):
    inertia = aj.Inertia(1.0, 0.83, 0.41)
    omega0 = np.array([0.05, -0.02, 0.03])
    q0 = random_unit_quaternions(rng, 1)[0]
    solution = aj.propagate(
        as_state(omega0, q0), inertia, dt=0.05, n_steps=20_000, saveat=aj.SaveAt(every=1000)
    )
    t, traj = solution.ts, solution.ys
    omega_ref, q_ref = reference_dop853(inertia, omega0, q0, np.asarray(t))
    # RK4's global error on this body over 1000 s, measured against DOP853: 8.9e-12 (omega)
    # and 6.8e-10 (A) at dt = 0.2, shrinking 16x per halving of dt (order 4), hence
    # 3.4e-14 and 2.6e-12 at dt = 0.05; DOP853 at rtol 1e-13 lies below both.
    np.testing.assert_allclose(traj.omega, omega_ref, rtol=0, atol=1e-13)
    np.testing.assert_allclose(aj.quaternion_to_matrix(traj.q), aj.quaternion_to_matrix(q_ref), atol=1e-11)


@pytest.mark.parametrize("dt", [1.0, 0.5])
def test_energy_and_momentum_drift_is_rk4_truncation(seed_asymmetric, dt):
    traj = aj.propagate(
        as_state(OMEGA0, Q0),
        seed_asymmetric,
        dt=dt,
        n_steps=round(4000 / dt),
        saveat=aj.SaveAt(every=round(10 / dt)),
    ).ys
    T = aj.kinetic_energy(traj, seed_asymmetric)
    G_I = aj.angular_momentum_inertial(traj, seed_asymmetric)
    G_B = aj.angular_momentum_body(traj, seed_asymmetric)
    drift_T = np.abs(T / T[0] - 1).max()
    drift_G = np.abs(G_I - G_I[0]).max() / np.linalg.norm(G_I[0])
    drift_norm = np.abs(aj.quaternion_norm(traj) - 1).max()
    # |G_B| is conserved by Euler's equations alone; G_I also needs the attitude right.
    drift_GB = np.abs(np.linalg.norm(G_B, axis=-1) / np.linalg.norm(G_B[0]) - 1).max()
    # Measured at dt = 1: 2.4e-11 (T), 5.5e-10 (G_I), 1.8e-10 (|q|); each shrinks as dt^4.
    scale = (dt / 1.0) ** 4
    assert drift_T < 5e-11 * scale
    assert drift_GB < 5e-11 * scale
    assert drift_G < 1e-9 * scale
    assert drift_norm < 4e-10 * scale


def test_axisymmetric_energy_and_quaternion_component_conservation(seed_axisymmetric):
    """The seed's case: r0 = 0, so omega is constant and q3 stays put (seed: to 1e-15)."""
    traj = aj.propagate(
        as_state((0.0246, 0.01, 0.0), (0, 0, 0, 1.0)),
        seed_axisymmetric,
        dt=1.0,
        n_steps=2000,
        saveat=aj.SaveAt(every=10),
    ).ys
    assert np.abs(traj.q[:, 2]).max() < 1e-15
    np.testing.assert_allclose(
        traj.omega, np.broadcast_to([0.0246, 0.01, 0.0], traj.omega.shape), rtol=0, atol=1e-17
    )


def test_batch_equals_loop_of_single_runs(rng):
    n = 4
    inertia = random_bodies(rng, n)
    omega0 = rng.normal(scale=0.05, size=(n, 3))
    q0 = random_unit_quaternions(rng, n)
    batched = aj.propagate(as_state(omega0, q0), inertia, dt=1.0, n_steps=300, saveat=aj.SaveAt(every=100)).ys
    assert batched.q.shape == (n, 4, 4) and batched.omega.shape == (n, 4, 3)
    for i in range(n):
        body = aj.Inertia(inertia.Ix[i], inertia.Iy[i], inertia.Iz[i])
        single = aj.propagate(
            as_state(omega0[i], q0[i]), body, dt=1.0, n_steps=300, saveat=aj.SaveAt(every=100)
        ).ys
        # Same arithmetic; only vectorisation (FMA contraction) may differ: rounding level.
        np.testing.assert_allclose(batched.q[i], single.q, rtol=0, atol=1e-14)
        np.testing.assert_allclose(batched.omega[i], single.omega, rtol=0, atol=1e-16)


def test_state_and_inertia_batches_broadcast():
    omega0 = np.array([[0.0246, 0.01, 0.003], [0.01, 0.02, -0.01]])[:, None, :]  # (2, 1, 3)
    inertia = aj.Inertia(SEED_IX, np.array([0.8, 0.9, 1.0]) * SEED_IX, SEED_IZ)  # (3,)
    solution = aj.propagate(
        as_state(omega0, (0, 0, 0, 1.0)), inertia, dt=2.0, n_steps=10, saveat=aj.SaveAt(every=5)
    )
    t, traj = solution.ts, solution.ys
    assert traj.omega.shape == (2, 3, 3, 3) and traj.q.shape == (2, 3, 3, 4)
    assert t.shape == (3,)
    np.testing.assert_allclose(t, [0.0, 10.0, 20.0])
    one = aj.propagate(
        as_state(omega0[1, 0], (0, 0, 0, 1.0)),
        aj.Inertia(SEED_IX, 0.9 * SEED_IX, SEED_IZ),
        dt=2.0,
        n_steps=10,
        saveat=aj.SaveAt(every=5),
    ).ys
    np.testing.assert_allclose(traj.q[1, 1], one.q, rtol=0, atol=1e-15)


def _final_rate(ratios, omega0):
    inertia = aj.Inertia(1.0, ratios[0], ratios[1])
    traj = aj.propagate(
        aj.QuaternionState(omega0, jnp.array([0.0, 0, 0, 1])),
        inertia,
        dt=1.0,
        n_steps=200,
        saveat=aj.SaveAt(every=200),
    ).ys
    return jnp.concatenate([traj.omega[-1], traj.q[-1]])


def test_gradient_in_inertia_ratios_matches_finite_differences():
    ratios = jnp.array([0.95, 0.10307 / 0.39499])
    omega0 = jnp.array(OMEGA0)
    jac_rev = jax.jacrev(_final_rate)(ratios, omega0)
    jac_fwd = jax.jacfwd(_final_rate)(ratios, omega0)
    h = 1e-6
    fd = np.stack(
        [
            (_final_rate(ratios + h * e, omega0) - _final_rate(ratios - h * e, omega0)) / (2 * h)
            for e in np.eye(2)
        ],
        axis=-1,
    )
    np.testing.assert_allclose(jac_rev, jac_fwd, rtol=1e-12, atol=1e-16)
    # Central differences: truncation ~h^2 |f'''| ~ 1e-12, rounding ~eps/h ~ 1e-10 (relative).
    np.testing.assert_allclose(jac_rev, fd, rtol=1e-6, atol=1e-9)


def test_gradient_in_initial_state_matches_finite_differences():
    ratios = jnp.array([0.95, 0.26])
    omega0 = jnp.array(OMEGA0)
    jac = jax.jacfwd(_final_rate, argnums=1)(ratios, omega0)
    h = 1e-7
    fd = np.stack(
        [
            (_final_rate(ratios, omega0 + h * e) - _final_rate(ratios, omega0 - h * e)) / (2 * h)
            for e in np.eye(3)
        ],
        axis=-1,
    )
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-7)


def test_propagate_works_under_jit_and_vmap():
    f = jax.jit(jax.vmap(lambda r: _final_rate(jnp.array([r, 0.26]), jnp.array(OMEGA0))))
    out = f(jnp.array([0.9, 0.95]))
    np.testing.assert_allclose(out[1], _final_rate(jnp.array([0.95, 0.26]), jnp.array(OMEGA0)), atol=1e-15)


def test_float32_keeps_its_dtype_and_accuracy(seed_asymmetric):
    s32 = aj.QuaternionState(jnp.asarray(OMEGA0, jnp.float32), jnp.asarray(Q0, jnp.float32))
    I32 = aj.Inertia(*(jnp.float32(x) for x in (seed_asymmetric.Ix, seed_asymmetric.Iy, seed_asymmetric.Iz)))
    n = 1000
    solution = aj.propagate(s32, I32, dt=1.0, n_steps=n, saveat=aj.SaveAt(every=100))
    t, traj32 = solution.ts, solution.ys
    assert traj32.q.dtype == jnp.float32 and traj32.omega.dtype == jnp.float32 and t.dtype == jnp.float32
    traj64 = aj.propagate(
        as_state(OMEGA0, Q0), seed_asymmetric, dt=1.0, n_steps=n, saveat=aj.SaveAt(every=100)
    ).ys
    assert traj64.q.dtype == jnp.float64
    # Rounding accumulates at most linearly: n steps * eps32 (the truncation error, 1e-9, is smaller).
    np.testing.assert_allclose(traj32.q, traj64.q, rtol=0, atol=n * EPS32)
    np.testing.assert_allclose(traj32.omega, traj64.omega, rtol=0, atol=n * EPS32 * np.abs(OMEGA0).max())


def test_save_every_and_time_axis(seed_asymmetric):
    solution = aj.propagate(
        as_state(OMEGA0, Q0), seed_asymmetric, dt=0.5, n_steps=7, saveat=aj.SaveAt(every=3)
    )
    t, traj = solution.ts, solution.ys
    assert t.shape == (3,) and traj.q.shape == (3, 4)
    np.testing.assert_allclose(t, [0.0, 1.5, 3.0])
    every = aj.propagate(
        as_state(OMEGA0, Q0), seed_asymmetric, dt=0.5, n_steps=6, saveat=aj.SaveAt(every=1)
    ).ys
    np.testing.assert_allclose(traj.q, every.q[::3], rtol=0, atol=1e-16)
    np.testing.assert_array_equal(traj.q[0], Q0)


UNEVEN = np.array([0.0, 1.3, 14.3, 44.3, 61.3, 74.3, 300.3, 301.0])  # gaps of 13 to 226 s


def test_time_blocks_cover_the_intervals_in_steps_of_at_most_dt(rng):
    times = np.cumsum(np.r_[0.0, rng.choice([1.0, 13.0, 17.0, 30.0, 400.0], 50)]) + 0.25
    for dt in (0.3, 1.0, 7.0, 1e3):
        every, starts, ends, index = attjax.solvers._integrate.time_blocks(times, dt)
        np.testing.assert_array_equal(ends[index[1:] - 1], times[1:])  # each sample ends a block
        np.testing.assert_array_equal(starts[1:], ends[:-1])  # the blocks join up
        assert starts[0] == times[0] and index[0] == 0
        assert ((ends - starts) / every <= dt * (1 + 1e-12)).all()
        # no more blocks than needed: one fewer would take steps over dt
        assert (np.diff(times) > (np.diff(index) - 1) * every * dt).all()


@pytest.mark.parametrize("torqued", [False, True])
def test_times_on_a_uniform_grid_equal_the_uniform_run(torqued):
    """Whole-second samples: the same steps at the same times, so the same numbers."""
    kw = dict(torque=aj.GravityGradient(aj.CircularOrbit(7.0e6, 0.9, 0.4, 0.2))) if torqued else {}
    state = as_state(np.stack([OMEGA0, -OMEGA0]), Q0)
    inertia = aj.Inertia(1.0, 0.95, 0.26)
    solution = aj.propagate(state, inertia, dt=1.0, n_steps=60, saveat=aj.SaveAt(every=6), **kw)
    t, uniform = solution.ts, solution.ys
    solution = aj.propagate(state, inertia, dt=1.0, saveat=aj.SaveAt(times=np.arange(11) * 6.0), **kw)
    t_given, given = solution.ts, solution.ys
    np.testing.assert_array_equal(t_given, t)
    np.testing.assert_array_equal(given.omega, uniform.omega)
    np.testing.assert_array_equal(given.q, uniform.q)


def test_counts_within_a_bucket_share_one_program_and_padding_changes_nothing():
    """At top level the blocks of steps between samples are padded to a bucket with blocks
    after the last sample that take no steps, and their samples are cut off: 18 and 20 samples
    (17 and 19 blocks, both padded to 20) run one compiled program, given as times or as
    ``n_steps``, and give the unpadded run's numbers bit for bit."""
    state, inertia = as_state(np.stack([OMEGA0, -OMEGA0]), Q0), aj.Inertia(1.0, 0.95, 0.26)
    unpadded = aj.propagate(state, inertia, dt=1.0, n_steps=120, saveat=aj.SaveAt(every=6)).ys  # 20 blocks
    loop = attjax.solvers._integrate.LOOP._tuned
    for given in ("times", "n_steps"):
        before = loop._cache_size()
        for n in (18, 20):
            uniform = dict(n_steps=6 * (n - 1), saveat=aj.SaveAt(every=6))
            kw = dict(saveat=aj.SaveAt(times=np.arange(n) * 6.0)) if given == "times" else uniform
            solution = aj.propagate(state, inertia, dt=1.0, **kw)
            t, run = solution.ts, solution.ys
            np.testing.assert_array_equal(t, np.arange(n) * 6.0)
            np.testing.assert_array_equal(run.omega, unpadded.omega[:, :n])
            np.testing.assert_array_equal(run.q, unpadded.q[:, :n])
        assert loop._cache_size() == before + 1, given


def test_uneven_times_converge_at_order_four_to_dop853_with_torque_tensor_and_rotor():
    """A tensor gyrostat under gravity gradient sampled with gaps: the sample times enter the
    torque, so a time misplaced by any step would stall the convergence."""
    orbit = aj.CircularOrbit(7.0e6, 0.9, 0.4, 0.2)
    J = np.array([[1.0, 0.05, -0.02], [0.05, 0.9, 0.03], [-0.02, 0.03, 0.5]])
    h = np.array([0.0, 0.0, 0.002])
    state = as_state(OMEGA0, Q0)
    omega_ref, A_ref = conftest.dop853_reference(state, J, orbit, UNEVEN, rotor=h)
    dts, errors = np.array([4.0, 2.0, 1.0]), []
    kw = dict(saveat=aj.SaveAt(times=UNEVEN), torque=aj.GravityGradient(orbit), rotor_momentum=h)
    for dt in dts:
        solution = aj.propagate(state, aj.InertiaTensor(J), dt=dt, **kw)
        t, traj = solution.ts, solution.ys
        A = np.asarray(aj.attitude_matrix(traj))
        errors.append(max(np.abs(traj.omega - omega_ref).max(), np.abs(A - A_ref).max()))
    np.testing.assert_array_equal(t, UNEVEN)
    slope = np.polyfit(np.log(dts), np.log(errors), 1)[0]
    # measured 1.5e-7 ... 6.4e-10 in the attitude, far above the reference's 1e-14
    assert abs(slope - 4) < 0.2, (slope, errors)


def test_uneven_times_differentiate_like_the_uniform_run():
    """Reverse mode through the blocks of given times equals it through the uniform loop."""

    def loss(ratio, **kw):
        traj = aj.propagate(as_state(OMEGA0, Q0), aj.Inertia(1.0, ratio, 0.26), dt=1.0, **kw).ys
        return jnp.sum(traj.omega**2) + jnp.sum(traj.q[..., :3])

    uniform = jax.grad(lambda x: loss(x, n_steps=40, saveat=aj.SaveAt(every=4)))(0.95)
    given = jax.grad(lambda x: loss(x, saveat=aj.SaveAt(times=np.arange(11) * 4.0)))(0.95)
    np.testing.assert_allclose(given, uniform, rtol=1e-14)


def _reverse_mode(checkpoint, n_steps, save_every):
    """``jax.grad`` of a loss over the saved states in the two inertia ratios, jitted."""
    omega0, q0 = jnp.array([OMEGA0, -OMEGA0[::-1]]), jnp.array([Q0, [0.0, 0.0, 0.0, 1.0]])

    def loss(ratios):
        inertia = aj.Inertia(1.0, ratios[0], ratios[1])
        kw = dict(dt=1.0, n_steps=n_steps, saveat=aj.SaveAt(every=save_every), checkpoint=checkpoint)
        traj = aj.propagate(aj.QuaternionState(omega0, q0), inertia, **kw).ys
        return jnp.sum(traj.omega**2) + jnp.sum(traj.q[..., :3])

    return jax.jit(jax.grad(loss))


@cpu_only
def test_checkpointed_reverse_mode_equals_plain_in_sqrt_memory():
    """Checkpointing recomputes the same operations, so the gradients agree to rounding; what
    reverse mode stores grows like ``sqrt(n_steps)`` with it and like ``n_steps`` without."""
    ratios = jnp.array([0.95, 0.26])
    temp = {}
    for n_steps, save_every in ((300, 100), (1024, 1024), (4096, 4096)):
        grads = {}
        for checkpoint in (True, False):
            compiled = _reverse_mode(checkpoint, n_steps, save_every).lower(ratios).compile()
            temp[checkpoint, n_steps] = compiled.memory_analysis().temp_size_in_bytes
            if n_steps < 4096:
                grads[checkpoint] = compiled(ratios)
        if grads:
            np.testing.assert_allclose(grads[True], grads[False], rtol=1e-13)
    # measured: 27 and 51 KiB checkpointed, 642 and 2562 KiB plain
    assert temp[True, 4096] < 2.5 * temp[True, 1024]  # sqrt(4) = 2, plus the fixed part
    assert temp[False, 4096] > 3.5 * temp[False, 1024]  # 4
    assert temp[True, 4096] < temp[False, 4096] / 10
