"""B1 and B2: torque-free propagation. float64 quaternion + rates, 10,000 bodies with Iy/Ix evenly
in [0.8, 1.0], Iz/Ix = 0.10307/0.39499, the seed's rates, identity attitude, 2,000 RK4 steps of
1 s; B1 keeps the final state, B2 every 10th.

Peers: numpy RK4 vectorised over the batch, diffrax (vmapped ``diffeqsolve``, a classical RK4
tableau at a constant step), scipy ``solve_ivp`` DOP853 (rtol 1e-10) looped over a few bodies,
and the physical limit, a C kernel compiled here (``gcc -O3 -march=native -fopenmp``: SIMD over
the bodies, threads over blocks). Slow peers run fewer steps or bodies; rates are per
body-step, and each peer's final state is compared with attjax's."""

import ctypes
import os
import pathlib
import shutil
import subprocess
import tempfile
import time
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

import attjax as aj

from .common import DT, IX, IZ, best_time, print_rate_table, problem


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


def build_c_kernel(workdir, source=C_SOURCE, symbol="rk4_batch", n_arrays=5, scalars=(0, 0, 0, 1)):
    """Compile ``source`` with gcc into a shared library in ``workdir`` and return its function
    ``symbol`` (arguments: ``scalars``, 0 for a long and 1 for a double, then ``n_arrays``
    pointers to doubles) and the command, or ``(None, why)`` where gcc is missing or fails."""
    gcc = shutil.which("gcc")
    if gcc is None:
        return None, "no gcc on PATH"
    src, lib = workdir / f"{symbol}.c", workdir / f"lib{symbol}.so"
    src.write_text(source)
    cmd = [gcc, "-O3", "-march=native", "-fopenmp", "-shared", "-fPIC", str(src), "-o", str(lib)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        return None, f"gcc failed: {done.stderr.strip()[:300]}"
    kernel = getattr(ctypes.CDLL(str(lib)), symbol)
    kernel.argtypes = [(ctypes.c_long, ctypes.c_double)[k] for k in scalars] + [c_pointer] * n_arrays
    return kernel, " ".join(cmd[:5])


c_pointer = ctypes.POINTER(ctypes.c_double)


def as_c(array):
    """A C pointer to a contiguous float64 array (keep the array alive while it is used)."""
    return array.ctypes.data_as(c_pointer)


def run_c(kernel, Iy, y0, steps, save_every, repeats):
    n = len(Iy)
    coeffs = [np.ascontiguousarray(x) for x in ((Iy - IZ) / IX, (IZ - IX) / Iy, (IX - Iy) / IZ)]
    out = np.empty((steps // save_every, 7, n))
    state = {}

    def call():
        y = np.ascontiguousarray(y0.T)
        kernel(n, steps, save_every, DT, *(as_c(c) for c in coeffs), as_c(y), as_c(out))
        state["y"] = y

    seconds = best_time(call, repeats)
    return seconds, state["y"].T


def report(case, options):
    """B1 (final state only) or B2 (every 10th state saved): attjax and each peer, side by side."""
    n, steps, repeats, quick = options.bodies, options.steps, options.repeats, options.quick
    save_every = steps if case == "B1" else 10
    # Peers that are slow run on fewer steps or bodies; their rate is per body-step, so it
    # extrapolates linearly (stated in the table).
    numpy_steps = max(10, steps // (20 if quick else 4))
    diffrax_bodies = n // 10 if quick else n
    scipy_bodies = 3 if quick else 20
    Iy, y0 = problem(n)
    rows = {}
    kind = "final only" if save_every == steps else "decimated"
    print(f"\n{case}: {n} bodies x {steps} steps, save every {save_every} ({kind})")
    seconds, reference, compile_s = run_attjax(Iy, y0, steps, save_every, repeats)
    rows["attjax"] = dict(
        rate=n * steps / seconds, seconds=seconds, compile_seconds=compile_s, bodies=n, steps=steps
    )

    sub_save = save_every if save_every < numpy_steps else numpy_steps
    seconds, _ = run_numpy(Iy, y0, numpy_steps, sub_save)
    rows["numpy"] = dict(rate=n * numpy_steps / seconds, seconds=seconds, bodies=n, steps=numpy_steps)

    dsub = slice(0, n, n // diffrax_bodies)
    seconds, final = run_diffrax(Iy[dsub], y0[dsub], steps, save_every, max(1, repeats // 2))
    rows["diffrax"] = dict(rate=len(final) * steps / seconds, seconds=seconds, bodies=len(final), steps=steps,
                           max_diff_vs_attjax=float(np.abs(final - reference[dsub]).max()))  # fmt: skip

    ssub = np.linspace(0, n - 1, scipy_bodies).astype(int)
    seconds, final = run_scipy(Iy[ssub], y0[ssub], steps, save_every)
    rows["scipy_dop853"] = dict(rate=scipy_bodies * steps / seconds, seconds=seconds, bodies=scipy_bodies,
                                steps=steps, max_diff_vs_attjax=float(np.abs(final - reference[ssub]).max()))  # fmt: skip

    with tempfile.TemporaryDirectory() as tmp:
        kernel, c_note = build_c_kernel(pathlib.Path(tmp))
        if kernel is None:
            print(f"  native C kernel skipped: {c_note}")
        else:
            seconds, final = run_c(kernel, Iy, y0, steps, save_every, repeats)
            rows["native_c"] = dict(rate=n * steps / seconds, seconds=seconds, bodies=n, steps=steps, compiler=c_note,
                                    threads=os.environ.get("OMP_NUM_THREADS", os.cpu_count()),
                                    max_diff_vs_attjax=float(np.abs(final - reference).max()))  # fmt: skip
    ours = rows["attjax"]["rate"]
    for row in rows.values():
        row["attjax_speedup"] = ours / row["rate"]
    print_rate_table(rows)
    if "native_c" in rows:
        rows["attjax"]["fraction_of_native_c"] = ours / rows["native_c"]["rate"]
        print(
            f"  attjax reaches {rows['attjax']['fraction_of_native_c']:.1%} of the native C kernel;"
            f" compile time {rows['attjax']['compile_seconds']:.2f} s (excluded)"
        )
    return rows
