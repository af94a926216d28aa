"""B10: where the splittings start to beat RK4. B8's tumbler at rates from 0.1 to 0.003 rad/s, so
that ``epsilon / omega^2`` runs from 3.5e-4 to 0.39, over 1e4 to 1e6 s: each splitting family's
best error ratio to RK4 at equal wall time."""

import numpy as np

import attjax as aj

from .b08_work_precision import wp_advantage, wp_case, wp_tumblers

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


def report(options):
    quick = options.quick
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
