"""The exact solution against RK4, DOP853, the closed forms, its own flow property, and FD gradients."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import attjax as aj
from conftest import EPS32, as_state, random_unit_quaternions

# Bodies in both regimes, unsorted moments, negative rate components.
MOMENTS = np.array(
    [
        (1.0, 0.8, 0.5),
        (0.5, 1.0, 0.8),
        (0.39499, 0.37524, 0.10307),
        (1.0, 1.2, 1.9),
        (0.7, 0.45, 1.0),
        (1.3, 1.0, 0.6),
    ]
)
RATES = np.array(
    [
        (0.02, -0.01, 0.015),
        (-0.01, 0.02, 0.01),
        (0.0246, 0.01, 0.0),
        (0.01, 0.01, -0.02),
        (-0.015, -0.02, 0.01),
        (0.001, -0.03, 0.02),
    ]
)


def bodies(rng):
    return as_state(RATES, random_unit_quaternions(rng, len(RATES))), aj.Inertia(*MOMENTS.T)


def regimes(state, inertia):
    moments = np.stack([inertia.Ix, inertia.Iy, inertia.Iz], -1)
    m = moments * np.asarray(state.omega)
    G2, twoE = (m * m).sum(-1), (m * np.asarray(state.omega)).sum(-1)
    return G2 > twoE * np.sort(moments, -1)[:, 1]


def test_both_regimes_are_covered(rng):
    major = regimes(*bodies(rng))
    assert major.any() and not major.all()


def test_matches_rk4_over_10000_seconds(rng):
    state, inertia = bodies(rng)
    solution = aj.propagate(state, inertia, dt=0.05, n_steps=200_000, saveat=aj.SaveAt(every=20_000))
    t, traj = solution.ts, solution.ys
    ex = aj.exact(state, inertia, t)
    # RK4 at dt = 0.05 s over 1e4 s: truncation ~5e-12 (x10 the 5e-13 measured over 1e3 s),
    # rounding of 2e5 steps below it; so a correct exact solution is within 1e-11.
    np.testing.assert_allclose(ex.omega, traj.omega, rtol=0, atol=1e-11 * np.abs(RATES).max())
    np.testing.assert_allclose(aj.attitude_matrix(ex), aj.attitude_matrix(traj), rtol=0, atol=1e-11)


def test_rates_match_dop853_over_1e5_seconds(rng):
    state, inertia = bodies(rng)
    t_eval = np.linspace(0, 1e5, 6)
    ex = aj.exact(state, inertia, t_eval)
    for i, ((Ix, Iy, Iz), w) in enumerate(zip(MOMENTS, RATES, strict=True)):

        def f(_, y, Ix=Ix, Iy=Iy, Iz=Iz):
            p, q, r = y
            return [q * r * (Iy - Iz) / Ix, p * r * (Iz - Ix) / Iy, p * q * (Ix - Iy) / Iz]

        sol = solve_ivp(f, (0, 1e5), w, method="DOP853", t_eval=t_eval, rtol=3e-14, atol=1e-18)
        # The design's bound, 1e-11 rad/s. At rtol 1e-13 DOP853 itself drifts by up to 2.4e-11
        # over 1e5 s (its gap to exact shrinks 3.2e-10 -> 2.4e-11 -> 6.3e-12 for rtol 1e-12,
        # 1e-13, 3e-14), so the reference runs at rtol 3e-14, near scipy's floor.
        np.testing.assert_allclose(ex.omega[i], sol.y.T, rtol=0, atol=1e-11)


def test_flow_property_holds_at_long_times(rng):
    """exact(exact(s0, t1), t2) = exact(s0, t1 + t2): accuracy at 1e5 s needs no reference."""
    state, inertia = bodies(rng)
    half = aj.exact(state, inertia, 5e4)
    again = aj.exact(aj.QuaternionState(half.omega, half.q), inertia, 5e4)
    full = aj.exact(state, inertia, 1e5)
    # Phases at 1e5 s are ~2e3 rad, so double-precision conditioning is ~2e3 eps ~ 5e-13.
    np.testing.assert_allclose(again.omega, full.omega, rtol=0, atol=1e-11 * np.abs(RATES).max())
    np.testing.assert_allclose(aj.attitude_matrix(again), aj.attitude_matrix(full), rtol=0, atol=1e-11)


def test_invariants_are_exact_at_1e9_seconds(rng):
    state, inertia = bodies(rng)
    ex = aj.exact(state, inertia, jnp.array([0.0, 1e9]))
    per_time = inertia.expand_dims(-1)
    T = aj.kinetic_energy(ex, per_time)
    G_I = aj.angular_momentum_inertial(ex, per_time)
    np.testing.assert_allclose(T[:, 1], T[:, 0], rtol=1e-13)
    np.testing.assert_allclose(np.linalg.norm(ex.q, axis=-1), 1, rtol=1e-14)
    # G_I needs the attitude right at 1e9 s, where phases are ~2e7 rad: conditioning 2e7 eps ~ 5e-9
    np.testing.assert_allclose(G_I[:, 1], G_I[:, 0], rtol=0, atol=1e-8 * np.abs(G_I).max())


def test_agrees_with_the_axisymmetric_closed_forms(rng):
    inertia = aj.Inertia(0.39499, 0.39499, 0.10307)
    omega0 = np.array([[0.0246, 0.01, 0.0], [0.0246, 0.01, 0.004], [-0.01, 0.02, -0.03]])
    state = as_state(omega0, random_unit_quaternions(rng, 3))
    t = np.linspace(0, 1e4, 21)
    ex, closed = aj.exact(state, inertia, t), aj.axisymmetric_quaternion(state, inertia, t)
    # phases k t up to 74 rad: rounding ~74 eps |omega| ~ 5e-16 (1.1e-15 measured)
    np.testing.assert_allclose(ex.omega, closed.omega, rtol=0, atol=1e-14)
    np.testing.assert_allclose(aj.attitude_matrix(ex), aj.attitude_matrix(closed), rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "omega0", [(0.0, 0.0, 0.03), (0.02, 0.0, 0.0), (0.0, 0.02, 0.0), (0.01, -0.02, 0.015)]
)
def test_uniform_rotations(omega0):
    """A sphere, and pure spin about each principal axis (the intermediate one included)."""
    for inertia in (aj.Inertia(1.0, 1.0, 1.0), aj.Inertia(1.0, 0.8, 0.5)):
        if inertia.Iy != 1.0 and np.count_nonzero(omega0) > 1:
            continue
        state = as_state(omega0, (0.1, 0.2, 0.3, np.sqrt(1 - 0.14)))
        solution = aj.propagate(state, inertia, dt=0.1, n_steps=5000, saveat=aj.SaveAt(every=500))
        t, traj = solution.ts, solution.ys
        ex = aj.exact(state, inertia, t)
        np.testing.assert_allclose(ex.omega, traj.omega, atol=1e-16)
        np.testing.assert_allclose(aj.attitude_matrix(ex), aj.attitude_matrix(traj), atol=1e-12)


@pytest.mark.parametrize("gap", [1e-4, 1e-7, 1e-10])
@pytest.mark.parametrize("side", [1, -1])
def test_near_the_separatrix(gap, side):
    """1 - k^2 down to 1e-10 on both sides: G^2 = 2E I_mid (1 + side * gap)."""
    Ix, Iy, Iz = 1.0, 0.8, 0.5
    # p, r chosen so that (Ix^2 p^2 + Iz^2 r^2 - Iy (Ix p^2 + Iz r^2)) = side*gap*scale
    p = 0.02
    base = Ix * p * p * (Ix - Iy)  # > 0
    r = np.sqrt((base - side * gap * base) / (Iz * (Iy - Iz)))
    state = as_state((p, 1e-3, r), (0.0, 0.0, 0.0, 1.0))
    inertia = aj.Inertia(Ix, Iy, Iz)
    solution = aj.propagate(state, inertia, dt=0.02, n_steps=50_000, saveat=aj.SaveAt(every=5_000))
    t, traj = solution.ts, solution.ys
    finer = aj.propagate(state, inertia, dt=0.01, n_steps=100_000, saveat=aj.SaveAt(every=10_000)).ys
    ex = aj.exact(state, inertia, t)
    assert np.isfinite(ex.q).all()
    # Near the hyperbolic point rounding is amplified: RK4's gap to exact does not converge
    # with dt (6.7e-12, 3.2e-11, 4.5e-12, 4.2e-11 in A at dt = 0.04 ... 0.005 for gap 1e-4), and
    # the reference's two step sizes differ by as much (measured up to 5.9e-11 in A and 1.5e-12
    # in omega, over the six cases). So the bound is that rounding error, fixed: 1e-10 in A and
    # 3e-12 rad/s in omega (measured: exact within 3.2e-11 and 8.2e-13 of dt = 0.02), and the
    # reference's own spread must lie within it too.
    A, A_ref, A_finer = (np.asarray(aj.attitude_matrix(x)) for x in (ex, traj, finer))
    assert np.abs(A_ref - A_finer).max() < 1e-10 and np.abs(traj.omega - finer.omega).max() < 3e-12
    assert np.abs(A - A_ref).max() < 1e-10, np.abs(A - A_ref).max()
    assert np.abs(ex.omega - traj.omega).max() < 3e-12, np.abs(ex.omega - traj.omega).max()


def test_batched_over_bodies_and_any_time_shape(rng):
    state, inertia = bodies(rng)
    t = np.linspace(0, 500, 6).reshape(2, 3)
    ex = aj.exact(state, inertia, t)
    assert ex.omega.shape == (6, 2, 3, 3) and ex.q.shape == (6, 2, 3, 4)
    one = aj.exact(aj.QuaternionState(state.omega[2], state.q[2]), aj.Inertia(*MOMENTS[2]), t)
    np.testing.assert_allclose(ex.q[2], one.q, atol=1e-15)


def _final(ratios, omega0, solver):
    inertia = aj.Inertia(1.0, ratios[0], ratios[1])
    state = aj.QuaternionState(omega0, jnp.array([0.1, -0.2, 0.3, jnp.sqrt(1 - 0.14)]))
    if solver == "exact":
        out = aj.exact(state, inertia, 300.0)
        A = aj.quaternion_to_matrix(out.q)
    else:
        traj = aj.propagate(state, inertia, dt=0.1, n_steps=3000, saveat=aj.SaveAt(every=3000)).ys
        out = aj.QuaternionState(traj.omega[-1], traj.q[-1])
        A = aj.quaternion_to_matrix(out.q)
    return jnp.concatenate([out.omega, A.ravel()])


@pytest.mark.parametrize(
    "ratios, omega0",
    [
        ((0.8, 0.5), (0.02, -0.01, 0.015)),
        ((1.2, 1.9), (0.01, 0.01, -0.02)),
        ((0.95, 0.26), (0.0246, 0.01, 0.003)),
    ],
)
def test_gradients_match_finite_differences_and_rk4(ratios, omega0):
    ratios, omega0 = jnp.array(ratios), jnp.array(omega0)
    jac = jax.jacfwd(_final, argnums=(0, 1))(ratios, omega0, "exact")
    jac_rev = jax.jacrev(_final, argnums=(0, 1))(ratios, omega0, "exact")
    for fwd, rev in zip(jac, jac_rev, strict=True):
        np.testing.assert_allclose(fwd, rev, rtol=1e-10, atol=1e-13)
    h = 1e-6
    fd_ratio = np.stack(
        [
            (_final(ratios + h * e, omega0, "exact") - _final(ratios - h * e, omega0, "exact")) / (2 * h)
            for e in np.eye(2)
        ],
        -1,
    )
    hw = 1e-7
    fd_rate = np.stack(
        [
            (_final(ratios, omega0 + hw * e, "exact") - _final(ratios, omega0 - hw * e, "exact")) / (2 * hw)
            for e in np.eye(3)
        ],
        -1,
    )
    # central differences: truncation ~h^2 f''' and rounding ~eps/h, both below 1e-7 relative
    scale = lambda x: 1e-6 * np.abs(x).max()  # noqa: E731
    np.testing.assert_allclose(jac[0], fd_ratio, rtol=1e-6, atol=scale(fd_ratio))
    np.testing.assert_allclose(jac[1], fd_rate, rtol=1e-6, atol=scale(fd_rate))
    rk4 = jax.jacfwd(_final, argnums=(0, 1))(ratios, omega0, "rk4")
    # RK4 at dt = 0.1 over 300 s differentiates its own (1e-12-accurate) solution
    np.testing.assert_allclose(jac[0], rk4[0], rtol=0, atol=1e-8 * np.abs(rk4[0]).max())
    np.testing.assert_allclose(jac[1], rk4[1], rtol=0, atol=1e-8 * np.abs(rk4[1]).max())


def test_gradients_are_finite_for_axisymmetric_and_pure_spin_bodies():
    for ratios, omega0 in [((1.0, 0.26), (0.0246, 0.01, 0.003)), ((0.8, 0.5), (0.0, 0.0, 0.02))]:
        jac = jax.jacfwd(_final, argnums=(0, 1))(jnp.array(ratios), jnp.array(omega0), "exact")
        assert all(np.isfinite(j).all() for j in jac)
    # at (and near) the axisymmetric point, where k^2 = n = 0, the derivative rule takes its
    # limits; central differences straddle it (the motion is smooth in Iy there)
    omega0 = jnp.array([0.0246, 0.01, 0.003])
    for Iy in (1.0, 1.0 + 1e-7, 1.0 - 1e-4):
        ratios = jnp.array([Iy, 0.26])
        jac = jax.jacfwd(_final)(ratios, omega0, "exact")[:, 0]
        fd = (
            _final(ratios.at[0].add(1e-6), omega0, "exact") - _final(ratios.at[0].add(-1e-6), omega0, "exact")
        ) / 2e-6
        np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-6 * np.abs(fd).max())


@pytest.mark.parametrize("carlson", [False, True])
def test_derivative_rule_equals_automatic_differentiation(rng, exact_module, monkeypatch, carlson):
    """The per-time forms' derivative rule (attjax.analytic._exact_forms) against automatic
    differentiation through the evaluation it replaces, in both evaluations, in forward and
    reverse mode (random directions in every input: moments, rates, with both regimes and
    near-axisymmetric bodies, and times); and the time derivative is Euler's equations and
    the quaternion kinematics."""
    state, _ = bodies(rng)
    moments = np.concatenate([MOMENTS, [(1.0, 1.0 + 1e-6, 0.5), (0.5, 1.0, 1.0 - 1e-9)]])
    rates = np.concatenate([RATES, [(0.02, -0.01, 0.015), (0.01, 0.02, -0.01)]])
    q0 = np.concatenate([np.asarray(state.q), random_unit_quaternions(rng, 2)])
    args = (jnp.asarray(moments), jnp.asarray(rates), jnp.linspace(0, 2e4, 9))

    def states(moments, rates, t):
        out = aj.exact(aj.QuaternionState(rates, q0), aj.Inertia(*moments.T), t)
        return jnp.concatenate([out.omega, out.q], -1)

    directions = (rng.normal(size=moments.shape), 0.01 * rng.normal(size=rates.shape), rng.normal(size=9))
    cotangent = rng.normal(size=(len(moments), 9, 7))

    if carlson:
        monkeypatch.setattr(exact_module, "M1_MIN", 2.0)  # Carlson's forms everywhere
    out, tangent = jax.jvp(states, args, directions)
    cotangents = jax.vjp(states, *args)[1](cotangent)
    monkeypatch.setattr(exact_module, "_evaluate_any", exact_module._evaluate_any.fun)
    exact_module.clear_caches()
    traced = jax.jvp(states, args, directions)[1]
    # both exact to rounding; derivatives grow like t (phases of 5e2 rad at 2e4 s)
    np.testing.assert_allclose(tangent, traced, rtol=0, atol=1e-11 * np.abs(traced).max())
    # reverse mode is the transposed rule: <c, J v> = <J^T c, v>
    adjoint = sum(float(jnp.sum(c * v)) for c, v in zip(cotangents, directions, strict=True))
    np.testing.assert_allclose(adjoint, float(jnp.sum(cotangent * tangent)), rtol=1e-12)
    # d/dt: Euler's equations and q' = (omega, 0) q / 2 (scalar last)
    zeros = [jnp.zeros_like(x) for x in args[:2]]
    d_dt = jax.jvp(states, args, (*zeros, jnp.ones(9)))[1]
    omega, q = out[..., :3], out[..., 3:]
    J = jnp.asarray(moments)[:, None, :]
    w1, w2, w3 = (omega[..., k] for k in range(3))
    q1, q2, q3, q4 = (q[..., k] for k in range(4))
    kinematics = 0.5 * jnp.stack(
        [
            w1 * q4 + w3 * q2 - w2 * q3,
            w2 * q4 + w1 * q3 - w3 * q1,
            w3 * q4 + w2 * q1 - w1 * q2,
            -(w1 * q1 + w2 * q2 + w3 * q3),
        ],
        -1,
    )
    # rounding of ~1e-13 relative in the per-time forms, at rates up to 0.03 rad/s
    bound = 1e-13 * np.abs(RATES).max()
    np.testing.assert_allclose(d_dt[..., :3], jnp.cross(J * omega, omega) / J, rtol=0, atol=bound)
    np.testing.assert_allclose(d_dt[..., 3:], kinematics, rtol=0, atol=bound)


@pytest.fixture
def exact_module(monkeypatch):
    """The module behind ``exact``, with its compiled code dropped before and after a test
    that patches its constants (they are read when its programs are traced)."""
    import importlib

    module = importlib.import_module("attjax.analytic._exact")
    module.clear_caches()
    yield module
    monkeypatch.undo()
    module.clear_caches()


def test_elementary_forms_agree_with_carlsons(rng, exact_module, monkeypatch):
    """The per-time theta/Landen forms against the AGM + Carlson RJ forms they replace."""
    state, inertia = bodies(rng)
    t = np.linspace(0, 2e4, 41)
    fast = aj.exact(state, inertia, t)
    monkeypatch.setattr(exact_module, "M1_MIN", 2.0)  # no body qualifies: Carlson's everywhere
    exact_module.clear_caches()
    carlson = aj.exact(state, inertia, t)
    # both are exact to rounding; phases up to 5e2 rad at 2e4 s give ~1e-13
    np.testing.assert_allclose(fast.omega, carlson.omega, rtol=0, atol=1e-13 * np.abs(RATES).max())
    np.testing.assert_allclose(aj.attitude_matrix(fast), aj.attitude_matrix(carlson), rtol=0, atol=1e-12)


def test_chunks_equal_one_evaluation(rng, exact_module, monkeypatch):
    """Chunked over bodies (many bodies) and over times (few bodies), with a separatrix body
    (k'^2 = 0: Carlson's forms) in one chunk only; equal to each body evaluated alone."""
    monkeypatch.setattr(exact_module, "CHUNK_STATES", 64)
    state, inertia = bodies(rng)
    # body 2 of MOMENTS, put exactly on the separatrix: G^2 = 2 E I_mid
    Ix, Iy, Iz = MOMENTS[0]
    p = 0.02
    r = p * np.sqrt(Ix * (Ix - Iy) / (Iz * (Iy - Iz)))
    omega = np.array(RATES)
    omega[2], moments = (p, 0.0, r), MOMENTS.copy()
    moments[2] = MOMENTS[0]
    state = aj.QuaternionState(jnp.asarray(omega), state.q)
    inertia = aj.Inertia(*moments.T)
    singles = [
        aj.exact(
            aj.QuaternionState(state.omega[i], state.q[i]), aj.Inertia(*moments[i]), np.linspace(0, 3e3, 8)
        )
        for i in range(len(omega))
    ]  # 8 states each: evaluated whole
    # 6 x 29 states: chunks of 2 bodies (the separatrix body's chunk alone takes Carlson's
    # forms); 6 x 393: chunks of 10 times, the last one padded
    for n_times in (29, 393):
        t = np.linspace(0, 3e3, n_times)
        chunked = aj.exact(state, inertia, t)
        pick = np.arange(0, n_times, (n_times - 1) // 7)  # the 8 times of the singles
        for i, one in enumerate(singles):
            np.testing.assert_allclose(chunked.omega[i, pick], one.omega, rtol=0, atol=1e-15)
            np.testing.assert_allclose(chunked.q[i, pick], one.q, rtol=0, atol=1e-14)
        assert np.isfinite(chunked.q).all()
    # the separatrix body tends to spin about its intermediate axis (y)
    assert abs(chunked.omega[2, -1, 1]) > 0.9 * np.linalg.norm(chunked.omega[2, -1])
    tangent = jax.jvp(
        lambda s: aj.exact(aj.QuaternionState(s, state.q), inertia, t).omega, (state.omega,), (state.omega,)
    )[1]
    assert np.isfinite(tangent).all()


def test_float32_keeps_its_dtype_and_accuracy(rng):
    state, inertia = bodies(rng)
    t = np.linspace(0, 1e3, 11)
    ex64 = aj.exact(state, inertia, t)
    s32 = aj.QuaternionState(jnp.asarray(state.omega, jnp.float32), jnp.asarray(state.q, jnp.float32))
    I32 = aj.Inertia(*(jnp.asarray(x, jnp.float32) for x in MOMENTS.T))
    ex32 = aj.exact(s32, I32, jnp.asarray(t, jnp.float32))
    assert ex32.omega.dtype == jnp.float32 and ex32.q.dtype == jnp.float32
    # float32 phases (|omega| t up to 36 rad at 1e3 s) carry eps32 relative rounding, so the
    # state is off by ~36 eps32 (measured 1.3e-6 in omega / |omega|, 3.2e-6 in A; both grow
    # linearly with t); the quaternion stays unit to rounding
    bound = 2 * EPS32 * np.linalg.norm(RATES, axis=-1).max() * t[-1]
    np.testing.assert_allclose(ex32.omega, ex64.omega, rtol=0, atol=bound * np.abs(RATES).max())
    np.testing.assert_allclose(aj.attitude_matrix(ex32), aj.attitude_matrix(ex64), rtol=0, atol=bound)
    np.testing.assert_allclose(np.linalg.norm(ex32.q, axis=-1), 1, rtol=0, atol=4 * EPS32)

    # the derivative rule keeps the dtype, and its tangents carry the same relative rounding
    # (measured 1.8e-6 of the largest)
    def tangent(state, moments):  # in Iy (all moments scaled together would change nothing)
        direction = moments * jnp.asarray([0.0, 1.0, 0.0], moments.dtype)
        evaluate = lambda m: aj.exact(state, aj.Inertia(*m.T), jnp.asarray(t, m.dtype)).omega  # noqa: E731
        return jax.jvp(evaluate, (moments,), (direction,))[1]

    tangents = [tangent(state, jnp.asarray(MOMENTS)), tangent(s32, jnp.asarray(MOMENTS, jnp.float32))]
    assert tangents[1].dtype == jnp.float32
    np.testing.assert_allclose(tangents[1], tangents[0], rtol=0, atol=bound * np.abs(tangents[0]).max())


EPS64 = float(np.finfo(np.float64).eps)


def test_counts_within_a_bucket_share_one_program_and_padding_changes_nothing_but_rounding(rng, exact_module):
    """An eager call is padded to buckets of bodies and times (repeating the last of each), so
    100 and 200 times of 6 bodies run one compiled program. Each state is computed alone (one
    chunk): the padded evaluation equals the unpadded one but for XLA compiling each shape on its
    own (measured: bit for bit at 100 and 200 times, 1 ulp apart in 15 of 120 values at 5)."""
    state, inertia = bodies(rng)
    omega0, q0 = np.asarray(state.omega), np.asarray(state.q)
    moments = np.stack([inertia.Ix, inertia.Iy, inertia.Iz], -1)
    programs = []
    for n_times in (100, 200, 5):
        t = np.linspace(0, 3e3, n_times)
        padded = aj.exact(state, inertia, t)
        programs.append(exact_module._evaluate_times._cache_size())
        plain = exact_module._exact_at_top_level(omega0, q0, moments, t)  # this shape exactly
        np.testing.assert_allclose(padded.omega, plain[0], rtol=2 * EPS64, atol=0)
        np.testing.assert_allclose(padded.q, plain[1], rtol=0, atol=2 * EPS64)
    # each later padded call compiled nothing: the count grew by the unpadded program before it
    assert np.diff(programs).tolist() == [1, 1]
    empty = aj.exact(state, inertia, np.zeros((0,)))  # no time: empty fields of the right shapes
    assert empty.omega.shape == (6, 0, 3) and empty.q.shape == (6, 0, 4)
