"""B11: the Jacobi integral at 1e7 and 1e8 s, on B10's tumbler (over an hour) and on B8's libration,
through both halves of the run."""

import jax.numpy as jnp
import numpy as np

import attjax as aj

from .b08_work_precision import wp_advantage, wp_case, wp_figure, wp_problems, wp_rk4_reference, wp_tumblers
from .common import comma_list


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


def report(options):
    quick, libration = options.quick, not options.no_libration
    horizons = tuple(comma_list(options.b11_horizons, float))
    figure = options.figure.with_name(options.figure.stem + "_long" + options.figure.suffix)
    print("\nB11: long horizons, 64 tumblers and 64 librating bodies, float64")
    horizons = (1e5,) if quick else horizons
    results = run_b11(64, horizons)
    wp_figure({key: point["rows"] for key, point in results.items()}, figure)
    print(f"  wrote {figure} (the tumbler's panels)")
    for horizon in horizons if libration else ():
        print(f"  libration {horizon:.0e} s")
        results[f"libration {horizon:.0e} s"] = run_b11_libration(64, horizon)
    return results
