"""B9: derivatives over a long scan. A loss on the final states of 8 bodies after 1e6 RK4 steps,
differentiated in their ``Iy``: checkpointed and plain reverse mode against forward mode, in
time and in XLA's buffer memory."""

import functools
import time

import jax
import jax.numpy as jnp

import attjax as aj

from .common import DT, IX, IZ, best_time


def run_b9(n, steps, repeats):
    """Derivatives of a loss on the final states of ``n`` bodies after ``steps`` RK4 steps of
    1 s, in their ``Iy``: reverse mode checkpointed (``propagate``'s default) and plain
    (``checkpoint=False``), and forward mode (one ``jvp``, whose tangent of ones gives the
    same gradient, as each body depends on its own ``Iy`` only). Memory is the compiled
    program's (XLA's buffers: arguments, outputs and temporaries)."""
    Iy = jnp.linspace(0.8, 1.0, n) * IX
    state0 = aj.QuaternionState(
        jnp.tile(jnp.array([0.0246, 0.01, 0.003]), (n, 1)), jnp.tile(jnp.array([0.0, 0.0, 0.0, 1.0]), (n, 1))
    )

    def loss(Iy, checkpoint=True):
        traj = aj.propagate(
            state0,
            aj.Inertia(IX, Iy, IZ),
            dt=DT,
            n_steps=steps,
            saveat=aj.SaveAt(every=steps),
            checkpoint=checkpoint,
        ).ys
        return jnp.sum(traj.omega[:, -1] ** 2) + jnp.sum(traj.q[:, -1, :3])

    programs = {
        "forward (the loss)": jax.jit(loss),
        "reverse, checkpointed": jax.jit(jax.grad(loss)),
        "reverse, plain (checkpoint=False)": jax.jit(jax.grad(functools.partial(loss, checkpoint=False))),
        "forward mode (jvp)": jax.jit(lambda Iy: jax.jvp(loss, (Iy,), (jnp.ones_like(Iy),))[1]),
    }
    rows, values = {}, {}
    for name, program in programs.items():
        t0 = time.perf_counter()
        compiled = program.lower(Iy).compile()
        compile_s = time.perf_counter() - t0
        memory = compiled.memory_analysis()
        used = memory.argument_size_in_bytes + memory.output_size_in_bytes + memory.temp_size_in_bytes
        values[name] = jax.block_until_ready(compiled(Iy))
        seconds = best_time(lambda c=compiled: jax.block_until_ready(c(Iy)), repeats)
        rows[name] = dict(
            seconds=seconds, memory_bytes=int(used), compile_seconds=compile_s, bodies=n, steps=steps
        )
    forward = rows["forward (the loss)"]["seconds"]
    gradient = values["reverse, plain (checkpoint=False)"]
    for name, row in rows.items():
        row["cost_vs_forward"] = row["seconds"] / forward
        if name not in ("forward (the loss)", "reverse, plain (checkpoint=False)"):  # jvp: the sum
            reference = jnp.sum(gradient) if name == "forward mode (jvp)" else gradient
            row["max_relative_diff_vs_plain"] = float(
                jnp.max(jnp.abs(values[name] - reference)) / jnp.max(jnp.abs(reference))
            )
    return rows


def report(options):
    repeats, quick = options.repeats, options.quick
    b9_n, b9_steps = (8, 100_000) if quick else (8, 1_000_000)
    print(f"\nB9: derivatives in Iy over {b9_steps} RK4 steps, {b9_n} bodies, final state loss, float64")
    rows = run_b9(b9_n, b9_steps, max(1, repeats // 2))
    for name, row in rows.items():
        diff = row.get("max_relative_diff_vs_plain")
        print(
            f"  {name:34s} {row['seconds']:8.3f} s  {row['cost_vs_forward']:6.1f}x forward"
            f"  memory {row['memory_bytes'] / 2**20:9.1f} MiB"
            + ("" if diff is None else f"  vs plain reverse {diff:.1e}")
        )
    return rows
