"""B13: the real environment, part 1. 10,000 3U CubeSats with full tensors on a J2 Kepler orbit at
500 km, under gravity gradient and a residual dipole (0.005-0.05 A m^2, one per body) in the
IGRF field at degree 13, 6,000 RK4 steps of 1 s, float64, final state only.

Peers, in the same run: diffrax on the same vector field (``attjax.vector_field``, an RK4
tableau, vmapped over a subset); and Basilisk (a ``Spacecraft`` with a
``GravityGradientEffector``, its ``magneticFieldCenteredDipole`` and an ``MtbEffector``
commanded to the body's dipole, ``svIntegratorRK4``) looped over a few bodies and
extrapolated per body-step. Basilisk integrates its own two-body orbit, without J2, and its
centred dipole is held in the inertial frame (no SPICE kernels here): a lighter model than
attjax's, so the ratio is a floor.

attjax's cost is split by running the same bodies with gravity gradient alone on the same
orbit, and with the dipole in the centred ``DipoleField`` instead of IGRF; B6 (gravity
gradient on a circular orbit, with a rotor) is measured in the same run, for the fraction of
its rate that the environment costs."""

import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import attjax as aj

from .b01_propagation import diffrax_rk4
from .b06_torqued import B6_ORBIT, B6_ROTOR, b6_problem, turned
from .common import best_time, print_rate_table

EPOCH = "2025-01-01"
B13_ORBIT = dict(a=aj.EARTH_RADIUS + 5.0e5, e=0.001, inclination=np.radians(97.4), raan=0.3, argp=0.2, M0=0.1)


def b13_problem(n, seed=13):
    """``n`` CubeSats: principal moments near (0.035, 0.036, 0.008) kg m^2 turned by random
    rotations of up to 0.3 rad, tumbling at about 2 deg/s, random attitudes and residual dipoles
    of 0.005-0.05 A m^2 (log-uniform, random directions)."""
    rng = np.random.default_rng(seed)
    moments = np.stack(
        [rng.uniform(0.033, 0.037, n), rng.uniform(0.034, 0.038, n), rng.uniform(0.007, 0.009, n)], -1
    )
    J = turned(moments, rng, 0.3)
    omega = rng.normal(scale=0.02, size=(n, 3))
    q = rng.normal(size=(n, 4))
    direction = rng.normal(size=(n, 3))
    size = np.exp(rng.uniform(np.log(0.005), np.log(0.05), (n, 1)))
    dipole = size * direction / np.linalg.norm(direction, axis=1, keepdims=True)
    return J, omega, q / np.linalg.norm(q, axis=1, keepdims=True), dipole


def attjax_rate(state0, tensor, torque, steps, repeats, rotor=None):
    """``(rate, seconds, compile_seconds, final states (n, 7))`` of one attjax propagation."""

    def call():
        out = aj.propagate(state0, tensor, dt=1.0, n_steps=steps, saveat=aj.SaveAt(final=True), torque=torque,
                           rotor_momentum=rotor)  # fmt: skip
        return jax.block_until_ready(out)

    t0 = time.perf_counter()
    ys = call().ys
    first = time.perf_counter() - t0
    seconds = best_time(call, repeats)
    n = len(np.asarray(state0.omega))
    final = np.concatenate([np.asarray(ys.omega)[:, -1], np.asarray(ys.q)[:, -1]], -1)
    return n * steps / seconds, seconds, first - seconds, final


def run_b13(n, steps, repeats, subsets):
    """B13's rows: attjax (and its split), diffrax and Basilisk, and B6's attjax rate."""
    import diffrax

    J, omega, q, dipole = b13_problem(n)
    orbit = aj.KeplerOrbit(**B13_ORBIT, j2=aj.EARTH_J2)
    igrf, centred = aj.IGRF(EPOCH), aj.DipoleField(EPOCH)
    gravity = aj.GravityGradient(orbit)
    state0 = aj.QuaternionState(jnp.asarray(omega), jnp.asarray(q))
    tensor = aj.InertiaTensor(jnp.asarray(J))
    rows, split = {}, {}

    rate, seconds, compile_seconds, reference = attjax_rate(
        state0, tensor, [gravity, aj.MagneticDipole(igrf, orbit, dipole)], steps, repeats
    )
    rows["attjax"] = dict(rate=rate, seconds=seconds, compile_seconds=compile_seconds, bodies=n, steps=steps)
    for name, torque in (
        ("gravity gradient alone (Kepler J2)", gravity),
        ("gravity gradient + centred dipole field", [gravity, aj.MagneticDipole(centred, orbit, dipole)]),
    ):
        rate, seconds, compile_seconds, _ = attjax_rate(state0, tensor, torque, steps, repeats)
        split[name] = dict(rate=rate, seconds=seconds, compile_seconds=compile_seconds)

    # diffrax: the same vector field (attjax.vector_field), vmapped over the bodies, RK4 steps
    m = subsets["diffrax"]
    field = diffrax.ODETerm(aj.vector_field(aj.QuaternionState))

    @jax.jit
    def solve(omega, q, J, moment):
        def one(omega, q, J, moment):
            torque = [gravity, aj.MagneticDipole(igrf, orbit, moment)]
            args = aj.Dynamics(aj.InertiaTensor(J), torque=torque)
            sol = diffrax.diffeqsolve(
                field, diffrax_rk4(), 0.0, float(steps), 1.0, aj.QuaternionState(omega, q), args=args,
                stepsize_controller=diffrax.ConstantStepSize(), saveat=diffrax.SaveAt(t1=True), max_steps=steps + 1,
            )  # fmt: skip
            return jnp.concatenate([sol.ys.omega[-1], sol.ys.q[-1]])

        return jax.vmap(one)(omega, q, J, moment)

    args = tuple(jnp.asarray(x[:m]) for x in (omega, q, J, dipole))
    t0 = time.perf_counter()
    final = np.asarray(jax.block_until_ready(solve(*args)))
    first = time.perf_counter() - t0
    seconds = best_time(lambda: jax.block_until_ready(solve(*args)), max(1, repeats // 2))
    rows["diffrax"] = dict(rate=m * steps / seconds, seconds=seconds, compile_seconds=first - seconds, bodies=m,
                           steps=steps, max_diff_vs_attjax=float(np.abs(final - reference[:m]).max()))  # fmt: skip

    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent))
    import basilisk_reference

    if basilisk_reference.available():
        pick = np.linspace(0, n - 1, subsets["basilisk"]).astype(int)
        coefficients = np.asarray(centred.coefficients, float)
        seconds = 0.0
        radius = B13_ORBIT["a"]  # Basilisk's own two-body orbit, at the same radius and plane
        plane = dict(inclination=B13_ORBIT["inclination"], raan=B13_ORBIT["raan"], arg_lat0=B13_ORBIT["argp"])
        for i in pick:
            *_, sec = basilisk_reference.simulate(J[i], omega[i], aj.quaternion_to_matrix(q[i]), radius=radius,
                                                  dt=1.0, n_steps=steps, dipole=(dipole[i], coefficients),
                                                  **plane)  # fmt: skip
            seconds += sec
        rows["basilisk (GG + MtbEffector, RK4)"] = dict(rate=len(pick) * steps / seconds, seconds=seconds,
                                                         bodies=len(pick), steps=steps)  # fmt: skip

    # B6's attjax propagation, in the same run
    J6, omega6, q6 = b6_problem(n)
    b6_rate, *_ = attjax_rate(
        aj.QuaternionState(jnp.asarray(omega6), jnp.asarray(q6)), aj.InertiaTensor(jnp.asarray(J6)),
        aj.GravityGradient(aj.CircularOrbit(**B6_ORBIT)), steps, repeats, rotor=jnp.asarray(B6_ROTOR),
    )  # fmt: skip
    ours = rows["attjax"]
    ours["b6_rate"] = b6_rate
    ours["fraction_of_b6"] = ours["rate"] / b6_rate
    seconds_per = {name: 1 / row["rate"] for name, row in split.items()}
    gg, centred_run = (seconds_per[name] for name in split)
    ours["split"] = split
    ours["field_fraction_of_step"] = 1 - gg * ours["rate"]  # the dipole in IGRF's share of B13's step
    ours["igrf_fraction_of_step"] = 1 - centred_run * ours["rate"]  # IGRF's own share, beyond the dipole's
    for row in rows.values():
        row["attjax_speedup"] = ours["rate"] / row["rate"]
    return rows


def report(options):
    n, repeats, quick = options.bodies, options.repeats, options.quick
    b13_n, b13_steps = (1_000, 1_000) if quick else (n, 6_000)
    subsets = dict(diffrax=100 if quick else 1_000, basilisk=2 if quick else 3)
    print(
        f"\nB13: {b13_n} CubeSats with full tensors on a J2 Kepler orbit, gravity gradient and a residual dipole"
        f" in IGRF at degree 13, {b13_steps} RK4 steps of 1 s, final state only, float64"
    )
    rows = run_b13(b13_n, b13_steps, max(1, repeats // 2), subsets)
    print_rate_table(rows, width=34)
    ours = rows["attjax"]
    for name, row in ours["split"].items():
        print(f"  attjax, {name}: {row['rate']:.3e} body-steps/s (compile {row['compile_seconds']:.2f} s)")
    print(
        f"  attjax runs at {ours['fraction_of_b6']:.1%} of B6's rate ({ours['b6_rate']:.3e}) in this run; the dipole"
        f" in IGRF takes {ours['field_fraction_of_step']:.1%} of its step, IGRF itself (beyond a centred"
        f" dipole) {ours['igrf_fraction_of_step']:.1%}; compile {ours['compile_seconds']:.2f} s (excluded),"
        f" diffrax's {rows['diffrax']['compile_seconds']:.2f} s"
    )
    return rows
