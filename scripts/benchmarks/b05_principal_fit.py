"""B5: ``fit`` with a ``PrincipalModel`` on 1,000 noisy 2,000-sample histories at once, no guess,
against scipy ``least_squares`` (finite-difference Jacobian) on a ``solve_ivp`` model for a
few of them, from ratios 10% off and from attjax's own start."""

import time

import jax.numpy as jnp
import numpy as np

import attjax as aj

from .common import IX, IZ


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
    problem = aj.least_squares_problem(aj.History(t, omega=omega[pick]))
    start = {k: np.asarray(v) for k, v in problem.estimates(problem.start).items()}
    attjax_start = dict(zip(pick, zip(start["ratios"], start["omega0"], strict=True), strict=True))

    starts = {
        "scipy least_squares + solve_ivp (attjax's data-driven start)": lambda i: attjax_start[i],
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


def report(options):
    quick = options.quick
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
