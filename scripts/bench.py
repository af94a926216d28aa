"""Benchmark attjax against its peers, side by side in one run.

    python scripts/bench.py                 # full: 10,000 bodies x 2,000 steps
    python scripts/bench.py --quick         # about a minute
    python scripts/bench.py --cases B1,B6   # a subset

B3: ``attjax.sweeps`` of 100,000 bodies (1,000 Iy/Ix x 100 rate ratios) x 2,000 steps with
its on-the-fly summaries, against the bare propagation of the same bodies and against
storing every 10th state for numpy statistics; and 1,000,000 bodies x 1,000 steps in
memory-derived chunks. B4: the exact solution (see ``run_b4``). B5: ``fit`` (``PrincipalModel``) on 1,000
noisy 2,000-sample histories at once, against scipy ``least_squares`` (finite-difference
Jacobian) on a ``solve_ivp`` model for a few of them, from the same start. B5b: the tensor
fit on 1,000 full tensors with gyro bias at 2,000 uneven times with gaps (``run_b5b``), against
scipy ``least_squares`` per body on attjax's own jitted model and on a ``solve_ivp`` one. B6: torqued
gyrostats with full tensors and gravity gradient (see ``run_b6``), against diffrax with the
same vector field, numpy and Basilisk. B7: the splitting solvers' cost per step against RK4's
(see ``run_b7``). B8: the work-precision diagram (see ``run_b8``). B9: derivatives over a
long scan, checkpointed and plain reverse mode against forward mode (see ``run_b9``). B10:
where the splittings start to beat RK4, in ``epsilon / omega^2`` and horizon (``run_b10``).
B11: the Jacobi integral at 1e7 and 1e8 s, on the tumbler (``run_b11``, over an hour) and on the
libration (``run_b11_libration``). B12: the first call's latency, each in a fresh process with an
empty and then a warm compile cache, and a scipy peer (``scripts/first_call.py``).

B1: float64 quaternion + omega, 10,000 bodies with Iy/Ix evenly in [0.8, 1.0],
Iz/Ix = 0.10307/0.39499, the seed's rates, identity attitude, 2,000 RK4 steps of
dt = 1 s, final state only. B2: the same, saving every 10th state.

Peers: a numpy RK4 vectorised over the batch, diffrax (vmapped ``diffeqsolve`` with a
classical RK4 Butcher tableau, constant step), scipy ``solve_ivp`` (DOP853, rtol 1e-10)
looped over a subset and extrapolated, and a native C kernel compiled here with
``gcc -O3 -march=native -fopenmp`` (SIMD over the batch, threaded). Reports body-steps
per second, ratios to attjax, and the largest difference of each peer's final state from
attjax's (they all solve the same problem). Writes everything to ``bench.json``.
"""

import argparse
import ctypes
import functools
import json
import os
import pathlib
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from typing import ClassVar

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import attjax as aj  # noqa: E402

IX, IZ = 0.39499, 0.10307
OMEGA0 = (0.0246, 0.01, 0.0)
DT = 1.0


def problem(n):
    Iy = np.linspace(0.8, 1.0, n) * IX
    return Iy, np.tile(np.array(OMEGA0 + (0.0, 0.0, 0.0, 1.0)), (n, 1))  # (n, 7): p q r q1..q4


def best_time(fn, repeats):
    fn()  # warm-up (compilation, caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


# --- attjax -------------------------------------------------------------------------
def run_attjax(Iy, y0, steps, save_every, repeats):
    state0 = aj.QuaternionState(jnp.asarray(y0[0, :3]), jnp.asarray(y0[0, 3:]))
    inertia = aj.Inertia(IX, jnp.asarray(Iy), IZ)

    def call():
        return jax.block_until_ready(
            aj.propagate(state0, inertia, dt=DT, n_steps=steps, saveat=aj.SaveAt(every=save_every))
        )

    t0 = time.perf_counter()
    traj = call().ys
    first = time.perf_counter() - t0
    seconds = best_time(call, repeats)
    final = np.concatenate([traj.omega[:, -1], traj.q[:, -1]], axis=-1)
    return seconds, final, first - seconds


# --- numpy --------------------------------------------------------------------------
def numpy_rhs(y, c1, c2, c3):
    p, q, r, q1, q2, q3, q4 = y
    return np.stack(
        [
            c1 * q * r,
            c2 * p * r,
            c3 * p * q,
            0.5 * (p * q4 - q * q3 + r * q2),
            0.5 * (q * q4 - r * q1 + p * q3),
            0.5 * (r * q4 - p * q2 + q * q1),
            -0.5 * (p * q1 + q * q2 + r * q3),
        ]
    )


def run_numpy(Iy, y0, steps, save_every):
    c = ((Iy - IZ) / IX, (IZ - IX) / Iy, (IX - Iy) / IZ)
    y = y0.T.copy()
    saved = []
    t0 = time.perf_counter()
    for s in range(steps):
        k1 = numpy_rhs(y, *c)
        k2 = numpy_rhs(y + 0.5 * DT * k1, *c)
        k3 = numpy_rhs(y + 0.5 * DT * k2, *c)
        k4 = numpy_rhs(y + DT * k3, *c)
        y = y + DT / 6 * (k1 + 2 * (k2 + k3) + k4)
        if (s + 1) % save_every == 0:
            saved.append(y)
    return time.perf_counter() - t0, y.T


# --- diffrax ------------------------------------------------------------------------
def diffrax_rk4():
    """diffrax's explicit Runge-Kutta solver with the classical RK4 tableau."""
    import diffrax

    rk4_tableau = diffrax.ButcherTableau(
        c=np.array([0.5, 0.5, 1.0]),
        b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
        b_error=np.zeros(4),
        a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])),
    )

    class RK4(diffrax.AbstractERK):
        tableau: ClassVar = rk4_tableau
        interpolation_cls: ClassVar = diffrax.ThirdOrderHermitePolynomialInterpolation.from_k

        def order(self, terms):
            return 4

    return RK4()


def run_diffrax(Iy, y0, steps, save_every, repeats):
    import diffrax

    def field(t, y, Iy):
        p, q, r, q1, q2, q3, q4 = y
        return jnp.stack(
            [
                q * r * (Iy - IZ) / IX,
                p * r * (IZ - IX) / Iy,
                p * q * (IX - Iy) / IZ,
                0.5 * (p * q4 - q * q3 + r * q2),
                0.5 * (q * q4 - r * q1 + p * q3),
                0.5 * (r * q4 - p * q2 + q * q1),
                -0.5 * (p * q1 + q * q2 + r * q3),
            ]
        )

    t1 = steps * DT
    ts = jnp.arange(0, steps + 1, save_every) * DT
    saveat = diffrax.SaveAt(t1=True) if save_every == steps else diffrax.SaveAt(ts=ts)

    @jax.jit
    def solve(y0, Iy):
        def one(y0, Iy):
            sol = diffrax.diffeqsolve(
                diffrax.ODETerm(field),
                diffrax_rk4(),
                0.0,
                t1,
                DT,
                y0,
                args=Iy,
                stepsize_controller=diffrax.ConstantStepSize(),
                saveat=saveat,
                max_steps=steps + 1,
            )
            return sol.ys[-1]

        return jax.vmap(one)(y0, Iy)

    y0, Iy = jnp.asarray(y0), jnp.asarray(Iy)
    call = lambda: jax.block_until_ready(solve(y0, Iy))  # noqa: E731
    seconds = best_time(call, repeats)
    return seconds, np.asarray(call())


# --- scipy --------------------------------------------------------------------------
def run_scipy(Iy, y0, steps, save_every):
    from scipy.integrate import solve_ivp

    t_eval = np.arange(0, steps + 1, save_every) * DT
    finals = []
    t0 = time.perf_counter()
    for i in range(len(Iy)):
        c = ((Iy[i] - IZ) / IX, (IZ - IX) / Iy[i], (IX - Iy[i]) / IZ)
        sol = solve_ivp(
            lambda t, y, c=c: numpy_rhs(y, *c),
            (0, steps * DT),
            y0[i],
            method="DOP853",
            t_eval=t_eval,
            rtol=1e-10,
            atol=1e-12,
        )
        finals.append(sol.y[:, -1])
    return time.perf_counter() - t0, np.array(finals)


# --- native C -----------------------------------------------------------------------
C_SOURCE = r"""
/* Classical RK4 for the torque-free quaternion + Euler equations, structure of arrays.
   Bodies go in blocks of W lanes (threads over blocks, SIMD over lanes); each block keeps
   its state in registers through all steps. out (n_saved x 7 x n) receives every
   save_every-th state. W = 16 measured fastest here (8 and 32 within 3%). */
#define W 16
void rk4_batch(long n, long steps, long save_every, double dt,
               const double *c1, const double *c2, const double *c3, double *y, double *out) {
  const double h = 0.5 * dt, s6 = dt / 6.0;
  #pragma omp parallel for schedule(static)
  for (long i0 = 0; i0 < n; i0 += W) {
    const long m = n - i0 < W ? n - i0 : W;
    double p[W], q[W], r[W], a[W], b[W], c[W], d[W], k1[W], k2[W], k3[W];
    for (long l = 0; l < W; l++) {
      long i = i0 + (l < m ? l : 0);
      p[l] = y[i]; q[l] = y[n+i]; r[l] = y[2*n+i]; a[l] = y[3*n+i]; b[l] = y[4*n+i]; c[l] = y[5*n+i]; d[l] = y[6*n+i];
      k1[l] = c1[i]; k2[l] = c2[i]; k3[l] = c3[i];
    }
    for (long s = 0; s < steps; s++) {
      #pragma omp simd
      for (long l = 0; l < W; l++) {
#define RHS(P_,Q_,R_,A_,B_,C_,D_, dP,dQ,dR,dA,dB,dC,dD) { \
      const double P = (P_), Q = (Q_), R = (R_), A = (A_), B = (B_), C = (C_), D = (D_); \
      dP = k1[l]*Q*R; dQ = k2[l]*P*R; dR = k3[l]*P*Q; \
      dA = 0.5*(P*D - Q*C + R*B); dB = 0.5*(Q*D - R*A + P*C); \
      dC = 0.5*(R*D - P*B + Q*A); dD = -0.5*(P*A + Q*B + R*C); }
        const double P0 = p[l], Q0 = q[l], R0 = r[l], A0 = a[l], B0 = b[l], C0 = c[l], D0 = d[l];
        double p1,q1,r1,a1,b1,e1,d1, p2,q2,r2,a2,b2,e2,d2, p3,q3,r3,a3,b3,e3,d3, p4,q4,r4,a4,b4,e4,d4;
        RHS(P0,Q0,R0,A0,B0,C0,D0, p1,q1,r1,a1,b1,e1,d1)
        RHS(P0+h*p1,Q0+h*q1,R0+h*r1,A0+h*a1,B0+h*b1,C0+h*e1,D0+h*d1, p2,q2,r2,a2,b2,e2,d2)
        RHS(P0+h*p2,Q0+h*q2,R0+h*r2,A0+h*a2,B0+h*b2,C0+h*e2,D0+h*d2, p3,q3,r3,a3,b3,e3,d3)
        RHS(P0+dt*p3,Q0+dt*q3,R0+dt*r3,A0+dt*a3,B0+dt*b3,C0+dt*e3,D0+dt*d3, p4,q4,r4,a4,b4,e4,d4)
        p[l] = P0 + s6*(p1 + 2*(p2 + p3) + p4); q[l] = Q0 + s6*(q1 + 2*(q2 + q3) + q4); r[l] = R0 + s6*(r1 + 2*(r2 + r3) + r4);
        a[l] = A0 + s6*(a1 + 2*(a2 + a3) + a4); b[l] = B0 + s6*(b1 + 2*(b2 + b3) + b4);
        c[l] = C0 + s6*(e1 + 2*(e2 + e3) + e4); d[l] = D0 + s6*(d1 + 2*(d2 + d3) + d4);
      }
      if ((s + 1) % save_every == 0) {
        double *o = out + ((s + 1) / save_every - 1) * 7 * n;
        for (long l = 0; l < m; l++) {
          long i = i0 + l;
          o[i] = p[l]; o[n+i] = q[l]; o[2*n+i] = r[l]; o[3*n+i] = a[l]; o[4*n+i] = b[l]; o[5*n+i] = c[l]; o[6*n+i] = d[l];
        }
      }
    }
    for (long l = 0; l < m; l++) {
      long i = i0 + l;
      y[i] = p[l]; y[n+i] = q[l]; y[2*n+i] = r[l]; y[3*n+i] = a[l]; y[4*n+i] = b[l]; y[5*n+i] = c[l]; y[6*n+i] = d[l];
    }
  }
}
"""


def build_c_kernel(workdir):
    gcc = shutil.which("gcc")
    if gcc is None:
        return None, "no gcc on PATH"
    src, lib = workdir / "rk4.c", workdir / "librk4.so"
    src.write_text(C_SOURCE)
    cmd = [gcc, "-O3", "-march=native", "-fopenmp", "-shared", "-fPIC", str(src), "-o", str(lib)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        return None, f"gcc failed: {done.stderr.strip()[:300]}"
    kernel = ctypes.CDLL(str(lib)).rk4_batch
    ptr = ctypes.POINTER(ctypes.c_double)
    kernel.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_long, ctypes.c_double] + [ptr] * 5
    return kernel, " ".join(cmd[:5])


def run_c(kernel, Iy, y0, steps, save_every, repeats):
    n = len(Iy)
    coeffs = [np.ascontiguousarray(x) for x in ((Iy - IZ) / IX, (IZ - IX) / Iy, (IX - Iy) / IZ)]
    out = np.empty((steps // save_every, 7, n))
    ptr = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
    state = {}

    def call():
        y = np.ascontiguousarray(y0.T)
        kernel(n, steps, save_every, DT, *(ptr(c) for c in coeffs), ptr(y), ptr(out))
        state["y"] = y

    seconds = best_time(call, repeats)
    return seconds, state["y"].T


# --- B4: the exact solution ---------------------------------------------------------
def run_b4(n, n_times, repeats):
    """States per second of ``exact`` at ``n_times`` times for ``n`` bodies, against RK4
    producing the same samples (dt = 1 s, every 10th step), and the cost of derivatives in
    Iy: reverse mode (``grad`` of a loss over all rates, and over all rates and attitudes)
    and forward mode (one ``jvp`` of the whole state)."""
    Iy = jnp.linspace(0.8, 1.0, n) * IX
    state0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0.0, 0.0, 1.0]))
    t = jnp.arange(n_times) * 10.0
    forward = jax.jit(lambda Iy: aj.exact(state0, aj.Inertia(IX, Iy, IZ), t))
    gradient = jax.jit(jax.grad(lambda Iy: jnp.sum(aj.exact(state0, aj.Inertia(IX, Iy, IZ), t).omega ** 2)))

    def state_loss(Iy):
        states = aj.exact(state0, aj.Inertia(IX, Iy, IZ), t)
        return jnp.sum(states.omega**2) + jnp.sum(aj.attitude_matrix(states)[..., 0, :])

    state_gradient = jax.jit(jax.grad(state_loss))
    rows = {}
    t0 = time.perf_counter()
    exact = jax.block_until_ready(forward(Iy))
    compile_s = time.perf_counter() - t0
    seconds = best_time(lambda: jax.block_until_ready(forward(Iy)), repeats)
    rows["attjax exact"] = dict(
        rate=n * n_times / seconds, seconds=seconds, compile_seconds=compile_s - seconds
    )
    grad_seconds = best_time(lambda: jax.block_until_ready(gradient(Iy)), repeats)
    rows["attjax exact"]["gradient_cost_vs_forward"] = grad_seconds / seconds
    grad_seconds = best_time(lambda: jax.block_until_ready(state_gradient(Iy)), repeats)
    rows["attjax exact"]["state_gradient_cost_vs_forward"] = grad_seconds / seconds
    tangent = jax.jit(
        lambda Iy: jax.jvp(lambda x: aj.exact(state0, aj.Inertia(IX, x, IZ), t), (Iy,), (Iy,))[1]
    )
    jvp_seconds = best_time(lambda: jax.block_until_ready(tangent(Iy)), repeats)
    rows["attjax exact"]["jvp_cost_vs_forward"] = jvp_seconds / seconds
    n_steps = 10 * (n_times - 1)

    def rk4():
        return jax.block_until_ready(
            aj.propagate(state0, aj.Inertia(IX, Iy, IZ), dt=1.0, n_steps=n_steps, saveat=aj.SaveAt(every=10))
        )

    seconds = best_time(rk4, repeats)
    traj = rk4().ys
    diff = float(jnp.abs(aj.attitude_matrix(traj) - aj.attitude_matrix(exact)).max())
    rows["attjax RK4 (dt = 1 s)"] = dict(
        rate=n * n_times / seconds, seconds=seconds, max_attitude_diff_vs_exact=diff
    )
    return rows


# --- B3: sweeps with on-the-fly summaries --------------------------------------------
def b3_problem(n_iy, n_ic):
    iy = np.linspace(0.8, 1.0, n_iy)
    return iy, aj.rate_ratio_grid(np.linspace(0.0, 1.0, n_ic))


def run_b3(n_iy, n_ic, steps, repeats, million_steps):
    """Sweep throughput (summaries included) against the bare propagation of the same bodies
    (final state only, as B1), and against storing every 10th state for numpy statistics."""
    iy, omega0 = b3_problem(n_iy, n_ic)
    n = n_iy * n_ic
    rows = {}
    sweep = lambda: aj.sweep(iy, IZ / IX, omega0, dt=DT, n_steps=steps)  # noqa: E731
    seconds = best_time(sweep, repeats)
    rows["attjax sweep (summaries)"] = dict(rate=n * steps / seconds, seconds=seconds, bodies=n, steps=steps)
    state0 = aj.QuaternionState(
        jnp.asarray(np.tile(omega0, (n_iy, 1))), jnp.broadcast_to(jnp.array([0.0, 0, 0, 1]), (n, 4))
    )
    inertia = aj.Inertia(np.ones(n), np.repeat(iy, n_ic), np.full(n, IZ / IX))

    def bare():
        return jax.block_until_ready(
            aj.propagate(state0, inertia, dt=DT, n_steps=steps, saveat=aj.SaveAt(every=steps))
        )

    seconds = best_time(bare, repeats)
    rows["attjax propagate (bare, B1)"] = dict(
        rate=n * steps / seconds, seconds=seconds, bodies=n, steps=steps
    )

    def stored():
        traj = aj.propagate(state0, inertia, dt=DT, n_steps=steps, saveat=aj.SaveAt(every=10)).ys
        r = np.asarray(traj.omega[..., 2])
        G = np.linalg.norm(np.asarray(aj.angular_momentum_body(traj, inertia.expand_dims(-1))), axis=-1)
        theta = np.arccos((IZ / IX) * r / G)
        return theta.min(1), theta.max(1), theta.mean(1), 0.5 * (r.max(1) - r.min(1)), r.nbytes * 7

    seconds = best_time(stored, 1)
    rows["propagate every 10th + numpy stats"] = dict(
        rate=n * steps / seconds, seconds=seconds, bodies=n, steps=steps, trajectory_bytes=stored()[-1]
    )
    ours = rows["attjax sweep (summaries)"]["rate"]
    for row in rows.values():
        row["sweep_speedup"] = ours / row["rate"]
    rows["attjax sweep (summaries)"]["cost_vs_bare"] = rows["attjax propagate (bare, B1)"]["rate"] / ours
    if million_steps:
        import resource

        iy_m, omega_m = b3_problem(10_000, 100)
        chunk = aj.chunk_size_for_memory(10**6, np.float64, 10, jax.devices())
        t0 = time.perf_counter()
        aj.sweep(iy_m, IZ / IX, omega_m, dt=DT, n_steps=million_steps)
        seconds = time.perf_counter() - t0
        rows["attjax sweep, 1,000,000 bodies"] = dict(
            rate=10**6 * million_steps / seconds, seconds=seconds, bodies=10**6, steps=million_steps,
            chunk_size=chunk, peak_rss_gib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
            sweep_speedup=ours / (10**6 * million_steps / seconds),
        )  # fmt: skip
    return rows


# --- B5: inertia identification ------------------------------------------------------
def b5_problem(n, n_samples, seed=5):
    """Noisy (1e-5 rad/s) exact rate histories of the seed's body family, Iy/Ix in [0.85, 0.99]."""
    t = np.arange(float(n_samples))
    ratios = np.stack([np.linspace(0.85, 0.99, n), np.full(n, IZ / IX)], -1)
    state0 = aj.QuaternionState(
        jnp.tile(jnp.array([0.0246, 0.01, 0.003]), (n, 1)), jnp.tile(jnp.array([0.0, 0, 0, 1]), (n, 1))
    )
    clean = aj.exact(state0, aj.Inertia(np.ones(n), ratios[:, 0], ratios[:, 1]), t)
    noise = np.random.default_rng(seed).normal(scale=1e-5, size=clean.omega.shape)
    return t, ratios, np.asarray(clean.omega) + noise


def scipy_fit(t, omega, x0):
    """What a user would otherwise write: least_squares with a finite-difference Jacobian on
    a solve_ivp (DOP853, rtol 1e-10) model of (Iy/Ix, Iz/Ix, p0, q0, r0)."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import least_squares

    def residual(x):
        y, z = x[0], x[1]
        c = (y - z, (z - 1) / y, (1 - y) / z)

        def rhs(_, w):
            return [c[0] * w[1] * w[2], c[1] * w[0] * w[2], c[2] * w[0] * w[1]]

        sol = solve_ivp(rhs, (t[0], t[-1]), x[2:], method="DOP853", t_eval=t, rtol=1e-10, atol=1e-13)
        return (sol.y.T - omega).ravel()

    return least_squares(residual, x0, jac="2-point", x_scale="jac")


def with_fit_speedups(rows, ours):
    """``rows`` with each one's time per fit over attjax's (``ours``), warm and counting its compilation."""
    for row in rows.values():
        row["attjax_speedup"] = row["seconds_per_fit"] / ours["seconds_per_fit"]
        row["attjax_speedup_with_compilation"] = (
            row["seconds_per_fit"] / ours["seconds_per_fit_with_compilation"]
        )
    return rows


def run_b5(n, n_samples, n_scipy):
    t, ratios, omega = b5_problem(n, n_samples)
    t0 = time.perf_counter()
    fit = aj.fit(aj.History(t, omega=omega))
    cold = time.perf_counter() - t0  # compilation included
    t0 = time.perf_counter()
    fit = aj.fit(aj.History(t, omega=omega))
    seconds = time.perf_counter() - t0
    error = np.abs(fit.ratios - ratios)
    rows = {
        "attjax fit (batched, PrincipalModel, no guess)": dict(
            seconds_per_fit=seconds / n,
            seconds_per_fit_with_compilation=cold / n, fits=n, samples=n_samples, converged=float(fit.converged.mean()),
            median_abs_error=float(np.median(error)), median_standard_error=float(np.median(fit.ratio_errors)),
            within_3_sigma=float(np.mean(np.all(error < 3 * fit.ratio_errors, axis=1))),
        )
    }  # fmt: skip
    pick = np.linspace(0, n - 1, n_scipy).astype(int)
    from attjax.identification._identify import initial_guess

    starts = {
        "scipy least_squares + solve_ivp (attjax's data-driven start)": lambda i: initial_guess(t, omega[i]),
        "scipy least_squares + solve_ivp (ratios 10% off)": lambda i: (ratios[i] * 1.1, omega[i, 0]),
    }
    for name, start in starts.items():
        t0 = time.perf_counter()
        results = [scipy_fit(t, omega[i], np.r_[start(i)[0], start(i)[1]]) for i in pick]
        seconds = time.perf_counter() - t0
        found = np.array([r.x[:2] for r in results])
        rows[name] = dict(
            seconds_per_fit=seconds / n_scipy, fits=n_scipy, samples=n_samples,
            median_abs_error=float(np.median(np.abs(found - ratios[pick]))),
            max_diff_vs_attjax=float(np.abs(found - fit.ratios[pick]).max()),
            residual_evaluations=float(np.mean([r.nfev + 5 * r.njev for r in results])),
        )  # fmt: skip
    return with_fit_speedups(rows, rows["attjax fit (batched, PrincipalModel, no guess)"])


# --- B5b: tensor identification from telemetry --------------------------------------
B5B_SIGMA = 1e-5  # rad/s, the gyro noise


def b5b_problem(n, n_samples, seed=55):
    """B6's bodies (full tensors) measured by a biased gyro (~1e-4 rad/s per axis, noise
    ``B5B_SIGMA``) at ``n_samples`` uneven times (spacings of 1, 1.3, 1.7 and 3 s) with two
    gaps of ~100 s: ``(t, J, omega_obs, bias)``."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.r_[0.0, rng.choice([1.0, 1.3, 1.7, 3.0], n_samples + 200)])
    t = t[((t < 1000) | (t > 1100)) & ((t < 2500) | (t > 2600))][:n_samples]
    J, omega, q = b6_problem(n, seed)
    clean = aj.exact(
        aj.QuaternionState(jnp.asarray(omega), jnp.asarray(q)), aj.InertiaTensor(jnp.asarray(J)), t
    )
    bias = rng.normal(scale=1e-4, size=(n, 3))
    noisy = np.asarray(clean.omega) + bias[:, None, :] + rng.normal(scale=B5B_SIGMA, size=clean.omega.shape)
    return t, J, noisy, bias


def b5b_peer_model(t, omega):
    """attjax's tensor model of the batch (its RK4 blocks, shape only, gyro bias), for a peer
    that fits one body at a time: ``(model, blocks)``, ``blocks = (grid, index)``."""
    from attjax.identification._least_squares import model_step
    from attjax.identification._telemetry import TensorProblem
    from attjax.solvers._integrate import time_blocks

    n, n_t = omega.shape[:2]
    step = min(model_step(omega, t[-1] - t[0], np.full(n, B5B_SIGMA)), t[-1] - t[0])
    every, starts, ends, index = time_blocks(t, float(step))
    return TensorProblem(n_t, 5, True, every), ((starts, ends), index)


def scipy_tensor_fit(omega, theta0, model, blocks, residual, jac):
    """scipy ``least_squares`` (Levenberg-Marquardt) on attjax's own jitted residuals and
    forward-mode Jacobian of one body, from attjax's start."""
    from scipy.optimize import least_squares

    from attjax.identification._telemetry import TensorData

    grid, index = blocks
    data = TensorData(jnp.asarray(omega[None]), jnp.full((1, *omega.shape), 1 / B5B_SIGMA), grid, index=index)
    return least_squares(lambda x: np.asarray(residual(model, jnp.asarray(x), data)), theta0,
                         jac=lambda x: np.asarray(jac(model, jnp.asarray(x), data)), method="lm", x_scale="jac")  # fmt: skip


def scipy_ivp_tensor_fit(t, omega, theta0):
    """What a user would otherwise write: ``least_squares`` with a finite-difference Jacobian on
    a ``solve_ivp`` (DOP853, rtol 1e-10) model of the same parameters (the tensor's shape,
    ``omega0``, the bias), from the same start."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import least_squares

    from attjax.identification._telemetry import theta_to_tensor

    def residual(x):
        J = np.asarray(theta_to_tensor(jnp.asarray(x[None, :5])))[0]
        J_inv = np.linalg.inv(J)

        def rhs(_, w):
            return -J_inv @ np.cross(w, J @ w)

        sol = solve_ivp(rhs, (t[0], t[-1]), x[5:8], method="DOP853", t_eval=t, rtol=1e-10, atol=1e-13)
        return ((sol.y.T + x[8:11] - omega) / B5B_SIGMA).ravel()

    return least_squares(residual, theta0, jac="2-point", x_scale="jac", method="lm")


def b5b_shape_error(tensor, J):
    """The largest error of unit-trace tensors, relative to their largest component."""
    shape = J / np.trace(J, axis1=-2, axis2=-1)[..., None, None]
    return np.abs(tensor - shape).max(axis=(-2, -1)) / np.abs(shape).max(axis=(-2, -1))


def run_b5b(n, n_samples, n_scipy, n_ivp):
    from attjax.identification._telemetry import TensorProblem, linear_start, theta_to_tensor

    t, J, omega, bias = b5b_problem(n, n_samples)
    t0 = time.perf_counter()
    fit = aj.fit(aj.History(t, omega=omega, sigma=B5B_SIGMA), aj.TensorModel())
    cold = time.perf_counter() - t0  # compilation included
    t0 = time.perf_counter()
    fit = aj.fit(aj.History(t, omega=omega, sigma=B5B_SIGMA), aj.TensorModel())
    seconds = time.perf_counter() - t0
    moments, frame = aj.principal_axes(aj.InertiaTensor(jnp.asarray(J)))  # the fit's labelling
    truth = np.asarray(moments.moments[:, 1:] / moments.moments[:, :1])
    angles = np.asarray(aj.attitude_error(jnp.asarray(fit.principal_axes), frame))
    z = np.concatenate([(fit.ratios - truth) / fit.ratio_errors, angles / fit.principal_axis_errors], 1)
    z = z[~fit.degenerate]  # the confident fits' z-scores
    rows = {
        "attjax fit (batched, TensorModel, no guess)": dict(
            seconds_per_fit=seconds / n, seconds_per_fit_with_compilation=cold / n, fits=n, samples=len(t),
            converged=float(fit.converged.mean()), degenerate=float(fit.degenerate.mean()),
            median_shape_error=float(np.median(b5b_shape_error(fit.tensor, J))),
            within_3_sigma=float(np.mean(np.abs(z) < 3)), z_std=float(np.std(z)),
            median_bias_error=float(np.median(np.abs(fit.gyro_bias - bias))),
        )
    }  # fmt: skip
    model, blocks = b5b_peer_model(t, omega)
    layout = TensorProblem(len(t), 5, True, 1)

    @functools.partial(jax.jit, static_argnums=0)
    def residual(model, x, data):
        return model.residuals(x[None], data)[0]

    jac = jax.jit(jax.jacfwd(residual, argnums=1), static_argnums=0)
    pick = np.linspace(0, n - 1, n_scipy).astype(int)
    starts = {i: linear_start(layout, t, omega[i], {})[0] for i in pick}
    scipy_tensor_fit(omega[0], starts[pick[0]], model, blocks, residual, jac)  # compiled: not timed
    peers = {
        "scipy least_squares on attjax's jitted model": (
            pick, lambda i: scipy_tensor_fit(omega[i], starts[i], model, blocks, residual, jac)),
        "scipy least_squares + solve_ivp (2-point Jacobian)": (
            pick[:n_ivp], lambda i: scipy_ivp_tensor_fit(t, omega[i], starts[i])),
    }  # fmt: skip
    for name, (subset, fit_one) in peers.items():
        t0 = time.perf_counter()
        results = [fit_one(i) for i in subset]
        elapsed = time.perf_counter() - t0
        found = np.asarray(theta_to_tensor(jnp.asarray(np.stack([r.x[:5] for r in results]))))
        rows[name] = dict(
            seconds_per_fit=elapsed / len(subset), fits=len(subset), samples=len(t),
            median_shape_error=float(np.median(b5b_shape_error(found, J[subset]))),
            max_diff_vs_attjax=float(np.abs(found - fit.tensor[subset]).max()),
            residual_evaluations=float(np.mean([r.nfev for r in results])),
        )  # fmt: skip
    return with_fit_speedups(rows, rows["attjax fit (batched, TensorModel, no guess)"])


# --- B6: torqued gyrostats with full tensors -----------------------------------------
B6_ORBIT = dict(radius=7.0e6, inclination=0.9, raan=0.4, arg_lat0=0.2)
B6_ROTOR = np.array([0.0, 0.0, 0.002])  # kg m^2 rad/s, about a tenth of J omega


def b6_problem(n, seed=6):
    """``n`` bodies: principal moments near (0.9, 1.0, 0.5) (kg m^2) turned by random rotations
    of up to ~0.4 rad (products of inertia), tumbling at ~0.02 rad/s, random attitudes."""
    rng = np.random.default_rng(seed)
    moments = np.stack([rng.uniform(0.8, 0.95, n), np.ones(n), rng.uniform(0.4, 0.6, n)], -1)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    angle = rng.uniform(0.0, 0.4, (n, 1, 1))
    K = np.zeros((n, 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    K -= np.swapaxes(K, 1, 2)
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    J = np.einsum("nji,nj,njk->nik", R, moments, R)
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

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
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
    return rows


# --- B10: where the splittings start to win -------------------------------------------
B10_FAMILIES = ("Strang", "Blanes-Moan", "Yoshida rotations")


def run_b10(n, quick):
    """B10: the crossover. B8's tumbler (its tensor, its rate direction) at 0.1 rad/s over 1e4,
    1e5 and 1e6 s, and at rates down to 0.003 rad/s over 1e6 s: ``epsilon / omega^2`` from 4e-4
    to 0.4, with ``epsilon = 3 n_orbit^2`` the gravity-gradient torque's scale (--quick: 1e4
    and 1e5 s, and 0.01 rad/s over 1e5 s). Steps are fractions of the tumbling period, as in
    B8. Returns, per point, each splitting family's best error ratio to RK4 at equal wall
    time (above 1 it wins)."""
    if quick:
        points = [(0.1, 1e4), (0.1, 1e5), (0.01, 1e5)]
    else:
        points = [(0.1, 1e4), (0.1, 1e5)] + [(rate, 1e6) for rate in (0.1, 0.03, 0.01, 0.003)]
    scales = (1, 2) if quick else (0.5, 1, 2, 4)
    results = {}
    for rate, horizon in points:
        orbit, inertia, state = wp_tumblers(n, rate)
        epsilon = 3 * float(orbit.mean_motion) ** 2
        base = 2 * np.pi / rate / 12
        # RK4 also at finer steps, so that its wall times span the splittings' (which cost more a step)
        ours = [(f"RK4 h={base / 4 * k:.3g}", aj.RK4(), base / 4 * k) for k in (1 / 16, 1 / 4, *scales)]
        ours += [(f"Strang h={base / 4 * k:.3g}", aj.Splitting("strang"), base / 4 * k) for k in scales]
        ours += [(f"Blanes-Moan h={base * k:.3g}", aj.Splitting(), base * k) for k in scales]
        ours += [(f"Yoshida rotations h={base / 4 * k:.3g}", aj.Splitting("yoshida", free_flow="rotations"),
                  base / 4 * k) for k in scales]  # fmt: skip
        key = f"rate {rate:g} rad/s, {horizon:.0e} s"
        print(f"  {key} (epsilon / omega^2 = {epsilon / rate**2:.1e})", flush=True)
        rows = wp_case(state, inertia, orbit, horizon, ours, [])
        advantage = {}
        for family in B10_FAMILIES:
            subset = {k: r for k, r in rows.items() if k.startswith("RK4") or k.rsplit(" ", 1)[0] == family}
            advantage[family] = {m: wp_advantage(subset, m) for m in ("state_error", "jacobi_error")}
        results[key] = dict(rate=rate, horizon=horizon, epsilon_over_omega2=epsilon / rate**2, rows=rows,
                            advantage_vs_rk4=advantage)  # fmt: skip
    return results


def run_b11(n, horizons):
    """B11: B10's 0.1 rad/s tumbler over long horizons. RK4 at three steps, Strang at its
    coarsest step of B10 and Blanes-Moan at 4x that. Below 1e8 s also RK4 at a 4x finer step,
    and the state error against RK4 at 1/64 of the tumbling period on body 0, its own error
    bounded by a run at twice the step. At 1e8 s the Jacobi integral only: no reference is
    affordable there (B8's Dopri8 at rtol 1e-12 takes 2.4 s per body over 1e6 s)."""
    rate = 0.1
    orbit, inertia, state = wp_tumblers(n, rate)
    base = 2 * np.pi / rate / 12
    results = {}
    for horizon in horizons:
        scales = (1, 2, 4) if horizon >= 1e8 else (1 / 4, 1, 4)
        methods = [(f"RK4 h={base / 4 * k:.3g}", aj.RK4(), base / 4 * k) for k in scales]
        methods += [(f"Strang h={base:.3g}", aj.Splitting("strang"), base)]
        methods += [(f"Blanes-Moan h={4 * base:.3g}", aj.Splitting(), 4 * base)]
        key = f"tumbler {horizon:.0e} s"
        print(f"  {key}", flush=True)
        # RK4's error grows faster than the horizon (its energy drifts), so past 1e7 s even
        # 1/64 of the period is no reference: the state error is measured below 1e8 s only
        reference = wp_rk4_reference(state, inertia, orbit, horizon, base / 64) if horizon < 1e8 else False
        rows = wp_case(state, inertia, orbit, horizon, methods, [], reference=reference)
        advantage = {}
        for family in ("Strang", "Blanes-Moan"):
            subset = {k: r for k, r in rows.items() if k.startswith(("RK4", family))}
            advantage[family] = {m: wp_advantage(subset, m) for m in ("state_error", "jacobi_error")}
        results[key] = dict(rows=rows, advantage_vs_rk4=advantage)
        print(f"    best error ratio to RK4 at equal wall time: {advantage} (None: out of RK4's range)")
    return results


def run_b11_libration(n, horizon, dt=200.0):
    """B8's gravity-gradient libration over ``horizon`` at steps of ``dt`` (where RK4 drifts):
    the Jacobi error (median over the bodies, relative to ``t = 0``) at its worst in the
    first and in the second half of the run, and the quaternion's largest departure from
    unit norm, for RK4 and the splittings."""
    orbit, problems = wp_problems(n)
    state, inertia = problems["libration"]
    n_steps = int(round(horizon / dt / 100)) * 100
    t = np.arange(101) * (n_steps // 100) * (horizon / n_steps)
    rows = {}
    for label, solver in (
        ("RK4", aj.RK4()),
        ("Strang", aj.Splitting("strang")),
        ("Blanes-Moan", aj.Splitting()),
    ):
        traj = aj.propagate(state, inertia, dt=horizon / n_steps, n_steps=n_steps, saveat=aj.SaveAt(every=n_steps // 100),
                               torque=aj.GravityGradient(orbit), solver=solver).ys  # fmt: skip
        E = np.asarray(aj.jacobi_integral(traj, inertia, orbit, jnp.asarray(t)))
        error = np.median(np.abs(E / E[:, :1] - 1), axis=0)
        rows[label] = dict(
            jacobi_error_first_half=float(error[:51].max()), jacobi_error_second_half=float(error[50:].max()),
            unit_norm_error=float(np.abs(np.linalg.norm(np.asarray(traj.q), axis=-1) - 1).max()),
        )  # fmt: skip
        print(f"    libration, h = {dt:g} s: {label:12s} Jacobi error {rows[label]['jacobi_error_first_half']:8.1e}"
              f" (first half), {rows[label]['jacobi_error_second_half']:8.1e} (second half);"
              f"  ||q| - 1| <= {rows[label]['unit_norm_error']:.1e}", flush=True)  # fmt: skip
    return rows


def report_b11(horizons, quick, figure, libration=True):
    print("\nB11: long horizons, 64 tumblers and 64 librating bodies, float64")
    horizons = (1e5,) if quick else horizons
    results = run_b11(64, horizons)
    wp_figure({key: point["rows"] for key, point in results.items()}, figure)
    print(f"  wrote {figure} (the tumbler's panels)")
    for horizon in horizons if libration else ():
        print(f"  libration {horizon:.0e} s")
        results[f"libration {horizon:.0e} s"] = run_b11_libration(64, horizon)
    return results


def report_b10(n, steps, repeats, quick):
    print("\nB10: crossover of the splittings and RK4, 64 tumblers under gravity gradient, float64")
    results = run_b10(64, quick)
    text = lambda x: "   -   " if x is None else f"{x:7.3g}"  # noqa: E731
    print(f"  {'point':28s} {'eps/w^2':>8s}  " + "  ".join(f"{f:>17s}" for f in B10_FAMILIES))
    print(f"  {'':28s} {'':8s}  " + "  ".join(f"{'attitude  Jacobi':>17s}" for _ in B10_FAMILIES))
    for key, point in results.items():
        cells = "  ".join(
            f"{text(a['state_error'])} {text(a['jacobi_error'])}    "
            for a in point["advantage_vs_rk4"].values()
        )
        print(f"  {key:28s} {point['epsilon_over_omega2']:8.1e}  {cells}")
    print("  (each family's best error ratio to RK4 at equal wall time: above 1 the splitting wins)")
    return results


# --- B9: reverse mode over a long scan ----------------------------------------------
def run_b9(n, steps, repeats):
    """Derivatives of a loss on the final states of ``n`` bodies after ``steps`` RK4 steps of
    1 s, in their ``Iy``: reverse mode checkpointed (``propagate``'s default) and plain
    (``checkpoint=False``), and forward mode (one ``jvp``, whose tangent of ones gives the
    same gradient, as each body depends on its own ``Iy`` only). Memory is the compiled
    program's (XLA's buffers: arguments, outputs and temporaries)."""
    Iy = jnp.linspace(0.8, 1.0, n) * IX
    state0 = aj.QuaternionState(
        jnp.tile(jnp.array([0.0246, 0.01, 0.003]), (n, 1)), jnp.tile(jnp.array([0.0, 0.0, 0.0, 1.0]), (n, 1))
    )

    def loss(Iy, checkpoint=True):
        traj = aj.propagate(
            state0,
            aj.Inertia(IX, Iy, IZ),
            dt=DT,
            n_steps=steps,
            saveat=aj.SaveAt(every=steps),
            checkpoint=checkpoint,
        ).ys
        return jnp.sum(traj.omega[:, -1] ** 2) + jnp.sum(traj.q[:, -1, :3])

    programs = {
        "forward (the loss)": jax.jit(loss),
        "reverse, checkpointed": jax.jit(jax.grad(loss)),
        "reverse, plain (checkpoint=False)": jax.jit(jax.grad(functools.partial(loss, checkpoint=False))),
        "forward mode (jvp)": jax.jit(lambda Iy: jax.jvp(loss, (Iy,), (jnp.ones_like(Iy),))[1]),
    }
    rows, values = {}, {}
    for name, program in programs.items():
        t0 = time.perf_counter()
        compiled = program.lower(Iy).compile()
        compile_s = time.perf_counter() - t0
        memory = compiled.memory_analysis()
        used = memory.argument_size_in_bytes + memory.output_size_in_bytes + memory.temp_size_in_bytes
        values[name] = jax.block_until_ready(compiled(Iy))
        seconds = best_time(lambda c=compiled: jax.block_until_ready(c(Iy)), repeats)
        rows[name] = dict(
            seconds=seconds, memory_bytes=int(used), compile_seconds=compile_s, bodies=n, steps=steps
        )
    forward = rows["forward (the loss)"]["seconds"]
    gradient = values["reverse, plain (checkpoint=False)"]
    for name, row in rows.items():
        row["cost_vs_forward"] = row["seconds"] / forward
        if name not in ("forward (the loss)", "reverse, plain (checkpoint=False)"):  # jvp: the sum
            reference = jnp.sum(gradient) if name == "forward mode (jvp)" else gradient
            row["max_relative_diff_vs_plain"] = float(
                jnp.max(jnp.abs(values[name] - reference)) / jnp.max(jnp.abs(reference))
            )
    return rows


# --- driver -------------------------------------------------------------------------
def run_b7(n, steps, repeats):
    """B7: the cost of the splittings' exact free flow, per body-step against RK4 in one run:
    ``n`` tumblers of B6 (full tensors, and the same bodies in their principal frames) under
    gravity gradient, no rotor (exact kicks), ``steps`` steps of 1 s, final state only. A
    Strang step is one free flow and two kicks, a Blanes-Moan step six free flows and seven
    kicks; ``cost_per_free_flow`` divides the step's cost by RK4's and by the free flows."""
    J, omega, q = b6_problem(n)
    orbit = aj.CircularOrbit(**B6_ORBIT)
    torque = aj.GravityGradient(orbit)
    state0 = aj.QuaternionState(jnp.asarray(omega), jnp.asarray(q))
    principal = aj.Inertia(*(jnp.asarray(x) for x in np.linalg.eigvalsh(J).T))
    rows = {}
    for label, inertia in (("tensor", aj.InertiaTensor(jnp.asarray(J))), ("principal", principal)):
        for name, solver, flows in (("RK4", aj.RK4(), 0), ("Strang", aj.Splitting("strang"), 1),
                                    ("Blanes-Moan", aj.Splitting(), 6),
                                    ("Strang rotations", aj.Splitting("strang", free_flow="rotations"), 1)):  # fmt: skip

            def call(inertia=inertia, solver=solver):
                out = aj.propagate(
                    state0,
                    inertia,
                    dt=1.0,
                    n_steps=steps,
                    saveat=aj.SaveAt(every=steps),
                    torque=torque,
                    solver=solver,
                )
                return jax.block_until_ready(out)

            t0 = time.perf_counter()
            call()
            first = time.perf_counter() - t0
            seconds = best_time(call, repeats)
            row = dict(rate=n * steps / seconds, seconds=seconds, compile_seconds=first - seconds, bodies=n,
                       steps=steps, free_flows_per_step=flows)  # fmt: skip
            rk4 = rows.get(f"{label} RK4", row)
            row["cost_vs_rk4_step"] = rk4["rate"] / row["rate"]
            if flows:
                row["cost_per_free_flow"] = row["cost_vs_rk4_step"] / flows
            rows[f"{label} {name}"] = row
    return rows


WP_ORBIT = dict(radius=7.0e6, inclination=0.9, raan=0.4, arg_lat0=0.2)


def wp_problems(n):
    """B8's two cases, ``n`` bodies each (rates spread by 1e-3 relative, for the batch):
    a tumbler with products of inertia turning about once a minute (debris, a dead
    satellite: ``epsilon / omega^2 = n_orbit^2 / omega^2 ~ 1e-4``), and a gravity-gradient
    libration about the stable equilibrium (roll 0.1, pitch 0.3, yaw 0.1 rad; the torque
    dominates)."""
    orbit, tensor, tumbler = wp_tumblers(n)
    spread = 1 + 1e-3 * np.linspace(0, 1, n)[:, None]

    def rotation(axis, angle):
        c, s = np.cos(angle), np.sin(angle)
        i, j = [k for k in range(3) if k != axis]
        R = np.eye(3)
        R[i, i], R[j, j], R[i, j], R[j, i] = c, c, s, -s
        return R

    A_BO = rotation(0, 0.1) @ rotation(1, 0.3) @ rotation(2, 0.1)
    A = A_BO @ np.asarray(orbit.frame(0.0))
    omega = A_BO @ np.array([0.0, -float(orbit.mean_motion), 0.0])
    libration = aj.QuaternionState(jnp.asarray(omega * spread), jnp.tile(aj.matrix_to_quaternion(A), (n, 1)))
    return orbit, {
        "tumbler": (tumbler, tensor),
        "libration": (libration, aj.Inertia(0.9, 1.0, 0.5)),
    }


def wp_tumblers(n, rate=0.1):
    """B8's orbit, its tumbler's tensor (products of inertia) and ``n`` tumblers at ``rate``
    rad/s about one direction, their rates spread by 1e-3 relative."""
    J, _, _ = b6_problem(1, seed=8)
    direction = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    spread = 1 + 1e-3 * np.linspace(0, 1, n)[:, None]
    state = aj.QuaternionState(
        jnp.asarray(rate * direction * spread), jnp.tile(jnp.array([0.0, 0, 0, 1]), (n, 1))
    )
    return aj.CircularOrbit(**WP_ORBIT), aj.InertiaTensor(jnp.asarray(J[0])), state


def wp_methods(case, quick, only=None):
    """(label, solver, step) for attjax and (label, diffrax solver, rtol) for diffrax; ``only``:
    label prefixes to keep (RK4 always stays, as the others are compared with it)."""
    base = 60.0 / 12 if case == "tumbler" else 400.0  # steps as fractions of the fastest period
    scales = (1, 2) if quick else (0.5, 1, 2, 4)
    rotations = dict(free_flow="rotations")
    ours = [(f"RK4 h={base / 4 * k:g}", aj.RK4(), base / 4 * k) for k in scales]
    ours += [(f"Strang h={base / 4 * k:g}", aj.Splitting("strang"), base / 4 * k) for k in scales]
    ours += [(f"Blanes-Moan h={base * k:g}", aj.Splitting(), base * k) for k in scales]  # steps: see run_b8
    ours += [(f"Strang rotations h={base / 8 * k:g}", aj.Splitting("strang", **rotations), base / 8 * k)
             for k in scales]  # fmt: skip
    ours += [(f"Yoshida rotations h={base / 4 * k:g}", aj.Splitting("yoshida", **rotations), base / 4 * k)
             for k in scales]  # fmt: skip
    theirs = [(f"diffrax {name} rtol={rtol:g}", name, rtol) for name in ("Tsit5", "Dopri8")
              for rtol in ((1e-6, 1e-9) if quick else (1e-6, 1e-8, 1e-10, 1e-12))]  # fmt: skip
    if only:
        keep = lambda label: label.startswith(("RK4", *only))  # noqa: E731
        ours, theirs = [m for m in ours if keep(m[0])], [m for m in theirs if keep(m[0])]
    return ours, theirs


def run_b8(n, horizons, quick, only=None, cases=None):
    """B8: work-precision. For each case and horizon, the state error at the horizon (body 0,
    against diffrax ``Dopri8`` at rtol 1e-13) and the Jacobi-integral error there (median over
    the batch, from its value at ``t = 0``; no reference needed) against wall time per body,
    for RK4 and the splittings at several steps and diffrax ``Tsit5`` / ``Dopri8`` (vmapped, the
    same vector field, PID control) at several tolerances. ``cases``: the problems to run
    (default both)."""
    orbit, problems = wp_problems(n)
    results = {}
    for case, (state, inertia) in problems.items():
        if cases and case not in cases:
            continue
        ours, theirs = wp_methods(case, quick, only)
        for horizon in horizons:
            key = f"{case} {horizon:.0e} s"
            print(f"  {key}", flush=True)
            results[key] = wp_case(state, inertia, orbit, horizon, ours, theirs)
    return results


def wp_case(state, inertia, orbit, horizon, ours, theirs, reference=True):
    """The diagram's points of one case and horizon: ``ours`` as ``(label, solver, step)``,
    ``theirs`` as ``(label, diffrax solver name, rtol)``; ``reference=False``: no DOP853
    reference run, and no state error (the Jacobi error needs none); ``reference=(A, bound)``:
    body 0's attitude matrix at the horizon from elsewhere, and a bound on its error."""
    n = state.omega.shape[0]
    torque = aj.GravityGradient(orbit)
    A_ref = None
    if reference is True:
        reference = wp_dopri8_reference(state, inertia, torque, horizon)
    if reference:
        A_ref, bound = reference
    rows = {} if A_ref is None else {"reference_check": dict(attitude_error_bound=bound)}
    for label, solver, dt in ours:
        n_steps = max(100, int(round(horizon / dt / 100)) * 100)  # 100 samples, the last at the horizon
        traj, seconds = wp_timed(state, inertia, horizon / n_steps, n_steps, torque, solver)
        rows[label] = wp_row(traj, seconds, n, inertia, orbit, horizon, A_ref, n_steps)
        wp_print(label, rows[label])
    for label, name, rtol in theirs:
        bodies = min(n, 8)
        traj, seconds, steps = wp_diffrax(state, inertia, torque, horizon, name, rtol, bodies)
        rows[label] = wp_row(traj, seconds, bodies, inertia, orbit, horizon, A_ref, steps)
        wp_print(label, rows[label])
    return rows


@functools.cache
def wp_diffrax_solver(name, rtol):
    """A jitted, vmapped diffrax solve of the quaternion vector field (PID control)."""
    import diffrax

    field = diffrax.ODETerm(aj.vector_field(aj.QuaternionState))
    solver = getattr(diffrax, name)()

    @jax.jit
    def solve(omega, q, inertia, torque, horizon):
        def one(omega, q):
            sol = diffrax.diffeqsolve(
                field, solver, 0.0, horizon, None, aj.QuaternionState(omega, q),
                args=aj.Dynamics(inertia, torque=torque), saveat=diffrax.SaveAt(t0=True, t1=True),
                stepsize_controller=diffrax.PIDController(rtol=rtol, atol=rtol * 1e-3, dtmin=1e-3),
                max_steps=None, throw=False,
            )  # fmt: skip
            return sol.ys.omega, sol.ys.q, sol.stats["num_accepted_steps"]

        return jax.vmap(one)(omega, q)

    return solve


def wp_dopri8_reference(state, inertia, torque, horizon):
    """Body 0's attitude matrix at the horizon by diffrax ``Dopri8`` at rtol 1e-13, and its
    distance from a run at rtol 1e-12, which bounds the reference's own error."""
    A = [
        np.asarray(aj.attitude_matrix(wp_diffrax(state, inertia, torque, horizon, "Dopri8", rtol, 1)[0]))[
            0, -1
        ]
        for rtol in (1e-13, 1e-12)
    ]
    bound = float(np.abs(A[1] - A[0]).max())
    print(f"    reference (Dopri8 rtol 1e-13) differs from rtol 1e-12 by {bound:.1e}", flush=True)
    return A[0], bound


def wp_rk4_reference(state, inertia, orbit, horizon, dt):
    """Body 0's attitude matrix at the horizon by RK4 at steps of ``dt`` (where a DOP853 run is
    out of reach), and its distance from a run at ``2 dt``: that bounds its own error, about
    1/15 of it for RK4's ``h^4``. One body costs about 0.7 us a step."""
    one = jax.tree.map(lambda x: x[:1], state)
    A = []
    for h in (2 * dt, dt):
        n_steps = int(round(horizon / h))
        t0 = time.perf_counter()
        traj = aj.propagate(one, inertia, dt=horizon / n_steps, n_steps=n_steps, saveat=aj.SaveAt(every=n_steps),
                               torque=aj.GravityGradient(orbit)).ys  # fmt: skip
        A.append(np.asarray(aj.attitude_matrix(traj))[0, -1])
        print(
            f"    reference: RK4 h={horizon / n_steps:.3g}, body 0, {time.perf_counter() - t0:.0f} s",
            flush=True,
        )
    bound = float(np.abs(A[1] - A[0]).max())
    print(f"    reference at h={dt:.3g} differs from h={2 * dt:.3g} by {bound:.1e}", flush=True)
    return A[1], bound


def wp_diffrax(state, inertia, torque, horizon, name, rtol, bodies):
    """The states at 0 and ``horizon`` of the first ``bodies``, the seconds taken (compiled
    beforehand on a short run) and the most steps any body took."""
    solve = wp_diffrax_solver(name, rtol)
    args = (state.omega[:bodies], state.q[:bodies], inertia, torque)
    jax.block_until_ready(solve(*args, jnp.asarray(horizon / 1000)))
    t0 = time.perf_counter()
    omega, q, steps = jax.block_until_ready(solve(*args, jnp.asarray(horizon)))
    return state.replace(omega=omega, q=q), time.perf_counter() - t0, int(np.max(steps))  # |q| != 1 kept


def wp_timed(state, inertia, dt, n_steps, torque, solver):
    """The states at 0 and after ``n_steps``, and the seconds the run took without its
    compilation (``n_steps`` is static, so each run is a program of its own): a run shorter
    than 30 s is timed again, compiled; a longer one has the compile time of the same loop
    body (a run of two saved samples: its first call less its second) subtracted."""
    every = max(1, n_steps // 100)
    run = functools.partial(
        aj.propagate, state, inertia, dt=dt, torque=torque, solver=solver, saveat=aj.SaveAt(every=every)
    )

    def timed(n):
        t0 = time.perf_counter()
        traj = jax.block_until_ready(run(n_steps=n)).ys
        return traj, time.perf_counter() - t0

    traj, first = timed(n_steps)
    if first < 30:
        seconds = timed(n_steps)[1]
    else:
        compile_and_run, run_only = timed(2 * every)[1], timed(2 * every)[1]
        seconds = first - (compile_and_run - run_only)
    ends = slice(None, None, traj.q.shape[1] - 1)
    return traj.replace(omega=traj.omega[:, ends], q=traj.q[:, ends]), seconds


def wp_row(traj, seconds, bodies, inertia, orbit, horizon, A_ref, steps):
    """One point of the diagram: ``traj`` holds the states at 0 and at the horizon."""
    A = np.asarray(aj.attitude_matrix(traj))
    E = np.asarray(aj.jacobi_integral(traj, inertia, orbit, jnp.array([0.0, horizon])))
    return dict(
        seconds_per_body=seconds / bodies, bodies=bodies, steps=steps,
        state_error=None if A_ref is None else float(np.abs(A[0, -1] - A_ref).max()),
        jacobi_error=float(np.median(np.abs(E[:, -1] / E[:, 0] - 1))),
    )  # fmt: skip


def wp_print(label, row):
    attitude = "" if row["state_error"] is None else f"  attitude error {row['state_error']:8.1e}"
    print(
        f"    {label:30s} {row['seconds_per_body']:9.2e} s/body{attitude}"
        f"  Jacobi error {row['jacobi_error']:8.1e}  ({row['steps']} steps)",
        flush=True,
    )


def wp_figure(results, path):
    """Log-log work-precision panels: state and Jacobi error against seconds per body."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(results)
    fig, axes = plt.subplots(2, len(keys), figsize=(4.2 * len(keys), 7), squeeze=False)
    styles = {
        "RK4": "o-",
        "Strang": "s-",
        "Blanes-Moan": "^-",
        "Strang rotations": "s:",
        "Yoshida rotations": "v:",
        "diffrax Tsit5": "x--",
        "diffrax Dopri8": "+--",
    }
    for column, key in enumerate(keys):
        for row, metric in enumerate(("state_error", "jacobi_error")):
            ax = axes[row, column]
            for family, style in styles.items():
                points = sorted(
                    (r["seconds_per_body"], max(r[metric], 1e-17))
                    for label, r in results[key].items()
                    if label.rsplit(" ", 1)[0] == family and r[metric] is not None
                )
                if points:
                    ax.loglog(*zip(*points, strict=True), style, label=family)
            bound = results[key].get("reference_check", {}).get("attitude_error_bound")
            if row == 0 and bound is not None:  # below this line the reference cannot tell
                ax.axhline(bound, color="grey", linestyle=":", label="reference's own error (bound)")
            ax.set_title(key, fontsize=9)
            ax.set_xlabel("wall time per body (s)")
            ax.set_ylabel("attitude error at the horizon" if row == 0 else "Jacobi integral error")
            ax.grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def wp_advantage(rows, metric):
    """The splittings' best error ratio to RK4 at equal wall time per body: RK4's error
    interpolated (log-log) at each splitting point within RK4's range of times; ``None``
    where no splitting point falls in that range. Above 1, the splitting wins. RK4 runs that
    diverged (not finite) are left out, which favours RK4."""
    rk4 = sorted(
        (r["seconds_per_body"], r[metric])
        for label, r in rows.items()
        if label.startswith("RK4") and r[metric] is not None and np.isfinite(r[metric])
    )
    if not rk4:
        return None
    times, errors = (np.log(np.array(x)) for x in zip(*rk4, strict=True))
    ratios = [
        np.exp(np.interp(np.log(r["seconds_per_body"]), times, errors)) / r[metric]
        for label, r in rows.items()
        if label.startswith(("Strang", "Blanes-Moan", "Yoshida"))
        and r[metric] is not None
        and times[0] <= np.log(r["seconds_per_body"]) <= times[-1]
    ]
    return max(ratios) if ratios else None


def comma_list(text, item=str.strip):
    """The non-empty comma-separated items of ``text``, each through ``item``."""
    return [item(x) for x in text.split(",") if x.strip()]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps and subsets: under a minute")
    parser.add_argument("--bodies", type=int, default=10_000)
    parser.add_argument("--steps", type=int, default=2_000)
    parser.add_argument("--json", type=pathlib.Path, default=pathlib.Path("bench.json"))
    parser.add_argument(
        "--figure", type=pathlib.Path, default=pathlib.Path("work_precision.png"), help="B8's diagram"
    )
    parser.add_argument("--horizons", default="1e6,1e8", help="B8's horizons in seconds (--quick: 1e5)")
    parser.add_argument(
        "--methods", default="", help="B8: comma-separated label prefixes to run besides RK4 (default: all)"
    )
    parser.add_argument("--b11-horizons", default="1e7,1e8", help="B11's horizons in seconds (--quick: 1e5)")
    parser.add_argument("--no-libration", action="store_true", help="B11: the tumbler only")
    parser.add_argument("--b12-baseline", help="B12: also measure this commit (a worktree), in the same run")
    parser.add_argument(
        "--problems", default="", help="B8: comma-separated subset of tumbler,libration (default: both)"
    )
    parser.add_argument(
        "--cases", default=",".join(CASES), help=f"comma-separated subset of {','.join(CASES)}"
    )
    args = parser.parse_args(argv)
    canonical = {case.upper(): case for case in CASES}
    cases = comma_list(args.cases, lambda c: canonical.get(c.strip().upper(), c.strip()))
    unknown = sorted(set(cases) - set(CASES))
    if unknown:
        parser.error(f"unknown cases {unknown}; choose from {CASES}")

    n, steps = args.bodies, args.steps
    repeats = 2 if args.quick else 5
    # Peers that are slow run on fewer steps or bodies; their rate is per body-step, so it
    # extrapolates linearly (stated in the table).
    numpy_steps = max(10, steps // (20 if args.quick else 4))
    diffrax_bodies = n // 10 if args.quick else n
    scipy_bodies = 3 if args.quick else 20
    Iy, y0 = problem(n)

    results = {
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "cpu_count": os.cpu_count(),
            "python": sys.version.split()[0],
            "jax": jax.__version__,
            "jax_devices": [str(d) for d in jax.devices()],
        },
        "config": {"bodies": n, "steps": steps, "dt": DT, "dtype": "float64", "quick": args.quick},
        "cases": {},
    }
    with tempfile.TemporaryDirectory() as tmp:
        kernel, c_note = build_c_kernel(pathlib.Path(tmp))
        if kernel is None:
            print(f"native C kernel skipped: {c_note}")
        for case, save_every in (("B1", steps), ("B2", 10)):
            if case not in cases:
                continue
            rows = {}
            print(
                f"\n{case}: {n} bodies x {steps} steps, save every {save_every} ({'final only' if save_every == steps else 'decimated'})"
            )
            seconds, reference, compile_s = run_attjax(Iy, y0, steps, save_every, repeats)
            rows["attjax"] = dict(
                rate=n * steps / seconds, seconds=seconds, compile_seconds=compile_s, bodies=n, steps=steps
            )

            sub_save = save_every if save_every < numpy_steps else numpy_steps
            seconds, _ = run_numpy(Iy, y0, numpy_steps, sub_save)
            rows["numpy"] = dict(rate=n * numpy_steps / seconds, seconds=seconds, bodies=n, steps=numpy_steps)

            dsub = slice(0, n, n // diffrax_bodies)
            seconds, final = run_diffrax(Iy[dsub], y0[dsub], steps, save_every, max(1, repeats // 2))
            rows["diffrax"] = dict(
                rate=len(final) * steps / seconds,
                seconds=seconds,
                bodies=len(final),
                steps=steps,
                max_diff_vs_attjax=float(np.abs(final - reference[dsub]).max()),
            )

            ssub = np.linspace(0, n - 1, scipy_bodies).astype(int)
            seconds, final = run_scipy(Iy[ssub], y0[ssub], steps, save_every)
            rows["scipy_dop853"] = dict(
                rate=scipy_bodies * steps / seconds,
                seconds=seconds,
                bodies=scipy_bodies,
                steps=steps,
                max_diff_vs_attjax=float(np.abs(final - reference[ssub]).max()),
            )

            if kernel is not None:
                seconds, final = run_c(kernel, Iy, y0, steps, save_every, repeats)
                rows["native_c"] = dict(
                    rate=n * steps / seconds,
                    seconds=seconds,
                    bodies=n,
                    steps=steps,
                    compiler=c_note,
                    threads=os.environ.get("OMP_NUM_THREADS", os.cpu_count()),
                    max_diff_vs_attjax=float(np.abs(final - reference).max()),
                )
            ours = rows["attjax"]["rate"]
            for row in rows.values():
                row["attjax_speedup"] = ours / row["rate"]
            print(
                f"  {'implementation':14s} {'body-steps/s':>13s} {'attjax is':>10s}  {'max |diff|':>10s}  measured on"
            )
            for name, row in rows.items():
                diff = row.get("max_diff_vs_attjax")
                print(
                    f"  {name:14s} {row['rate']:13.3e} {row['attjax_speedup']:9.2f}x  "
                    f"{'-' if diff is None else f'{diff:.1e}':>10s}  {row['bodies']} bodies x {row['steps']} steps"
                )
            if "native_c" in rows:
                rows["attjax"]["fraction_of_native_c"] = ours / rows["native_c"]["rate"]
                print(
                    f"  attjax reaches {rows['attjax']['fraction_of_native_c']:.1%} of the native C kernel;"
                    f" compile time {rows['attjax']['compile_seconds']:.2f} s (excluded)"
                )
            results["cases"][case] = rows
    for case in CASES[2:]:
        if case not in cases:
            continue
        if case == "B11":
            horizons = tuple(comma_list(args.b11_horizons, float))
            figure = args.figure.with_name(args.figure.stem + "_long" + args.figure.suffix)
            results["cases"][case] = report_b11(horizons, args.quick, figure, not args.no_libration)
        elif case == "B12":
            results["cases"][case] = report_b12(n, steps, repeats, args.quick, args.b12_baseline)
        elif case == "B8":
            horizons = (1e5,) if args.quick else tuple(comma_list(args.horizons, float))
            only, problems = comma_list(args.methods) or None, comma_list(args.problems) or None
            results["cases"][case] = report_b8(horizons, args.quick, args.figure, only, problems)
        else:
            results["cases"][case] = RUNNERS[case](n, steps, repeats, args.quick)
    args.json.write_text(json.dumps(results, indent=2))
    print(f"\nwrote {args.json}")


def report_b3(n, steps, repeats, quick):
    b3_iy, b3_steps = (200, 500) if quick else (1_000, steps)
    print(
        f"\nB3: sweep of {b3_iy * 100} bodies (Iy/Ix x rate ratio) x {b3_steps} steps, summaries every 10 steps"
    )
    rows = run_b3(b3_iy, 100, b3_steps, max(1, repeats // 2), None if quick else 1_000)
    for name, row in rows.items():
        extra = "".join(
            f"  {k} {row[k]:.3g}"
            for k in ("cost_vs_bare", "trajectory_bytes", "chunk_size", "peak_rss_gib")
            if k in row
        )
        print(f"  {name:36s} {row['rate']:11.3e} body-steps/s  sweep is {row['sweep_speedup']:5.2f}x{extra}")
    print(
        f"  summaries cost {rows['attjax sweep (summaries)']['cost_vs_bare']:.2f}x the bare propagation (target <= 1.3x)"
    )
    return rows


def report_b4(n, steps, repeats, quick):
    b4_bodies, b4_times = (1_000, 1_000) if quick else (10_000, 1_000)
    print(f"\nB4: exact solution, {b4_bodies} bodies x {b4_times} times (t = 0, 10, ... s), float64")
    rows = run_b4(b4_bodies, b4_times, max(1, repeats // 2))
    for name, row in rows.items():
        extra = row.get("max_attitude_diff_vs_exact")
        print(
            f"  {name:22s} {row['rate']:11.3e} states/s"
            + ("" if extra is None else f"   max |dA| vs exact {extra:.1e}")
        )
    print(
        f"  gradient (d/dIy of a loss over all rates) costs {rows['attjax exact']['gradient_cost_vs_forward']:.2f}x"
        f" the forward evaluation (over rates and attitudes"
        f" {rows['attjax exact']['state_gradient_cost_vs_forward']:.2f}x), a jvp"
        f" {rows['attjax exact']['jvp_cost_vs_forward']:.2f}x; target 1e7 states/s"
    )
    return rows


def report_b5(n, steps, repeats, quick):
    b5_n, b5_scipy = (100, 2) if quick else (1_000, 5)
    print(
        f"\nB5: fit(History, PrincipalModel()), {b5_n} satellites x 2,000 samples (1 s, gyro noise 1e-5 rad/s), no initial guess"
    )
    rows = run_b5(b5_n, 2_000, b5_scipy)
    for name, row in rows.items():
        extra = "".join(
            f"  {k} {row[k]:.3g}"
            for k in ("median_abs_error", "max_diff_vs_attjax", "within_3_sigma")
            if k in row
        )
        print(
            f"  {name:46s} {row['seconds_per_fit'] * 1e3:9.2f} ms/fit  attjax is {row['attjax_speedup']:7.1f}x"
            f" ({row['attjax_speedup_with_compilation']:.1f}x counting its compilation){extra}"
        )
    return rows


def report_b5b(n, steps, repeats, quick):
    b5b_n, b5b_scipy, b5b_ivp = (100, 2, 1) if quick else (1_000, 5, 2)
    print(
        f"\nB5b: fit(History, TensorModel()), {b5b_n} satellites with full tensors x 2,000 uneven samples with"
        f" gaps (1-3 s), gyro bias ~1e-4 and noise {B5B_SIGMA:g} rad/s, no initial guess"
    )
    rows = run_b5b(b5b_n, 2_000, b5b_scipy, b5b_ivp)
    for name, row in rows.items():
        extra = "".join(
            f"  {k} {row[k]:.3g}"
            for k in ("median_shape_error", "max_diff_vs_attjax", "within_3_sigma", "z_std")
            if k in row
        )
        print(
            f"  {name:50s} {row['seconds_per_fit'] * 1e3:9.2f} ms/fit  attjax is {row['attjax_speedup']:7.1f}x"
            f" ({row['attjax_speedup_with_compilation']:.1f}x counting its compilation){extra}"
        )
    print(
        "  target: 2x scipy least_squares driving the same jitted model one body at a time, from the same start"
    )
    return rows


def report_b6(n, steps, repeats, quick):
    b6_n, b6_steps = (1_000, 1_000) if quick else (n, 6_000)
    subsets = dict(diffrax=100 if quick else 1_000, numpy=b6_n, numpy_steps=50 if quick else 300,
                   basilisk=2 if quick else 5)  # fmt: skip
    print(
        f"\nB6: {b6_n} bodies with full tensors, a rotor momentum and gravity gradient on a circular orbit,"
        f" {b6_steps} RK4 steps of 1 s, final state only, float64"
    )
    rows = run_b6(b6_n, b6_steps, max(1, repeats // 2), subsets)
    print(
        f"  {'implementation':26s} {'body-steps/s':>13s} {'attjax is':>10s}  {'max |diff|':>10s}  measured on"
    )
    for name, row in rows.items():
        diff = row.get("max_diff_vs_attjax", row.get("max_attitude_diff_vs_attjax_rigid"))
        print(
            f"  {name:26s} {row['rate']:13.3e} {row['attjax_speedup']:9.1f}x  "
            f"{'-' if diff is None else f'{diff:.1e}':>10s}  {row['bodies']} bodies x {row['steps']} steps"
        )
    ours = rows["attjax"]
    print(
        f"  attjax runs at {ours['fraction_of_b1']:.1%} of the torque-free B1 rate ({ours['b1_rate']:.3e}) in this run;"
        f" compile time {ours['compile_seconds']:.2f} s (excluded); targets: 20x diffrax, 1000x Basilisk"
    )
    return rows


def report_b7(n, steps, repeats, quick):
    b7_n, b7_steps = (1_000, 200) if quick else (n, 1_000)
    print(
        f"\nB7: splitting solvers against RK4, {b7_n} tumblers under gravity gradient (no rotor),"
        f" {b7_steps} steps of 1 s, float64"
    )
    rows = run_b7(b7_n, b7_steps, max(1, repeats // 2))
    for name, row in rows.items():
        extra = (
            f"  {row['cost_per_free_flow']:5.1f}x RK4 per free flow" if "cost_per_free_flow" in row else ""
        )
        print(
            f"  {name:22s} {row['rate']:11.3e} body-steps/s  step costs {row['cost_vs_rk4_step']:6.1f}x RK4's"
            f"{extra}  (compile {row['compile_seconds']:.1f} s)"
        )
    print("  target: one free flow at most 10x one RK4 step")
    return rows


def report_b8(horizons, quick, figure, only=None, cases=None):
    bodies = 64
    print(
        f"\nB8: work-precision, {bodies} bodies per case, horizons {', '.join(f'{h:.0e}' for h in horizons)} s"
    )
    results = run_b8(bodies, horizons, quick, only, cases)
    for key, rows in results.items():
        state, jacobi = wp_advantage(rows, "state_error"), wp_advantage(rows, "jacobi_error")
        text = lambda x: "no overlap" if x is None else f"{x:.3g}x"  # noqa: E731
        print(
            f"  {key}: best splitting / RK4 at equal wall time: attitude {text(state)}, Jacobi {text(jacobi)}"
        )
        rows["splitting_advantage"] = dict(state_error=state, jacobi_error=jacobi)
    wp_figure({k: {label: r for label, r in v.items() if label != "splitting_advantage"} for k, v in results.items()},
              figure)  # fmt: skip
    print(f"  wrote {figure}; target: 10x on the Jacobi error at 1e8 s on the tumbler")
    return results


def report_b9(n, steps, repeats, quick):
    b9_n, b9_steps = (8, 100_000) if quick else (8, 1_000_000)
    print(f"\nB9: derivatives in Iy over {b9_steps} RK4 steps, {b9_n} bodies, final state loss, float64")
    rows = run_b9(b9_n, b9_steps, max(1, repeats // 2))
    for name, row in rows.items():
        diff = row.get("max_relative_diff_vs_plain")
        print(
            f"  {name:34s} {row['seconds']:8.3f} s  {row['cost_vs_forward']:6.1f}x forward"
            f"  memory {row['memory_bytes'] / 2**20:9.1f} MiB"
            + ("" if diff is None else f"  vs plain reverse {diff:.1e}")
        )
    return rows


def report_b12(n, steps, repeats, quick, baseline=None):
    """B12, the first call's latency in fresh processes (``scripts/first_call.py``)."""
    import first_call

    return first_call.run_b12(baseline)


CASES = ("B1", "B2", "B3", "B4", "B5", "B5b", "B6", "B7", "B8", "B9", "B10", "B11", "B12")
RUNNERS = {
    "B3": report_b3,
    "B4": report_b4,
    "B5": report_b5,
    "B5b": report_b5b,
    "B6": report_b6,
    "B7": report_b7,
    "B9": report_b9,
    "B10": report_b10,
}


if __name__ == "__main__":
    main()
