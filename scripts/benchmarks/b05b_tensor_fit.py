"""B5b: ``fit`` with a ``TensorModel`` on 1,000 full tensors with a gyro bias at 2,000 uneven times
with gaps, no guess, against scipy ``least_squares`` per body: on a ``solve_ivp`` model, and
(Levenberg-Marquardt) driving attjax's own jitted model and forward-mode Jacobian one body at
a time, from the same start."""

import time

import jax.numpy as jnp
import numpy as np

import attjax as aj

from .b05_principal_fit import with_fit_speedups
from .b06_torqued import b6_problem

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


def scipy_tensor_fit(problem):
    """scipy ``least_squares`` (Levenberg-Marquardt) on attjax's own jitted residuals and
    forward-mode Jacobian of one body (``problem``, a one-body ``aj.LeastSquaresProblem``), from
    attjax's start."""
    from scipy.optimize import least_squares

    return least_squares(lambda x: np.asarray(problem.residuals(x[None]))[0], problem.start[0],
                         jac=lambda x: np.asarray(problem.jacobian(x[None]))[0], method="lm", x_scale="jac")  # fmt: skip


def scipy_ivp_tensor_fit(t, omega, problem):
    """What a user would otherwise write: ``least_squares`` with a finite-difference Jacobian on
    a ``solve_ivp`` (DOP853, rtol 1e-10) model of the same parameters (the tensor's shape,
    ``omega0``, the bias: ``problem.estimates`` reads them), from the same start."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import least_squares

    def residual(x):
        estimates = problem.estimates(x[None])
        J = np.asarray(estimates["tensor"])[0]
        J_inv = np.linalg.inv(J)

        def rhs(_, w):
            return -J_inv @ np.cross(w, J @ w)

        omega0, bias = (np.asarray(estimates[k])[0] for k in ("omega0", "gyro_bias"))
        sol = solve_ivp(rhs, (t[0], t[-1]), omega0, method="DOP853", t_eval=t, rtol=1e-10, atol=1e-13)
        return ((sol.y.T + bias - omega) / B5B_SIGMA).ravel()

    return least_squares(residual, problem.start[0], jac="2-point", x_scale="jac", method="lm")


def b5b_shape_error(tensor, J):
    """The largest error of unit-trace tensors, relative to their largest component."""
    shape = J / np.trace(J, axis1=-2, axis2=-1)[..., None, None]
    return np.abs(tensor - shape).max(axis=(-2, -1)) / np.abs(shape).max(axis=(-2, -1))


def run_b5b(n, n_samples, n_scipy, n_ivp):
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
    pick = np.linspace(0, n - 1, n_scipy).astype(int)
    problem = aj.least_squares_problem(aj.History(t, omega=omega, sigma=B5B_SIGMA), aj.TensorModel())
    one = {i: problem.take([i]) for i in pick}
    scipy_tensor_fit(one[pick[0]])  # compiled: not timed
    peers = {
        "scipy least_squares on attjax's jitted model": (pick, lambda i: scipy_tensor_fit(one[i])),
        "scipy least_squares + solve_ivp (2-point Jacobian)": (
            pick[:n_ivp], lambda i: scipy_ivp_tensor_fit(t, omega[i], one[i])),
    }  # fmt: skip
    for name, (subset, fit_one) in peers.items():
        t0 = time.perf_counter()
        results = [fit_one(i) for i in subset]
        elapsed = time.perf_counter() - t0
        found = np.asarray(problem.estimates(np.stack([r.x for r in results]))["tensor"])
        rows[name] = dict(
            seconds_per_fit=elapsed / len(subset), fits=len(subset), samples=len(t),
            median_shape_error=float(np.median(b5b_shape_error(found, J[subset]))),
            max_diff_vs_attjax=float(np.abs(found - fit.tensor[subset]).max()),
            residual_evaluations=float(np.mean([r.nfev for r in results])),
        )  # fmt: skip
    return with_fit_speedups(rows, rows["attjax fit (batched, TensorModel, no guess)"])


def report(options):
    quick = options.quick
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
