"""Fit the inertia ratios Iy/Ix and Iz/Ix of a torque-free body to a measured spin history.

    python scripts/fit_inertia.py DATA.csv [--sigma 1e-5] [--plot fit.png]

DATA.csv has a header and the columns t,p,q,r (s, rad/s; uniform t), optionally
q1,q2,q3,q4 (scalar-last attitude quaternions). Prints the ratios and the initial state
with their standard errors, and writes a plot of the fit against the data with residuals.
Only the ratios are identifiable: scaling the inertia changes nothing observable.
"""

import argparse
import csv
import pathlib
import sys

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import attjax as aj  # noqa: E402
from attjax._identify import uniform_grid_problem  # noqa: E402

RATE_COLUMNS = ("t", "p", "q", "r")
QUATERNION_COLUMNS = ("q1", "q2", "q3", "q4")


class DataError(ValueError):
    """Malformed input, with the file, line or column it is about."""


def read_history(path):
    """``(t, omega (n, 3), q (n, 4) or None)`` from a CSV file, checked line by line."""
    path = pathlib.Path(path)
    try:
        handle = path.open(newline="")
    except OSError as error:
        raise DataError(f"{path}: cannot read ({error.strerror})") from None
    with handle:
        reader = csv.reader(handle)
        header = [h.strip() for h in next(reader, [])]
        missing = [c for c in RATE_COLUMNS if c not in header]
        if missing:
            raise DataError(
                f"{path}: missing column(s) {', '.join(missing)} (header: {','.join(header) or 'empty'})"
            )
        partial = [c for c in QUATERNION_COLUMNS if c in header]
        if partial and len(partial) < 4:
            absent = [c for c in QUATERNION_COLUMNS if c not in header]
            raise DataError(f"{path}: quaternion columns are incomplete: missing {', '.join(absent)}")
        columns = RATE_COLUMNS + (QUATERNION_COLUMNS if partial else ())
        index = [header.index(c) for c in columns]
        rows = []
        for line, row in enumerate(reader, start=2):
            if not row or all(not cell.strip() for cell in row):
                continue
            if len(row) < len(header):
                raise DataError(f"{path}, line {line}: {len(row)} values for {len(header)} columns")
            values = []
            for name, i in zip(columns, index, strict=True):
                try:
                    value = float(row[i])
                except ValueError:
                    raise DataError(f"{path}, line {line}, column {name}: not a number: {row[i]!r}") from None
                if not np.isfinite(value):
                    raise DataError(f"{path}, line {line}, column {name}: not finite: {row[i]!r}")
                values.append(value)
            rows.append((line, values))
    if len(rows) < 10:
        raise DataError(f"{path}: {len(rows)} samples; a fit needs at least 10")
    lines = np.array([line for line, _ in rows])
    data = np.array([values for _, values in rows])
    t = data[:, 0]
    problem, i, step = uniform_grid_problem(t)
    if problem == "order":
        raise DataError(f"{path}, line {lines[i]}: t = {t[i]:g} does not increase (previous {t[i - 1]:g})")
    if problem == "spacing":
        gap = t[i] - t[i - 1]
        raise DataError(f"{path}, line {lines[i]}: t is not uniform: step {gap:g} s, mean step {step:g} s")
    q = None
    if partial:
        q = data[:, 4:8]
        norm = np.linalg.norm(q, axis=1)
        bad = np.abs(norm - 1) > 1e-6
        if bad.any():
            k = int(np.argmax(bad))
            raise DataError(f"{path}, line {lines[k]}: quaternion norm {norm[k]:.9g} is not 1")
    return t, data[:, 1:4], q


def report(fit):
    lines = []
    for name, value, error in zip(
        fit.parameters, np.r_[fit.ratios, fit.omega0], fit.standard_errors, strict=False
    ):
        unit = "" if "/" in name else " rad/s"
        lines.append(f"  {name:6s} = {value:.10g} +- {error:.3g}{unit}")
    corr = fit.ratio_covariance[0, 1] / np.prod(fit.ratio_errors)
    lines.append(f"  correlation(Iy/Ix, Iz/Ix) = {corr:.3f}")
    if fit.q0 is not None:
        errors = np.array2string(fit.standard_errors[5:], precision=3)
        lines.append(
            f"  attitude quaternion at t0 = {np.array2string(fit.q0, precision=8)} (errors {errors} rad)"
        )
    lines.append(
        f"  residual rms {fit.residual_rms:.3g} rad/s (noise sigma {fit.sigma:.3g})"
        + ("" if fit.attitude_rms is None else f", attitude {fit.attitude_rms:.3g} rad")
        + f"; {fit.iterations} iterations, {'converged' if fit.converged else 'NOT converged'}"
    )
    if fit.message:
        lines.append(f"  {'DEGENERATE' if fit.degenerate else 'WARNING'}: {fit.message}")
    return "\n".join(lines)


def plot(t, omega, fit, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    state0 = aj.QuaternionState(fit.omega0, fit.q0 if fit.q0 is not None else np.array([0.0, 0, 0, 1]))
    model = np.asarray(aj.exact(state0, fit.inertia, t - t[0]).omega)
    fig, (top, bottom) = plt.subplots(
        2, 1, figsize=(9, 6.4), sharex=True, layout="constrained", gridspec_kw={"height_ratios": [2, 1]}
    )
    for i, (name, color) in enumerate(zip("pqr", ("C0", "C1", "C2"), strict=True)):
        top.plot(t, omega[:, i], ".", ms=2, color=color, alpha=0.5, label=f"{name} measured")
        top.plot(t, model[:, i], "-", lw=1, color="k" if i == 0 else color, label=f"{name} fit")
        bottom.plot(t, omega[:, i] - model[:, i], ".", ms=2, color=color, label=name)
    top.set_ylabel("body rate [rad/s]")
    top.set_title(
        f"Iy/Ix = {fit.ratios[0]:.6g} +- {fit.ratio_errors[0]:.2g}, "
        f"Iz/Ix = {fit.ratios[1]:.6g} +- {fit.ratio_errors[1]:.2g}"
    )
    top.legend(fontsize=7, ncol=3)
    bottom.axhline(0, color="k", lw=0.8)
    bottom.set_ylabel("residual [rad/s]")
    bottom.set_xlabel("t [s]")
    bottom.legend(fontsize=7, ncol=3)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="fit_inertia.py",
        description=__doc__.splitlines()[0],
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("data", type=pathlib.Path, help="CSV with columns t,p,q,r [,q1,q2,q3,q4]")
    parser.add_argument("--sigma", type=float, help="gyro noise, rad/s (default: from the residuals)")
    parser.add_argument(
        "--sigma-attitude", type=float, help="attitude noise, rad (default: from the residuals)"
    )
    parser.add_argument(
        "--guess", type=float, nargs=2, metavar=("IY_IX", "IZ_IX"), help="initial ratios (optional)"
    )
    parser.add_argument(
        "--plot", type=pathlib.Path, help="figure of the fit and residuals (default: DATA_fit.png)"
    )
    args = parser.parse_args(argv)
    try:
        t, omega, q = read_history(args.data)
        fit = aj.fit_inertia(
            t, omega, q, sigma=args.sigma, sigma_attitude=args.sigma_attitude, ratios_guess=args.guess
        )
    except ValueError as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    print(
        f"{args.data}: {len(t)} samples over {t[-1] - t[0]:g} s{' with attitudes' if q is not None else ''}"
    )
    print(report(fit))
    figure = args.plot or args.data.with_name(args.data.stem + "_fit.png")
    plot(t, omega, fit, figure)
    print(f"figure: {figure}")
    return fit


if __name__ == "__main__":
    sys.exit(0 if main() is not None else 1)
