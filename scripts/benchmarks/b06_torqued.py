"""B6: torqued gyrostats. 10,000 bodies with full tensors (products of inertia from rotations of up
to 0.4 rad), a constant rotor momentum and gravity gradient on a circular orbit, 6,000 RK4
steps of 1 s, final state only.

Peers: diffrax on the same vector field (``attjax.vector_field``, an RK4 tableau, vmapped);
numpy RK4 vectorised over the batch; the physical limit, a C kernel of the same step (the
tensor, the rotor and gravity gradient, the stages unrolled by hand so that gcc vectorises the
loop over the bodies); astrojax, built from its own blocks (``quaternion_derivative``,
``euler_equation``, ``torque_gravity_gradient``, ``rk4_step``) and vmapped, without the rotor it
does not model; and Basilisk (a ``Spacecraft`` with a ``GravityGradientEffector`` and
``svIntegratorRK4``, a rigid hub) looped over a few bodies. The torque-free B1 rate is measured
in the same run.

astrojax 0.8.0's ``quaternion_to_rotation_matrix`` and its kinematics are inertial to body, but
its gravity-gradient torque transposes that matrix as if it were body to inertial: its torque is
right only when given the conjugate quaternion, which this peer passes. The row records both
agreements at fixed states. Inside RK4's stages, where the quaternion leaves the unit sphere,
its torque scales with ``|q|^4`` and attjax's does not, so their final states differ by more
than rounding."""

import importlib.util
import os
import pathlib
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

import attjax as aj

from .b01_propagation import as_c, build_c_kernel, diffrax_rk4, run_attjax
from .common import best_time, print_rate_table, problem

B6_ORBIT = dict(radius=7.0e6, inclination=0.9, raan=0.4, arg_lat0=0.2)


B6_ROTOR = np.array([0.0, 0.0, 0.002])  # kg m^2 rad/s, about a tenth of J omega


def turned(moments, rng, max_angle):
    """Tensors ``R^T diag(moments) R`` ``(n, 3, 3)``, each ``R`` a rotation of up to ``max_angle``
    rad about a random axis (drawn from ``rng``: the axes, then the angles)."""
    n = len(moments)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = rng.uniform(0.0, max_angle, (n, 1, 1))
    K = np.zeros((n, 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    K -= np.swapaxes(K, 1, 2)
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    return np.einsum("nji,nj,njk->nik", R, moments, R)


def b6_problem(n, seed=6):
    """``n`` bodies: principal moments near (0.9, 1.0, 0.5) (kg m^2) turned by random rotations
    of up to ~0.4 rad (products of inertia), tumbling at ~0.02 rad/s, random attitudes."""
    rng = np.random.default_rng(seed)
    moments = np.stack([rng.uniform(0.8, 0.95, n), np.ones(n), rng.uniform(0.4, 0.6, n)], -1)
    J = turned(moments, rng, 0.4)
    omega = rng.normal(scale=0.012, size=(n, 3))
    q = rng.normal(size=(n, 4))
    return J, omega, q / np.linalg.norm(q, axis=1, keepdims=True)


def numpy_b6(J, omega, q, steps, dt):
    """RK4 vectorised over the batch in numpy: tensor Euler equations with the rotor and the
    point-mass gravity gradient from the analytic position."""
    J_inv = np.linalg.inv(J)
    orbit = aj.CircularOrbit(**B6_ORBIT)
    n_mean = float(orbit.mean_motion)
    co, so = np.cos(B6_ORBIT["raan"]), np.sin(B6_ORBIT["raan"])
    ci, si = np.cos(B6_ORBIT["inclination"]), np.sin(B6_ORBIT["inclination"])
    P, Q = np.array([co, so, 0.0]), np.array([-so * ci, co * ci, si])

    def rhs(t, w, quat):
        u = B6_ORBIT["arg_lat0"] + n_mean * t
        r = np.cos(u) * P + np.sin(u) * Q
        e, s = quat[:, :3], quat[:, 3:]
        v = 2 * np.cross(e, r)
        c = r - s * v + np.cross(e, v)
        tau = 3 * n_mean**2 * np.cross(c, np.einsum("nij,nj->ni", J, c))
        m = np.einsum("nij,nj->ni", J, w) + B6_ROTOR
        w_dot = np.einsum("nij,nj->ni", J_inv, tau - np.cross(w, m))
        p, qq, rr = w.T
        q1, q2, q3, q4 = quat.T
        q_dot = 0.5 * np.stack([p * q4 - qq * q3 + rr * q2, qq * q4 - rr * q1 + p * q3,
                                rr * q4 - p * q2 + qq * q1, -(p * q1 + qq * q2 + rr * q3)], -1)  # fmt: skip
        return w_dot, q_dot

    t0 = time.perf_counter()
    w, quat = omega.copy(), q.copy()
    for k in range(steps):
        t = k * dt
        a1, b1 = rhs(t, w, quat)
        a2, b2 = rhs(t + dt / 2, w + dt / 2 * a1, quat + dt / 2 * b1)
        a3, b3 = rhs(t + dt / 2, w + dt / 2 * a2, quat + dt / 2 * b2)
        a4, b4 = rhs(t + dt, w + dt * a3, quat + dt * b3)
        w = w + dt / 6 * (a1 + 2 * (a2 + a3) + a4)
        quat = quat + dt / 6 * (b1 + 2 * (b2 + b3) + b4)
    return time.perf_counter() - t0, np.concatenate([w, quat], -1)


C_B6_SOURCE = r"""
/* B6's step in C: RK4 for a gyrostat with a full inertia tensor (J and its inverse, six
   components each), a constant rotor momentum h and gravity gradient on a circular orbit,
   structure of arrays. Bodies go in blocks of W lanes (threads over blocks, SIMD over lanes,
   the four stages unrolled by hand); the orbit's unit radius is computed once per stage time
   for all bodies. y: 7 x n (p q r q1 q2 q3 q4), J and Ji: 6 x n (xx yy zz xy xz yz). */
#include <math.h>
#define W 8
void b6_batch(long n, long steps, double dt, double n_mean, double u0,
              const double *J, const double *Ji, const double *h, const double *PQ, double *y) {
  const double hh = 0.5 * dt, s6 = dt / 6.0, k = 3.0 * n_mean * n_mean;
  #pragma omp parallel for schedule(static)
  for (long i0 = 0; i0 < n; i0 += W) {
    const long m = n - i0 < W ? n - i0 : W;
    double p[W], q[W], r[W], a[W], b[W], c[W], d[W];
    double jxx[W], jyy[W], jzz[W], jxy[W], jxz[W], jyz[W];
    double ixx[W], iyy[W], izz[W], ixy[W], ixz[W], iyz[W];
    for (long l = 0; l < W; l++) {
      long i = i0 + (l < m ? l : 0);
      p[l] = y[i]; q[l] = y[n+i]; r[l] = y[2*n+i]; a[l] = y[3*n+i]; b[l] = y[4*n+i]; c[l] = y[5*n+i]; d[l] = y[6*n+i];
      jxx[l] = J[i]; jyy[l] = J[n+i]; jzz[l] = J[2*n+i]; jxy[l] = J[3*n+i]; jxz[l] = J[4*n+i]; jyz[l] = J[5*n+i];
      ixx[l] = Ji[i]; iyy[l] = Ji[n+i]; izz[l] = Ji[2*n+i]; ixy[l] = Ji[3*n+i]; ixz[l] = Ji[4*n+i]; iyz[l] = Ji[5*n+i];
    }
    for (long s = 0; s < steps; s++) {
      double R[3][3];  /* the unit radius at t, t + dt/2, t + dt */
      for (int j = 0; j < 3; j++) {
        const double u = u0 + n_mean * (s * dt + 0.5 * j * dt), cu = cos(u), su = sin(u);
        for (int x = 0; x < 3; x++) R[j][x] = cu * PQ[x] + su * PQ[3 + x];
      }
      #pragma omp simd
      for (long l = 0; l < W; l++) {
#define RHS(RX,RY,RZ, P_,Q_,R_,A_,B_,C_,D_, dP,dQ,dR,dA,dB,dC,dD) { \
      const double P = (P_), Q = (Q_), Rr = (R_), A = (A_), B = (B_), C = (C_), D = (D_); \
      const double vx = 2*(B*(RZ) - C*(RY)), vy = 2*(C*(RX) - A*(RZ)), vz = 2*(A*(RY) - B*(RX)); \
      const double cx = (RX) - D*vx + (B*vz - C*vy), cy = (RY) - D*vy + (C*vx - A*vz), cz = (RZ) - D*vz + (A*vy - B*vx); \
      const double jcx = jxx[l]*cx + jxy[l]*cy + jxz[l]*cz, jcy = jxy[l]*cx + jyy[l]*cy + jyz[l]*cz, \
                   jcz = jxz[l]*cx + jyz[l]*cy + jzz[l]*cz; \
      const double mx = jxx[l]*P + jxy[l]*Q + jxz[l]*Rr + h[0], my = jxy[l]*P + jyy[l]*Q + jyz[l]*Rr + h[1], \
                   mz = jxz[l]*P + jyz[l]*Q + jzz[l]*Rr + h[2]; \
      const double fx = k*(cy*jcz - cz*jcy) - (Q*mz - Rr*my), fy = k*(cz*jcx - cx*jcz) - (Rr*mx - P*mz), \
                   fz = k*(cx*jcy - cy*jcx) - (P*my - Q*mx); \
      dP = ixx[l]*fx + ixy[l]*fy + ixz[l]*fz; dQ = ixy[l]*fx + iyy[l]*fy + iyz[l]*fz; dR = ixz[l]*fx + iyz[l]*fy + izz[l]*fz; \
      dA = 0.5*(P*D - Q*C + Rr*B); dB = 0.5*(Q*D - Rr*A + P*C); \
      dC = 0.5*(Rr*D - P*B + Q*A); dD = -0.5*(P*A + Q*B + Rr*C); }
        const double P0 = p[l], Q0 = q[l], R0 = r[l], A0 = a[l], B0 = b[l], C0 = c[l], D0 = d[l];
        double p1,q1,r1,a1,b1,e1,d1, p2,q2,r2,a2,b2,e2,d2, p3,q3,r3,a3,b3,e3,d3, p4,q4,r4,a4,b4,e4,d4;
        RHS(R[0][0],R[0][1],R[0][2], P0,Q0,R0,A0,B0,C0,D0, p1,q1,r1,a1,b1,e1,d1)
        RHS(R[1][0],R[1][1],R[1][2], P0+hh*p1,Q0+hh*q1,R0+hh*r1,A0+hh*a1,B0+hh*b1,C0+hh*e1,D0+hh*d1, p2,q2,r2,a2,b2,e2,d2)
        RHS(R[1][0],R[1][1],R[1][2], P0+hh*p2,Q0+hh*q2,R0+hh*r2,A0+hh*a2,B0+hh*b2,C0+hh*e2,D0+hh*d2, p3,q3,r3,a3,b3,e3,d3)
        RHS(R[2][0],R[2][1],R[2][2], P0+dt*p3,Q0+dt*q3,R0+dt*r3,A0+dt*a3,B0+dt*b3,C0+dt*e3,D0+dt*d3, p4,q4,r4,a4,b4,e4,d4)
        p[l] = P0 + s6*(p1 + 2*(p2 + p3) + p4); q[l] = Q0 + s6*(q1 + 2*(q2 + q3) + q4); r[l] = R0 + s6*(r1 + 2*(r2 + r3) + r4);
        a[l] = A0 + s6*(a1 + 2*(a2 + a3) + a4); b[l] = B0 + s6*(b1 + 2*(b2 + b3) + b4);
        c[l] = C0 + s6*(e1 + 2*(e2 + e3) + e4); d[l] = D0 + s6*(d1 + 2*(d2 + d3) + d4);
      }
    }
    for (long l = 0; l < m; l++) {
      long i = i0 + l;
      y[i] = p[l]; y[n+i] = q[l]; y[2*n+i] = r[l]; y[3*n+i] = a[l]; y[4*n+i] = b[l]; y[5*n+i] = c[l]; y[6*n+i] = d[l];
    }
  }
}
"""


def orbit_basis():
    """The circular orbit's in-plane unit vectors ``P`` (at the node) and ``Q``, and its mean motion."""
    co, so = np.cos(B6_ORBIT["raan"]), np.sin(B6_ORBIT["raan"])
    ci, si = np.cos(B6_ORBIT["inclination"]), np.sin(B6_ORBIT["inclination"])
    P, Q = np.array([co, so, 0.0]), np.array([-so * ci, co * ci, si])
    return P, Q, float(aj.CircularOrbit(**B6_ORBIT).mean_motion)


def symmetric_rows(J):
    """``(n, 3, 3)`` symmetric matrices as six rows ``(xx, yy, zz, xy, xz, yz)``, C-contiguous."""
    pick = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
    return np.ascontiguousarray(np.stack([J[:, i, j] for i, j in pick]))


def c_b6(kernel, J, omega, q, steps, dt, repeats):
    """B6 in the C kernel: seconds and the final states ``(n, 7)``."""
    P, Q, n_mean = orbit_basis()
    rows, inverse = symmetric_rows(J), symmetric_rows(np.linalg.inv(J))
    basis, rotor = np.ascontiguousarray(np.concatenate([P, Q])), np.ascontiguousarray(B6_ROTOR, float)
    out = {}

    def call():
        y = np.ascontiguousarray(np.concatenate([omega, q], -1).T)
        kernel(len(J), steps, dt, n_mean, B6_ORBIT["arg_lat0"], as_c(rows), as_c(inverse), as_c(rotor),
               as_c(basis), as_c(y))  # fmt: skip
        out["y"] = y

    return best_time(call, repeats), out["y"].T


def astrojax_b6(steps, dt):
    """B6 from astrojax's own building blocks (``quaternion_derivative``, ``euler_equation``,
    ``torque_gravity_gradient``, ``rk4_step``), vmapped over the bodies, in a jitted
    ``lax.scan``; no rotor (astrojax does not model one). astrojax's quaternions are scalar
    first, and its gravity-gradient torque takes the body-to-inertial quaternion, the conjugate
    of attjax's (its kinematics are attjax's). Returns a jitted ``(omega, q) -> (omega, q)``."""
    import astrojax
    from astrojax.attitude_dynamics import euler_dynamics, gravity_gradient
    from astrojax.integrators import rk4_step

    astrojax.set_dtype(jnp.float64)
    P, Q, n_mean = orbit_basis()
    radius, mu = B6_ORBIT["radius"], float(aj.EARTH_MU)

    def field(J):
        def f(t, x):
            w, quat = x[:3], x[3:]  # quat scalar first: inertial to body, as attjax's
            u = B6_ORBIT["arg_lat0"] + n_mean * t
            r = radius * (jnp.cos(u) * P + jnp.sin(u) * Q)
            conjugate = quat * jnp.array([1.0, -1.0, -1.0, -1.0])  # body to inertial
            tau = gravity_gradient.torque_gravity_gradient(conjugate, r, J, mu)
            return jnp.concatenate([euler_dynamics.euler_equation(w, J, tau),
                                    euler_dynamics.quaternion_derivative(quat, w)])  # fmt: skip

        return f

    @jax.jit
    def run(J, omega, q):
        def one(J, x):
            f = field(J)
            return jax.lax.fori_loop(0, steps, lambda k, x: rk4_step(f, k * dt, x, dt).state, x)

        x = jnp.concatenate([omega, q[:, 3:], q[:, :3]], -1)  # attjax's scalar-last q to scalar first
        x = jax.vmap(one)(J, x)
        return x[:, :3], jnp.concatenate([x[:, 4:], x[:, 3:4]], -1)

    return run


def astrojax_torque_check(J, omega, q, torque, t=123.0):
    """astrojax's gravity-gradient torque against attjax's at fixed unit-quaternion states: given
    the conjugate quaternion (body to inertial, as its torque expects) and given attjax's
    own (inertial to body, as its kinematics and its rotation matrix use). Relative to the
    largest torque."""
    from astrojax.attitude_dynamics import gravity_gradient

    J, omega, q = (jnp.asarray(x) for x in (J, omega, q))
    ours = jax.vmap(lambda J, w, q: torque(t, aj.QuaternionState(w, q), aj.Dynamics(aj.InertiaTensor(J))))(
        J, omega, q
    )
    r, first = torque.orbit.position(t), jnp.concatenate([q[:, 3:], q[:, :3]], -1)

    def theirs(quat):
        return jax.vmap(lambda x, J: gravity_gradient.torque_gravity_gradient(x, r, J, float(aj.EARTH_MU)))(
            quat, J
        )

    scale = float(jnp.abs(ours).max())
    return dict(
        torque_diff_conjugate=float(jnp.abs(theirs(first * jnp.array([1.0, -1.0, -1.0, -1.0])) - ours).max())
        / scale,
        torque_diff_as_documented=float(jnp.abs(theirs(first) - ours).max()) / scale,
    )


def run_b6(n, steps, repeats, subsets):
    """B6: float64, ``n`` bodies with full tensors, a constant rotor momentum and gravity
    gradient on a circular orbit, ``steps`` RK4 steps of 1 s, final state only; against
    diffrax (the same vector field, an RK4 tableau), numpy, and Basilisk (one Spacecraft
    with a GravityGradientEffector and svIntegratorRK4, looped over a few bodies). Also the
    torque-free B1 propagation measured in the same run, for the fraction."""
    import diffrax

    dt = 1.0
    J, omega, q = b6_problem(n)
    orbit = aj.CircularOrbit(**B6_ORBIT)
    torque, rotor = aj.GravityGradient(orbit), jnp.asarray(B6_ROTOR)
    state0, tensor = aj.QuaternionState(jnp.asarray(omega), jnp.asarray(q)), aj.InertiaTensor(jnp.asarray(J))
    rows = {}

    def call():
        out = aj.propagate(
            state0,
            tensor,
            dt=dt,
            n_steps=steps,
            saveat=aj.SaveAt(every=steps),
            torque=torque,
            rotor_momentum=rotor,
        )
        return jax.block_until_ready(out)

    t0 = time.perf_counter()
    traj = call().ys
    first = time.perf_counter() - t0
    seconds = best_time(call, repeats)
    reference = np.concatenate([traj.omega[:, -1], traj.q[:, -1]], -1)
    rows["attjax"] = dict(rate=n * steps / seconds, seconds=seconds, compile_seconds=first - seconds,
                          bodies=n, steps=steps)  # fmt: skip

    # diffrax: the same vector field (attjax.vector_field), vmapped, constant RK4 steps
    m = subsets["diffrax"]
    field = diffrax.ODETerm(aj.vector_field(aj.QuaternionState))

    @jax.jit
    def solve(omega, q, J):
        def one(omega, q, J):
            args = aj.Dynamics(aj.InertiaTensor(J), torque=torque, rotor_momentum=rotor)
            sol = diffrax.diffeqsolve(
                field, diffrax_rk4(), 0.0, steps * dt, dt, aj.QuaternionState(omega, q), args=args,
                stepsize_controller=diffrax.ConstantStepSize(), saveat=diffrax.SaveAt(t1=True), max_steps=steps + 1,
            )  # fmt: skip
            return jnp.concatenate([sol.ys.omega[-1], sol.ys.q[-1]])

        return jax.vmap(one)(omega, q, J)

    args = (jnp.asarray(omega[:m]), jnp.asarray(q[:m]), jnp.asarray(J[:m]))
    seconds = best_time(lambda: jax.block_until_ready(solve(*args)), max(1, repeats // 2))
    final = np.asarray(solve(*args))
    rows["diffrax"] = dict(rate=m * steps / seconds, seconds=seconds, bodies=m, steps=steps,
                           max_diff_vs_attjax=float(np.abs(final - reference[:m]).max()))  # fmt: skip

    m, numpy_steps = subsets["numpy"], subsets["numpy_steps"]
    seconds, final = numpy_b6(J[:m], omega[:m], q[:m], numpy_steps, dt)
    rows["numpy"] = dict(rate=m * numpy_steps / seconds, seconds=seconds, bodies=m, steps=numpy_steps)

    with tempfile.TemporaryDirectory() as tmp:
        kernel, note = build_c_kernel(pathlib.Path(tmp), C_B6_SOURCE, "b6_batch", 5, (0, 0, 1, 1, 1))
        if kernel is None:
            print(f"  native C kernel skipped: {note}")
        else:
            seconds, final = c_b6(kernel, J, omega, q, steps, dt, repeats)
            rows["native C (SIMD, unrolled)"] = dict(
                rate=n * steps / seconds, seconds=seconds, bodies=n, steps=steps, compiler=note,
                threads=os.environ.get("OMP_NUM_THREADS", os.cpu_count()),
                max_diff_vs_attjax=float(np.abs(final - reference).max()),
            )  # fmt: skip

    if importlib.util.find_spec("astrojax") is not None:
        # astrojax models no rotor: its agreement is checked against attjax's rigid run
        m = subsets["astrojax"]
        run = astrojax_b6(steps, dt)
        args = tuple(jnp.asarray(x[:m]) for x in (J, omega, q))
        seconds = best_time(lambda: jax.block_until_ready(run(*args)), max(1, repeats // 2))
        w_a, q_a = (np.asarray(x) for x in run(*args))
        rigid = aj.propagate(aj.QuaternionState(*args[1:]), aj.InertiaTensor(args[0]), dt=dt, n_steps=steps,
                             saveat=aj.SaveAt(every=steps), torque=torque).ys  # fmt: skip
        rigid = np.concatenate([rigid.omega[:, -1], rigid.q[:, -1]], -1)
        rows["astrojax (rigid, vmapped)"] = dict(
            rate=m * steps / seconds, seconds=seconds, bodies=m, steps=steps,
            max_diff_vs_attjax_rigid=float(np.abs(np.concatenate([w_a, q_a], -1) - rigid).max()),
            **astrojax_torque_check(J[:m], omega[:m], q[:m], torque),
        )  # fmt: skip

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))
    import basilisk_reference

    if basilisk_reference.available():
        pick = np.linspace(0, n - 1, subsets["basilisk"]).astype(int)
        seconds, diffs = 0.0, []
        for i in pick:
            # Basilisk has no rotor here (a wheel is a state effector of its own): it runs the
            # rigid hub, so its agreement is checked against attjax's rigid run below
            _, w_b, A_b, sec = basilisk_reference.simulate(
                J[i],
                omega[i],
                aj.quaternion_to_matrix(q[i]),
                dt=dt,
                n_steps=steps,
                integrator="rk4",
                **B6_ORBIT,
            )
            seconds += sec
            rigid = aj.propagate(aj.QuaternionState(omega[i], q[i]), aj.InertiaTensor(J[i]), dt=dt,
                                    n_steps=steps, saveat=aj.SaveAt(every=steps), torque=torque).ys  # fmt: skip
            diffs.append(float(np.abs(A_b[-1] - np.asarray(aj.attitude_matrix(rigid))[-1]).max()))
        rows["basilisk (rigid hub, RK4)"] = dict(
            rate=len(pick) * steps / seconds, seconds=seconds, bodies=len(pick), steps=steps,
            max_attitude_diff_vs_attjax_rigid=max(diffs),
        )  # fmt: skip

    # the torque-free B1 propagation, in the same run
    Iy, y0 = problem(n)
    b1_seconds, _, _ = run_attjax(Iy, y0, 2000, 2000, repeats)
    rows["attjax"]["fraction_of_b1"] = rows["attjax"]["rate"] / (n * 2000 / b1_seconds)
    rows["attjax"]["b1_rate"] = n * 2000 / b1_seconds
    ours = rows["attjax"]["rate"]
    for row in rows.values():
        row["attjax_speedup"] = ours / row["rate"]
    if "native C (SIMD, unrolled)" in rows:
        rows["attjax"]["fraction_of_native_c"] = ours / rows["native C (SIMD, unrolled)"]["rate"]
    return rows


def report(options):
    n, repeats, quick = options.bodies, options.repeats, options.quick
    b6_n, b6_steps = (1_000, 1_000) if quick else (n, 6_000)
    subsets = dict(diffrax=100 if quick else 1_000, numpy=b6_n, numpy_steps=50 if quick else 300,
                   astrojax=100 if quick else 1_000,
                   basilisk=2 if quick else 5)  # fmt: skip
    print(
        f"\nB6: {b6_n} bodies with full tensors, a rotor momentum and gravity gradient on a circular orbit,"
        f" {b6_steps} RK4 steps of 1 s, final state only, float64"
    )
    rows = run_b6(b6_n, b6_steps, max(1, repeats // 2), subsets)
    print_rate_table(rows)
    ours = rows["attjax"]
    print(
        f"  attjax runs at {ours['fraction_of_b1']:.1%} of the torque-free B1 rate ({ours['b1_rate']:.3e}) in this run"
        + (
            f" and at {ours['fraction_of_native_c']:.1%} of the native C kernel"
            if "fraction_of_native_c" in ours
            else ""
        )
        + f"; compile time {ours['compile_seconds']:.2f} s (excluded)"
    )
    return rows
