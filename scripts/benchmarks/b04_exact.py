"""B4: the exact solution, 10,000 bodies x 1,000 times, against RK4 producing the same samples;
and the cost of its derivatives (``grad`` over the rates, over the whole state, ``jvp``)
relative to the forward evaluation."""

import time

import jax
import jax.numpy as jnp

import attjax as aj

from .common import IX, IZ, best_time


def run_b4(n, n_times, repeats):
    """States per second of ``exact`` at ``n_times`` times for ``n`` bodies, against RK4
    producing the same samples (dt = 1 s, every 10th step), and the cost of derivatives in
    Iy: reverse mode (``grad`` of a loss over all rates, and over all rates and attitudes)
    and forward mode (one ``jvp`` of the whole state)."""
    Iy = jnp.linspace(0.8, 1.0, n) * IX
    state0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0.0, 0.0, 1.0]))
    t = jnp.arange(n_times) * 10.0
    forward = jax.jit(lambda Iy: aj.exact(state0, aj.Inertia(IX, Iy, IZ), t))
    gradient = jax.jit(jax.grad(lambda Iy: jnp.sum(aj.exact(state0, aj.Inertia(IX, Iy, IZ), t).omega ** 2)))

    def state_loss(Iy):
        states = aj.exact(state0, aj.Inertia(IX, Iy, IZ), t)
        return jnp.sum(states.omega**2) + jnp.sum(aj.attitude_matrix(states)[..., 0, :])

    state_gradient = jax.jit(jax.grad(state_loss))
    rows = {}
    t0 = time.perf_counter()
    exact = jax.block_until_ready(forward(Iy))
    compile_s = time.perf_counter() - t0
    seconds = best_time(lambda: jax.block_until_ready(forward(Iy)), repeats)
    rows["attjax exact"] = dict(
        rate=n * n_times / seconds, seconds=seconds, compile_seconds=compile_s - seconds
    )
    grad_seconds = best_time(lambda: jax.block_until_ready(gradient(Iy)), repeats)
    rows["attjax exact"]["gradient_cost_vs_forward"] = grad_seconds / seconds
    grad_seconds = best_time(lambda: jax.block_until_ready(state_gradient(Iy)), repeats)
    rows["attjax exact"]["state_gradient_cost_vs_forward"] = grad_seconds / seconds
    tangent = jax.jit(
        lambda Iy: jax.jvp(lambda x: aj.exact(state0, aj.Inertia(IX, x, IZ), t), (Iy,), (Iy,))[1]
    )
    jvp_seconds = best_time(lambda: jax.block_until_ready(tangent(Iy)), repeats)
    rows["attjax exact"]["jvp_cost_vs_forward"] = jvp_seconds / seconds
    n_steps = 10 * (n_times - 1)

    def rk4():
        return jax.block_until_ready(
            aj.propagate(state0, aj.Inertia(IX, Iy, IZ), dt=1.0, n_steps=n_steps, saveat=aj.SaveAt(every=10))
        )

    seconds = best_time(rk4, repeats)
    traj = rk4().ys
    diff = float(jnp.abs(aj.attitude_matrix(traj) - aj.attitude_matrix(exact)).max())
    rows["attjax RK4 (dt = 1 s)"] = dict(
        rate=n * n_times / seconds, seconds=seconds, max_attitude_diff_vs_exact=diff
    )
    return rows


def report(options):
    repeats, quick = options.repeats, options.quick
    b4_bodies, b4_times = (1_000, 1_000) if quick else (10_000, 1_000)
    print(f"\nB4: exact solution, {b4_bodies} bodies x {b4_times} times (t = 0, 10, ... s), float64")
    rows = run_b4(b4_bodies, b4_times, max(1, repeats // 2))
    for name, row in rows.items():
        extra = row.get("max_attitude_diff_vs_exact")
        print(
            f"  {name:22s} {row['rate']:11.3e} states/s"
            + ("" if extra is None else f"   max |dA| vs exact {extra:.1e}")
        )
    print(
        f"  gradient (d/dIy of a loss over all rates) costs {rows['attjax exact']['gradient_cost_vs_forward']:.2f}x"
        f" the forward evaluation (over rates and attitudes"
        f" {rows['attjax exact']['state_gradient_cost_vs_forward']:.2f}x), a jvp"
        f" {rows['attjax exact']['jvp_cost_vs_forward']:.2f}x; target 1e7 states/s"
    )
    return rows
