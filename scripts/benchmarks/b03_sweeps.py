"""B3: ``attjax.sweep`` of 100,000 bodies (1,000 Iy/Ix x 100 rate ratios) x 2,000 steps with its
on-the-fly summaries, against the bare propagation of the same bodies (the summaries' cost) and
against storing every 10th state for numpy statistics; and 1,000,000 bodies x 1,000 steps in
memory-derived chunks."""

import time

import jax
import jax.numpy as jnp
import numpy as np

import attjax as aj

from .common import DT, IX, IZ, best_time


def b3_problem(n_iy, n_ic):
    iy = np.linspace(0.8, 1.0, n_iy)
    return iy, aj.rate_ratio_grid(np.linspace(0.0, 1.0, n_ic))


def run_b3(n_iy, n_ic, steps, repeats, million_steps):
    """Sweep throughput (summaries included) against the bare propagation of the same bodies
    (final state only, as B1), and against storing every 10th state for numpy statistics."""
    iy, omega0 = b3_problem(n_iy, n_ic)
    n = n_iy * n_ic
    rows = {}
    sweep = lambda: aj.sweep(iy, IZ / IX, omega0, dt=DT, n_steps=steps)  # noqa: E731
    seconds = best_time(sweep, repeats)
    rows["attjax sweep (summaries)"] = dict(rate=n * steps / seconds, seconds=seconds, bodies=n, steps=steps)
    state0 = aj.QuaternionState(
        jnp.asarray(np.tile(omega0, (n_iy, 1))), jnp.broadcast_to(jnp.array([0.0, 0, 0, 1]), (n, 4))
    )
    inertia = aj.Inertia(np.ones(n), np.repeat(iy, n_ic), np.full(n, IZ / IX))

    def bare():
        return jax.block_until_ready(
            aj.propagate(state0, inertia, dt=DT, n_steps=steps, saveat=aj.SaveAt(every=steps))
        )

    seconds = best_time(bare, repeats)
    rows["attjax propagate (bare, B1)"] = dict(
        rate=n * steps / seconds, seconds=seconds, bodies=n, steps=steps
    )

    def stored():
        traj = aj.propagate(state0, inertia, dt=DT, n_steps=steps, saveat=aj.SaveAt(every=10)).ys
        r = np.asarray(traj.omega[..., 2])
        G = np.linalg.norm(np.asarray(aj.angular_momentum_body(traj, inertia.expand_dims(-1))), axis=-1)
        theta = np.arccos((IZ / IX) * r / G)
        return theta.min(1), theta.max(1), theta.mean(1), 0.5 * (r.max(1) - r.min(1)), r.nbytes * 7

    seconds = best_time(stored, 1)
    rows["propagate every 10th + numpy stats"] = dict(
        rate=n * steps / seconds, seconds=seconds, bodies=n, steps=steps, trajectory_bytes=stored()[-1]
    )
    ours = rows["attjax sweep (summaries)"]["rate"]
    for row in rows.values():
        row["sweep_speedup"] = ours / row["rate"]
    rows["attjax sweep (summaries)"]["cost_vs_bare"] = rows["attjax propagate (bare, B1)"]["rate"] / ours
    if million_steps:
        import resource

        iy_m, omega_m = b3_problem(10_000, 100)
        chunk = aj.chunk_size_for_memory(10**6, np.float64, 10, jax.devices())
        t0 = time.perf_counter()
        aj.sweep(iy_m, IZ / IX, omega_m, dt=DT, n_steps=million_steps)
        seconds = time.perf_counter() - t0
        rows["attjax sweep, 1,000,000 bodies"] = dict(
            rate=10**6 * million_steps / seconds, seconds=seconds, bodies=10**6, steps=million_steps,
            chunk_size=chunk, peak_rss_gib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
            sweep_speedup=ours / (10**6 * million_steps / seconds),
        )  # fmt: skip
    return rows


def report(options):
    steps, repeats, quick = options.steps, options.repeats, options.quick
    b3_iy, b3_steps = (200, 500) if quick else (1_000, steps)
    print(
        f"\nB3: sweep of {b3_iy * 100} bodies (Iy/Ix x rate ratio) x {b3_steps} steps, summaries every 10 steps"
    )
    rows = run_b3(b3_iy, 100, b3_steps, max(1, repeats // 2), None if quick else 1_000)
    for name, row in rows.items():
        extra = "".join(
            f"  {k} {row[k]:.3g}"
            for k in ("cost_vs_bare", "trajectory_bytes", "chunk_size", "peak_rss_gib")
            if k in row
        )
        print(f"  {name:36s} {row['rate']:11.3e} body-steps/s  sweep is {row['sweep_speedup']:5.2f}x{extra}")
    print(
        f"  summaries cost {rows['attjax sweep (summaries)']['cost_vs_bare']:.2f}x the bare propagation (target <= 1.3x)"
    )
    return rows
