"""Fit the inertia of a body to a measured spin history: the ratios Iy/Ix and Iz/Ix, or the whole
tensor in the gyro frame (--tensor).

    attjax fit DATA.csv [--sigma 1e-5] [--plot fit.png]
    attjax fit DATA.csv --tensor [--no-bias] [--scale-factors] [--disturbance] [--huber]
    attjax fit DATA.csv --orbit RADIUS INCLINATION RAAN ARG_LAT0  # gravity gradient
    attjax fit DATA.csv --tle TLE.txt --epoch ISO [--fit-dipole [--field dipole]]
    attjax fit DATA.csv --orbit-elements A E I RAAN ARGP M0 --epoch ISO [--fit-dipole]

DATA.csv has a header and the columns t,p,q,r (s, rad/s) and/or q1,q2,q3,q4 (scalar-last
attitude quaternions, inertial to body), optionally h1,h2,h3 (the wheels' momentum in body
axes, N m s) and tau1,tau2,tau3 (a known body torque, N m); attitudes without rates, wheels
and torques imply --tensor. Both fits take any increasing t, gaps included; the tensor fit
estimates a gyro bias when there are rates (and, with
--scale-factors, the gyro's scale factors; with --disturbance, an unknown constant body
torque; with --huber, it uses Huber's loss and lists the outliers; with --orbit, the
gravity gradient of a circular orbit, radius in m and angles in degrees, the argument of
latitude at t = 0, which needs attitudes; with --tle, the orbit of a two-line element set
(SGP4, t in s after --epoch, a UTC instant), or with --orbit-elements a Keplerian orbit with
J2, a in m and the angles in degrees at t = 0; with --fit-dipole, a residual magnetic
dipole fixed in the body, in IGRF-14 at degree 13, or --field dipole for its centred dipole).
Prints the estimates
with their standard errors and writes a figure of the fit against the data with residuals
(and, for a tensor, one of the principal axes in the body frame). With
neither wheels nor known torques only the ratios (the tensor's shape) are identifiable:
scaling the inertia changes nothing observable.
"""

import argparse
import dataclasses
import pathlib
import sys

import jax.numpy as jnp
import numpy as np

import attjax as aj
from attjax.cli import add_cache_option, enable_x64, use_cache


def report(fit):
    if fit.tensor is not None:
        return tensor_report(fit)
    lines = []
    for name, value, error in zip(
        fit.parameters, np.r_[fit.ratios, fit.omega0], fit.standard_errors, strict=False
    ):
        unit = "" if "/" in name else " rad/s"
        lines.append(f"  {name:8s} = {value:.10g} +- {error:.3g}{unit}")
    corr = fit.ratio_covariance[0, 1] / np.prod(fit.ratio_errors)
    lines.append(f"  correlation(Iy/Ix, Iz/Ix) = {corr:.3f}")
    if fit.q0 is not None:
        errors = np.array2string(fit.standard_errors[5:], precision=3)
        lines.append(
            f"  attitude quaternion at t0 = {np.array2string(fit.q0, precision=8)} (errors {errors} rad)"
        )
    lines.append(f"  {residuals(fit)}; {fit.iterations} iterations, {verdict(fit)}")
    if fit.recovered:
        lines.append("  the first fit stopped in a local minimum; multiple shooting found this one")
    if fit.message:
        lines.append(f"  {'DEGENERATE' if fit.degenerate else 'WARNING'}: {fit.message}")
    return "\n".join(lines)


def verdict(fit):
    return "converged" if fit.converged else "NOT converged"


def residuals(fit):
    """The residuals' rms and the noise, of the rates and of the attitudes."""
    parts = (
        []
        if fit.residual_rms is None
        else [f"rate residual rms {fit.residual_rms:.3g} rad/s (noise sigma {fit.sigma:.3g})"]
    )
    if fit.attitude_rms is not None:
        parts.append(
            f"attitude residual rms {fit.attitude_rms:.3g} rad (noise sigma {fit.sigma_attitude:.3g})"
        )
    return ", ".join(parts)


def tensor_report(fit):
    errors = np.sqrt(np.diagonal(fit.tensor_covariance))
    scale = "kg m^2" if fit.scale_observable else "unit trace: the scale is not observable"
    lines = [f"  inertia tensor in the gyro frame ({scale}):"]
    error = np.zeros((3, 3))
    for k, (a, b) in enumerate(((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))):
        error[a, b] = error[b, a] = errors[k]
    for row, row_errors in zip(fit.tensor, error, strict=True):
        lines.append("    " + "  ".join(f"{v: .8g} +- {e:.2g}" for v, e in zip(row, row_errors, strict=True)))
    for k, (moment, error) in enumerate(zip(fit.principal_moments, fit.principal_moment_errors, strict=True)):
        lines.append(f"  principal moment {k + 1} = {moment:.8g} +- {error:.2g}")
    axes = np.asarray(aj.quaternion_to_matrix(fit.principal_axes))  # rows: the principal axes in body axes
    for k in range(3):
        lines.append(
            f"  principal axis {k + 1} (body frame) = {np.array2string(axes[k], precision=6)} "
            f"+- {fit.principal_axis_errors[k]:.2g} rad"
        )
    per_trace = not fit.scale_observable
    vectors = (
        ("gyro bias", "pqr", fit.gyro_bias, fit.gyro_bias_errors, "rad/s"),
        ("gyro scale factor", "pqr", fit.gyro_scale_factors, fit.gyro_scale_factor_errors, ""),
        ("disturbance torque", "xyz", fit.disturbance_torque, fit.disturbance_torque_errors,
         "per unit trace of the tensor" if per_trace else "N m"),
        ("residual dipole", "xyz", fit.residual_dipole, fit.residual_dipole_errors,
         "A m^2 per kg m^2 of the tensor's trace" if per_trace else "A m^2"),
    )  # fmt: skip
    for label, axes, values, errors, unit in vectors:
        if values is not None:
            lines += [f"  {label} {name} = {v:.4g} +- {e:.2g}" + (f" {unit}" if unit else "")
                      for name, v, e in zip(axes, values, errors, strict=True)]  # fmt: skip
    if fit.q0 is not None:
        at = fit.parameters.index("delta_x")
        errors = np.array2string(fit.standard_errors[at : at + 3], precision=3)
        lines.append(
            f"  attitude quaternion at t0 = {np.array2string(fit.q0, precision=8)} (errors {errors} rad)"
        )
    lines.append(f"  {residuals(fit)}; {fit.iterations} iterations, {verdict(fit)}")
    if fit.outliers is not None:
        at = np.flatnonzero(fit.outliers)
        listed = ", ".join(str(i) for i in at[:20]) + (", ..." if len(at) > 20 else "")
        where = f", at sample indices {listed}" if len(at) else ""
        lines.append(f"  {len(at)} outlier(s) beyond 4.5 sigma{where}")
    if fit.message:
        lines.append(f"  {'DEGENERATE' if fit.degenerate else 'WARNING'}: {fit.message}")
    return "\n".join(lines)


def model_measurements(t, fit, h, tau=None, torque_model=None, dipole=None):
    """The fitted model's measured rates ``(n, 3)`` and attitudes ``(n, 4)`` at ``t`` (with the
    ``torque_model`` it was fitted with, and ``dipole``, the fitted dipole's model)."""
    state0 = aj.QuaternionState(fit.omega0, fit.q0 if fit.q0 is not None else np.array([0.0, 0, 0, 1]))
    if fit.tensor is None:
        traj = aj.exact(state0, fit.inertia, t - t[0])
        return np.asarray(traj.omega), np.asarray(traj.q)
    rotor = None if h is None else aj.CubicSpline(t, h)
    torque = [] if tau is None else [aj.TorqueHistory(t, tau)]
    torque += [] if fit.disturbance_torque is None else [aj.ConstantTorque(body=fit.disturbance_torque)]
    torque += [] if torque_model is None else [torque_model]
    if fit.residual_dipole is not None:
        torque.append(dataclasses.replace(dipole, moment=fit.residual_dipole))
    step = np.diff(t).min() / 4
    traj = aj.propagate(state0, aj.InertiaTensor(fit.tensor), dt=step, saveat=aj.SaveAt(times=t),
                        rotor_momentum=rotor, torque=torque or None).ys  # fmt: skip
    bias = 0.0 if fit.gyro_bias is None else fit.gyro_bias
    scale = 0.0 if fit.gyro_scale_factors is None else fit.gyro_scale_factors
    return (1 + scale) * np.asarray(traj.omega) + bias, np.asarray(traj.q)


def plot_axes(fit, path):
    """The principal axes in the body (gyro) frame, each with its moment."""
    import matplotlib.pyplot as plt

    axes = np.asarray(aj.quaternion_to_matrix(fit.principal_axes))
    fig = plt.figure(figsize=(5.5, 5.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    for k, (color, axis) in enumerate(zip(("C0", "C1", "C2"), axes, strict=True)):
        ax.quiver(0, 0, 0, *axis, color=color, lw=2)
        ax.text(*(1.08 * axis), f"{k + 1}: {fit.principal_moments[k]:.4g}", color=color)
    for k, name in enumerate("xyz"):
        ax.quiver(0, 0, 0, *np.eye(3)[k] * 0.7, color="0.6", lw=1, arrow_length_ratio=0.1)
        ax.text(*(np.eye(3)[k] * 0.75), name, color="0.4")
    ax.set(xlim=(-1, 1), ylim=(-1, 1), zlim=(-1, 1), xlabel="body x", ylabel="body y", zlabel="body z")
    ax.set_title("principal axes in the gyro frame")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot(t, omega, fit, path, h=None, tau=None, q=None, torque_model=None, dipole=None):
    """The fit against the measured rates, with their residuals, and the attitude residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model, q_model = model_measurements(t, fit, h, tau, torque_model, dipole)
    panels = (["rates", "rate residuals"] if omega is not None else []) + (
        ["attitude"] if q is not None else []
    )
    heights = {"rates": 2, "rate residuals": 1, "attitude": 1}
    ratios = [heights[p] for p in panels]
    size = (9, 2.2 + 1.4 * sum(ratios))
    fig, axes = plt.subplots(len(panels), 1, figsize=size, sharex=True, layout="constrained",
                             gridspec_kw={"height_ratios": ratios}, squeeze=False)  # fmt: skip
    ax = dict(zip(panels, axes[:, 0], strict=True))
    colors = ("C0", "C1", "C2")
    if omega is not None:
        for i, (name, color) in enumerate(zip("pqr", colors, strict=True)):
            ax["rates"].plot(t, omega[:, i], ".", ms=2, color=color, alpha=0.5, label=f"{name} measured")
            ax["rates"].plot(t, model[:, i], "-", lw=1, color="k" if i == 0 else color, label=f"{name} fit")
            ax["rate residuals"].plot(t, omega[:, i] - model[:, i], ".", ms=2, color=color, label=name)
        ax["rates"].set_ylabel("body rate [rad/s]")
        ax["rates"].legend(fontsize=7, ncol=3)
        ax["rate residuals"].set_ylabel("residual [rad/s]")
    if q is not None:
        error = np.asarray(aj.attitude_error(jnp.asarray(q_model), jnp.asarray(q)))
        for i, (name, color) in enumerate(zip("xyz", colors, strict=True)):
            ax["attitude"].plot(t, error[:, i], ".", ms=2, color=color, label=f"about body {name}")
        ax["attitude"].set_ylabel("attitude residual [rad]")
    for name in panels[1:] if omega is not None else panels:
        ax[name].axhline(0, color="k", lw=0.8)
        ax[name].legend(fontsize=7, ncol=3)
    title = (
        f"Iy/Ix = {fit.ratios[0]:.6g} +- {fit.ratio_errors[0]:.2g}, "
        f"Iz/Ix = {fit.ratios[1]:.6g} +- {fit.ratio_errors[1]:.2g}"
    )
    if fit.tensor is not None:
        moments = fit.principal_moments
        title = "principal moments " + ", ".join(f"{m:.5g}" for m in moments) + f" ({title})"
    axes[0, 0].set_title(title, fontsize=9)
    axes[-1, 0].set_xlabel("t [s]")
    fig.savefig(path, dpi=120)
    plt.close(fig)


TLE_SPACING = 30.0  # s between the SGP4 samples of a TLE's orbit: under a metre in LEO


def orbit_of(args, t):
    """``(orbit, description)`` of the orbit options (``None`` without one); ``ValueError`` for
    more than one, or one without the epoch it needs."""
    given = [name for name in ("orbit", "tle", "orbit_elements") if getattr(args, name) is not None]
    if len(given) > 1:
        raise ValueError(f"give one orbit, not {' and '.join('--' + n.replace('_', '-') for n in given)}")
    if args.fit_dipole and not given:
        raise ValueError("--fit-dipole needs the orbit: --tle TLE.txt, --orbit-elements or --orbit")
    if (args.tle is not None or args.fit_dipole) and args.epoch is None:
        raise ValueError("--tle and --fit-dipole need --epoch, the UTC instant of t = 0 (ISO 8601)")
    if args.orbit is not None:
        radius, *angles = args.orbit
        orbit = aj.CircularOrbit(radius, *np.radians(angles))
        return orbit, f"a circular orbit of radius {radius:g} m (period {float(orbit.period):.1f} s)"
    if args.orbit_elements is not None:
        a, e, *angles = args.orbit_elements
        orbit = aj.KeplerOrbit(a, e, *np.radians(angles), j2=aj.EARTH_J2)
        return (
            orbit,
            f"a Keplerian orbit with J2, a = {a:g} m, e = {e:g} (period {float(orbit.period):.1f} s)",
        )
    if args.tle is not None:
        lines = [line.strip() for line in args.tle.read_text().splitlines() if line.strip()]
        lines = [line for line in lines if line[:2] in ("1 ", "2 ")]
        if len(lines) != 2:
            raise ValueError(
                f"{args.tle} must hold one two-line element set (lines 1 and 2), got {len(lines)} lines"
            )
        n = int(np.ceil((t[-1] - t[0]) / TLE_SPACING)) + 3
        samples = t[0] - TLE_SPACING + TLE_SPACING * np.arange(n)
        orbit = aj.EphemerisOrbit.from_tle(*lines, samples, args.epoch)
        return orbit, f"the orbit of {args.tle.name} (SGP4, sampled every {TLE_SPACING:g} s)"
    return None, None


def dipole_field(args):
    """The field of ``--fit-dipole`` (``None`` without it)."""
    if not args.fit_dipole:
        return None
    return aj.IGRF(args.epoch) if args.field == "igrf" else aj.DipoleField(args.epoch)


def main(argv=None):
    enable_x64()
    parser = argparse.ArgumentParser(
        prog="attjax fit",
        description=__doc__.splitlines()[0],
        epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("data", type=pathlib.Path, help="CSV with columns t and p,q,r and/or q1,q2,q3,q4")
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
    parser.add_argument("--tensor", action="store_true", help="fit the whole tensor in the gyro frame")
    parser.add_argument("--no-bias", action="store_true", help="tensor fit: assume no gyro bias")
    parser.add_argument(
        "--disturbance", action="store_true", help="tensor fit: also fit an unknown constant body torque"
    )
    parser.add_argument("--huber", action="store_true", help="tensor fit: Huber's loss, outliers listed")
    parser.add_argument("--scale-factors", action="store_true", help="tensor fit: the gyro's scale factors")
    parser.add_argument(
        "--orbit", type=float, nargs=4, metavar=("RADIUS", "INCLINATION", "RAAN", "ARG_LAT0"),
        help="tensor fit with attitudes: gravity gradient on this circular orbit (m, deg, deg, deg at t = 0)",
    )  # fmt: skip
    parser.add_argument(
        "--tle", type=pathlib.Path, metavar="TLE.txt",
        help="tensor fit with attitudes: gravity gradient on this TLE's orbit (SGP4; needs --epoch)",
    )  # fmt: skip
    parser.add_argument(
        "--orbit-elements", type=float, nargs=6, metavar=("A", "E", "I", "RAAN", "ARGP", "M0"),
        help="tensor fit with attitudes: gravity gradient on this Kepler orbit with J2 (m, -, deg at t = 0)",
    )  # fmt: skip
    parser.add_argument("--epoch", help="the UTC instant of t = 0, ISO 8601 (with --tle, --fit-dipole)")
    parser.add_argument(
        "--fit-dipole",
        action="store_true",
        help="tensor fit: also fit a residual magnetic dipole (needs an orbit)",
    )
    parser.add_argument(
        "--field", choices=("igrf", "dipole"), default="igrf",
        help="--fit-dipole's field: IGRF-14 at degree 13 (default) or its centred dipole",
    )  # fmt: skip
    add_cache_option(parser)
    args = parser.parse_args(argv)
    use_cache(args)
    try:
        history = aj.read_history(args.data, sigma=args.sigma, sigma_attitude=args.sigma_attitude)
        orbit, described = orbit_of(args, history.t)
        gravity = None if orbit is None else aj.GravityGradient(orbit)
        field = dipole_field(args)
        tensor_options = args.tensor or args.disturbance or args.huber or args.scale_factors or gravity
        model = aj.default_model(history)
        if tensor_options or isinstance(model, aj.TensorModel):
            if args.guess is not None:
                raise ValueError("the tensor fit takes no --guess (it needs none)")
            model = aj.TensorModel(gyro_bias=not args.no_bias and history.has_rates,
                                   scale_factors=args.scale_factors, disturbance=args.disturbance,
                                   loss=aj.Huber() if args.huber else None, torque_model=gravity,
                                   dipole_field=field, orbit=None if field is None else orbit)  # fmt: skip
        else:
            model = aj.PrincipalModel(ratios_guess=args.guess)
        fit = aj.fit(history, model)
        dipole = getattr(model, "residual_dipole", None)  # the fitted dipole's field and orbit
    except ValueError as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    t, omega, q = history.t, history.omega, history.q
    h, tau = (None if x is None else x[1] for x in (history.rotor_momentum, history.torque))
    print(
        f"{args.data}: {len(t)} samples over {t[-1] - t[0]:g} s{' with attitudes' if q is not None else ''}"
    )
    if gravity is not None:
        print(f"  gravity gradient on {described}")
    if field is not None:
        name = "IGRF-14 at degree 13" if args.field == "igrf" else "the centred dipole"
        print(f"  a residual dipole in {name}, t = 0 at {args.epoch}")
    print(report(fit), flush=True)  # the answer first: the figures compile their own programs
    figure = args.plot or args.data.with_name(args.data.stem + "_fit.png")
    plot(t, omega, fit, figure, h, tau, q, gravity, dipole)
    print(f"figure: {figure}")
    if fit.tensor is not None:
        axes_figure = figure.with_name(figure.stem + "_axes.png")
        plot_axes(fit, axes_figure)
        print(f"figure: {axes_figure}")
    return fit


if __name__ == "__main__":
    sys.exit(0 if main() is not None else 1)
