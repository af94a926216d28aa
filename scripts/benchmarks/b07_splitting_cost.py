"""B7: the splittings' cost. 10,000 of B6's tumblers under gravity gradient with no rotor, 1,000
steps of 1 s: a step of Strang, Blanes-Moan and the rotation splitting in RK4 steps, and one
exact free flow in RK4 steps, with full tensors and in principal axes."""

import time

import jax
import jax.numpy as jnp
import numpy as np

import attjax as aj

from .b06_torqued import B6_ORBIT, b6_problem
from .common import best_time


def run_b7(n, steps, repeats):
    """B7: the cost of the splittings' exact free flow, per body-step against RK4 in one run:
    ``n`` tumblers of B6 (full tensors, and the same bodies in their principal frames) under
    gravity gradient, no rotor (exact kicks), ``steps`` steps of 1 s, final state only. A
    Strang step is one free flow and two kicks, a Blanes-Moan step six free flows and seven
    kicks; ``cost_per_free_flow`` divides the step's cost by RK4's and by the free flows."""
    J, omega, q = b6_problem(n)
    orbit = aj.CircularOrbit(**B6_ORBIT)
    torque = aj.GravityGradient(orbit)
    state0 = aj.QuaternionState(jnp.asarray(omega), jnp.asarray(q))
    principal = aj.Inertia(*(jnp.asarray(x) for x in np.linalg.eigvalsh(J).T))
    rows = {}
    for label, inertia in (("tensor", aj.InertiaTensor(jnp.asarray(J))), ("principal", principal)):
        for name, solver, flows in (("RK4", aj.RK4(), 0), ("Strang", aj.Splitting("strang"), 1),
                                    ("Blanes-Moan", aj.Splitting(), 6),
                                    ("Strang rotations", aj.Splitting("strang", free_flow="rotations"), 1)):  # fmt: skip

            def call(inertia=inertia, solver=solver):
                out = aj.propagate(
                    state0,
                    inertia,
                    dt=1.0,
                    n_steps=steps,
                    saveat=aj.SaveAt(every=steps),
                    torque=torque,
                    solver=solver,
                )
                return jax.block_until_ready(out)

            t0 = time.perf_counter()
            call()
            first = time.perf_counter() - t0
            seconds = best_time(call, repeats)
            row = dict(rate=n * steps / seconds, seconds=seconds, compile_seconds=first - seconds, bodies=n,
                       steps=steps, free_flows_per_step=flows)  # fmt: skip
            rk4 = rows.get(f"{label} RK4", row)
            row["cost_vs_rk4_step"] = rk4["rate"] / row["rate"]
            if flows:
                row["cost_per_free_flow"] = row["cost_vs_rk4_step"] / flows
            rows[f"{label} {name}"] = row
    return rows


def report(options):
    n, repeats, quick = options.bodies, options.repeats, options.quick
    b7_n, b7_steps = (1_000, 200) if quick else (n, 1_000)
    print(
        f"\nB7: splitting solvers against RK4, {b7_n} tumblers under gravity gradient (no rotor),"
        f" {b7_steps} steps of 1 s, float64"
    )
    rows = run_b7(b7_n, b7_steps, max(1, repeats // 2))
    for name, row in rows.items():
        extra = (
            f"  {row['cost_per_free_flow']:5.1f}x RK4 per free flow" if "cost_per_free_flow" in row else ""
        )
        print(
            f"  {name:22s} {row['rate']:11.3e} body-steps/s  step costs {row['cost_vs_rk4_step']:6.1f}x RK4's"
            f"{extra}  (compile {row['compile_seconds']:.1f} s)"
        )
    print("  target: one free flow at most 10x one RK4 step")
    return rows
