"""Monte Carlo sweep over Iy/Ix (and Iz/Ix) and initial rates, resumable, from the command line.

    attjax sweep --out runs/seed                                 # the seed's plane, 41 x 31 bodies
    attjax sweep --out runs/mc --random 100000 --seed 7 --iy-ix 0.75:1.25:10

Each body is propagated by RK4 and summarised on the fly (nutation range and mean, r
amplitude and period, regime and flips, energy and momentum drift). Results go to the
output directory: ``manifest.json`` (parameters), ``inputs.npz``, one ``chunks/NNNNN.npz``
per finished chunk (written atomically), then ``sweep.npz`` (all summaries, with a JSON
description inside) and, unless ``--no-plots``, three figures. Rerunning the same command
after an interruption (even ``kill -9``) resumes from the finished chunks; an output
directory made with other parameters is refused.
"""

import argparse
import pathlib
import sys
import time

import jax
import numpy as np

import attjax as aj
from attjax.cli import add_cache_option, enable_x64, use_cache
from attjax.paper import SEED_IX, SEED_IZ, SEED_OMEGA0


def grid(text):
    """``START:STOP:NUM`` (inclusive, evenly spaced), ``a,b,c`` or one number."""
    try:
        if ":" in text:
            start, stop, num = text.split(":")
            if int(num) < 1:
                raise ValueError
            return np.linspace(float(start), float(stop), int(num))
        return np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected START:STOP:NUM, a,b,c or a number; got {text!r}"
        ) from None


def rate_range(text):
    values = [float(x) for x in text.split(",")]
    if len(values) not in (1, 2):
        raise argparse.ArgumentTypeError(f"expected RATE or LOW,HIGH in rad/s; got {text!r}")
    return tuple(values)


def parse_args(argv):
    parser = argparse.ArgumentParser(
        prog="attjax sweep", description=__doc__.splitlines()[0], epilog=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    parser.add_argument(
        "--out", type=pathlib.Path, required=True, help="output directory (resumed if it exists)"
    )
    parser.add_argument(
        "--iy-ix", type=grid, default=grid("0.745:1.255:41"), help="Iy/Ix grid (default 0.745:1.255:41)"
    )
    parser.add_argument(
        "--iz-ix",
        type=grid,
        default=np.array([SEED_IZ / SEED_IX]),
        help="Iz/Ix grid (default: the seed's 0.26094)",
    )
    ic = parser.add_argument_group("initial conditions (gridded by default)")
    ic.add_argument(
        "--rate-ratio", type=grid, default=grid("0:1:31"), help="r0/|(wx, wy)| grid (default 0:1:31)"
    )
    ic.add_argument(
        "--transverse", type=float, nargs=2, metavar=("WX", "WY"), default=list(SEED_OMEGA0[:2]),
        help="the gridded rates' transverse (x, y) components, rad/s (default: the seed's)",
    )  # fmt: skip
    for name, axis in (("--p0", 0), ("--q0", 1)):  # deprecated: q0 also names the initial quaternion
        ic.add_argument(name, type=float, help=f"deprecated: --transverse's {'xy'[axis]} component")
    ic.add_argument("--random", type=int, metavar="N", help="instead: N random rate directions and attitudes")
    ic.add_argument("--seed", type=int, default=0, help="seed of --random (default 0)")
    ic.add_argument(
        "--rate", type=rate_range, default=(0.01, 0.03), help="|omega0| of --random: RATE or LOW,HIGH rad/s"
    )
    run = parser.add_argument_group("integration and execution")
    run.add_argument("--dt", type=float, default=1.0, help="RK4 step, s (default 1)")
    run.add_argument(
        "--horizon", type=float, default=20_000.0, help="propagated time, s; a multiple of dt (default 20000)"
    )
    run.add_argument(
        "--summary-every", type=int, default=10, help="steps between summary samples (default 10)"
    )
    run.add_argument(
        "--chunk-size", type=int, help="bodies per chunk (default: from free memory, at least 20 chunks)"
    )
    run.add_argument(
        "--memory-fraction",
        type=float,
        default=0.5,
        help="share of free memory a chunk may use (default 0.5)",
    )
    run.add_argument("--no-plots", action="store_true", help="skip the figures")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    add_cache_option(parser)
    args = parser.parse_args(argv)
    use_cache(args)
    if not (np.isfinite(args.dt) and args.dt > 0):
        parser.error(f"--dt must be positive, got {args.dt}")
    n_steps = round(args.horizon / args.dt)
    if not (
        np.isfinite(args.horizon)
        and n_steps >= 1
        and abs(n_steps * args.dt - args.horizon) <= 1e-9 * args.horizon
    ):
        parser.error(
            f"--horizon must be a positive multiple of --dt, got horizon={args.horizon}, dt={args.dt}"
        )
    for name, axis in (("p0", 0), ("q0", 1)):
        if getattr(args, name) is not None:
            print(f"--{name} is deprecated (q0 also names the initial quaternion): give --transverse WX WY",
                  file=sys.stderr)  # fmt: skip
            args.transverse[axis] = getattr(args, name)
    args.n_steps = n_steps
    return parser, args


def initial_conditions(args):
    if args.random is not None:
        return aj.random_initial_conditions(args.random, seed=args.seed, rate=args.rate)
    return aj.rate_ratio_grid(args.rate_ratio, transverse=args.transverse), None


def default_chunk_size(args, n_bodies):
    """Memory's limit, capped so that a run has at least 20 chunks (progress and resume points)."""
    devices = jax.devices()
    by_memory = aj.chunk_size_for_memory(
        n_bodies, np.float64, args.summary_every, devices, args.memory_fraction
    )
    step = len(devices)
    return max(step, min(by_memory, -(-n_bodies // 20 // step) * step))


def plot(result, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from attjax import plotting

    figures = {
        "nutation_amplitude.png": lambda ax: plotting.plot_sweep_map(
            result, "nutation_amplitude", scale=180 / np.pi, label="nutation amplitude [deg]", ax=ax
        ),
        "r_period.png": lambda ax: plotting.plot_sweep_map(
            result, "r_period", label="period of r [s]", ax=ax
        ),
        "regime.png": lambda ax: plotting.plot_regime_map(result, ax=ax),
    }
    for name, draw in figures.items():
        fig, ax = plt.subplots(figsize=(7.2, 4.8), layout="constrained")
        draw(ax)
        fig.savefig(out / name, dpi=120)
        plt.close(fig)
    return list(figures)


def main(argv=None):
    enable_x64()
    parser, args = parse_args(argv)
    try:
        omega0, q0 = initial_conditions(args)
        n_bodies = len(args.iy_ix) * len(args.iz_ix) * len(omega0)
        resuming = (args.out / "manifest.json").exists()
        chunk_size = args.chunk_size
        if chunk_size is None and not resuming and n_bodies > 0:
            chunk_size = default_chunk_size(args, n_bodies)
        t0 = time.perf_counter()
        result = aj.sweep(
            args.iy_ix, args.iz_ix, omega0, q0, dt=args.dt, n_steps=args.n_steps,
            summary_every=args.summary_every, chunk_size=chunk_size,
            memory_fraction=args.memory_fraction, checkpoint=args.out,
            progress=not args.quiet,
        )  # fmt: skip
    except ValueError as error:
        parser.error(str(error))
    seconds = time.perf_counter() - t0
    print(f"{'resumed' if resuming else 'ran'} {n_bodies} bodies x {args.n_steps} steps in {seconds:.1f} s "
          f"-> {args.out / 'sweep.npz'}")  # fmt: skip
    regime, flips = result.regime, result.flips
    print(f"regimes: {np.sum(regime == 1)} major axis, {np.sum(regime == -1)} minor axis, "
          f"{np.sum(regime == 0)} undetermined; {np.sum(flips)} flip")  # fmt: skip
    determined = regime != 0
    agree = (
        np.mean(regime[determined] == np.sign(result.separatrix_margin[determined]))
        if determined.any()
        else np.nan
    )
    print(f"observed regime = analytic (sign of the separatrix margin) for {100 * agree:.2f}% of the others")
    print(
        f"nutation amplitude: {np.degrees(np.nanmax(result.nutation_amplitude)):.4g} deg at most; largest "
        f"energy drift {np.max(result.energy_drift):.2e}, momentum drift {np.max(result.momentum_drift):.2e}"
    )
    if not args.no_plots:
        print("figures:", ", ".join(plot(result, args.out)))
    return result


if __name__ == "__main__":
    main()
