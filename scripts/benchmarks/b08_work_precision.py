"""B8: the work-precision diagram. 64 bodies per run, the error at a horizon of 1e6 s (and 1e8 s)
against wall time per body, for RK4 and the splittings at several steps and diffrax ``Tsit5`` and
``Dopri8`` at several tolerances, on a fast tumbler under a weak torque and on a
gravity-gradient libration. The attitude is compared with ``Dopri8`` at rtol 1e-13, the Jacobi
integral with its initial value. Writes ``work_precision.png``."""

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

import attjax as aj

from .b06_torqued import b6_problem
from .common import comma_list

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


def report(options):
    quick, figure = options.quick, options.figure
    horizons = (1e5,) if quick else tuple(comma_list(options.horizons, float))
    only, cases = comma_list(options.methods) or None, comma_list(options.problems) or None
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
