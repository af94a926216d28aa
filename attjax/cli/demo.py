"""Reproduce the seed paper's figures 1-4 (plus a precession case) and print its checks.

    attjax demo --out figures        # or: make demo, python scripts/reproduce_paper.py

Writes PNG files into ``--out`` and prints each check the seed reports, with its
measured value. Runs in float64.
"""

import argparse
import pathlib

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

import attjax as aj
from attjax import paper
from attjax.cli import add_cache_option, enable_x64, use_cache
from attjax.plotting import plot_andoyer, plot_precession, plot_quaternion, plot_rates

PRECESSION_R0 = 0.02  # rad/s: r0 != 0 makes the spin axis precess about the symmetry axis


def run_case(asymmetric, r0, horizon, dt):
    state0, inertia = paper.seed_case(asymmetric=asymmetric, r0=r0)
    n = round(horizon / dt)
    solution = aj.propagate(state0, inertia, dt=dt, n_steps=n)
    t, traj = solution.ts, solution.ys
    closed = None if asymmetric else aj.axisymmetric_quaternion(state0, inertia, t)
    return state0, inertia, t, traj, closed


def check(label, text):
    print(f"  {label:<30s} {text}")


def main(argv=None):
    enable_x64()
    matplotlib.use("Agg")
    parser = argparse.ArgumentParser(prog="attjax demo", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("figures"))
    parser.add_argument("--horizon", type=float, default=3000.0, help="seconds (default 3000)")
    parser.add_argument("--dt", type=float, default=1.0, help="RK4 step in seconds (default 1)")
    add_cache_option(parser)
    args = parser.parse_args(argv)
    use_cache(args)
    args.out.mkdir(parents=True, exist_ok=True)
    written = []

    def figure(ax_or_fig, name):
        fig = getattr(ax_or_fig, "figure", ax_or_fig)
        fig.savefig(args.out / name, dpi=130)
        plt.close(fig)
        written.append(args.out / name)

    def norm_error(traj):
        return f"max | |q| - 1 | = {np.abs(aj.quaternion_norm(traj) - 1).max():.2e}"

    # Figures 1-2: axisymmetric body, the seed's initial conditions (r0 = 0).
    _, _, t, traj, closed = run_case(False, None, args.horizon, args.dt)
    title = "axisymmetric (Iy = Ix)"
    figure(
        plot_quaternion(t, traj, reference=closed, title=f"Fig. 1: quaternion, {title}"),
        "fig1_quaternion_axisymmetric.png",
    )
    figure(
        plot_rates(t, traj, reference=closed, title=f"Fig. 2: spin velocity, {title}"),
        "fig2_rates_axisymmetric.png",
    )
    print(f"Axisymmetric case (seed figs. 1-2), RK4 dt = {args.dt:g} s over {args.horizon:g} s:")
    check("q3 stays constant:", f"max |q3 - q3(0)| = {np.abs(traj.q[:, 2] - traj.q[0, 2]).max():.2e}")
    check("unit norm:", norm_error(traj))
    check(
        "closed form vs RK4:",
        f"max |dq| = {np.abs(closed.q - traj.q).max():.2e}, "
        f"max |d omega| = {np.abs(closed.omega - traj.omega).max():.2e} rad/s",
    )

    # Figures 3-4: Iy = 0.95 Ix.
    state0, inertia, t, traj, _ = run_case(True, None, args.horizon, args.dt)
    title = "asymmetric (Iy = 0.95 Ix)"
    figure(plot_quaternion(t, traj, title=f"Fig. 3: quaternion, {title}"), "fig3_quaternion_asymmetric.png")
    figure(plot_rates(t, traj, title=f"Fig. 4: spin velocity, {title}"), "fig4_rates_asymmetric.png")
    period, amplitude = paper.period_and_amplitude(t, traj.omega[:, 2])
    exact = paper.polhode_period(inertia, state0.omega)
    energy = aj.kinetic_energy(traj, inertia)
    print("Asymmetric case (seed figs. 3-4):")
    check("unit norm:", norm_error(traj))
    check(
        "r is periodic:",
        f"period = {period:.6f} s (exact 4K/|lambda| = {exact:.6f} s), amplitude = {amplitude:.6e} rad/s",
    )
    check("energy conserved:", f"max |T/T0 - 1| = {np.abs(energy / energy[0] - 1).max():.2e}")

    # Beyond the seed: axisymmetric with r0 != 0, so omega precesses about the body z-axis.
    state0, inertia, t, traj, closed = run_case(False, PRECESSION_R0, args.horizon, args.dt)
    fig, (left, right) = plt.subplots(
        1, 2, figsize=(12, 4.2), layout="constrained", gridspec_kw={"width_ratios": [2.3, 1]}
    )
    plot_rates(
        t, traj, reference=closed, ax=left, title=f"Precession: axisymmetric, r0 = {PRECESSION_R0} rad/s"
    )
    plot_precession(traj, ax=right, title="spin axis in the body xy-plane")
    figure(fig, "fig5_precession.png")
    k = (inertia.Ix - inertia.Iz) * PRECESSION_R0 / inertia.Ix
    period, _ = paper.period_and_amplitude(t, traj.omega[:, 0])
    print(f"Precession case (r0 = {PRECESSION_R0} rad/s):")
    check("precession period of (p, q):", f"{period:.4f} s (seed eq. 4: 2 pi / k = {2 * np.pi / k:.4f} s)")
    check("closed form vs RK4:", f"max |dq| = {np.abs(closed.q - traj.q).max():.2e}")

    # Andoyer variables for the seed's two cases (seed summary, third item).
    for asymmetric, name in ((False, "axisymmetric"), (True, "asymmetric")):
        state0, inertia = paper.seed_case(asymmetric=asymmetric)
        andoyer0 = aj.to_andoyer(state0, inertia)
        solution = aj.propagate(andoyer0, inertia, dt=args.dt, n_steps=round(args.horizon / args.dt))
        t, traj = solution.ts, solution.ys
        closed = None if asymmetric else aj.axisymmetric_andoyer(andoyer0, inertia, t)
        number = 7 if asymmetric else 6
        label = "Iy = 0.95 Ix" if asymmetric else "Iy = Ix"
        figure(
            plot_andoyer(t, traj, reference=closed, title=f"Andoyer variables, {name} ({label})"),
            f"fig{number}_andoyer_{name}.png",
        )
        print(f"Andoyer variables, {name} case:")
        constants = ("G", "H", "h") if asymmetric else ("G", "H", "L", "h")
        check("constant:", ", ".join(f"spread of {f} = {np.ptp(getattr(traj, f)):.2e}" for f in constants))
        if asymmetric:
            period, amplitude = paper.period_and_amplitude(t, traj.L)
            check(
                "L is periodic:",
                f"period = {period:.6f} s (r: {paper.polhode_period(inertia, state0.omega):.6f}"
                f" s), amplitude = {amplitude:.4e}",
            )
            for f in ("l", "g"):
                rate, periodic = paper.linear_plus_periodic(t, getattr(traj, f), period)
                check(
                    f"{f} = linear + periodic:",
                    f"secular rate = {rate:.6e} rad/s, periodic part: amplitude"
                    f" = {periodic[1]:.4e} rad, period = {periodic[0]:.4f} s",
                )
        else:
            check(
                "closed form vs RK4:",
                f"max |dg| = {np.abs(closed.g - traj.g).max():.2e}, "
                f"max |dl| = {np.abs(closed.l - traj.l).max():.2e} rad",
            )

    for path in written:
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
