"""Per-body summaries of a torque-free run, accumulated on the fly (no stored trajectory).

The body is advanced by RK4 in the quaternion representation; every ``summary_every``
steps (a "sample") the accumulators are updated. Between two samples ``r(t)`` is the
cubic Hermite interpolant of its values and rates ``r' = (Ix - Iy)/Iz p q`` at both
ends: where ``r'`` changes sign, the interpolant's extremum gives the time and value of
a maximum or minimum of ``r`` to ``O(h^4)`` in the value and ``O(h^3)`` in the time, for
``h = summary_every * dt``. Because ``|G|`` is conserved, the nutation angle
``theta = arccos(Iz r / |G|)`` is a decreasing function of ``r``: its extremes are those
of ``r``, and its time mean is the trapezoidal rule with the Hermite end correction
(``h^2/12`` times the change of ``theta'``) over the samples.

Updating every step costs 3.3x the bare propagation (measured on 2 cores, float64, 10,000
bodies); sampling every 10 steps, with the 10 steps unrolled, costs 1.25x (1.31x in B3).
"""

import functools
import math

import jax
import jax.numpy as jnp

from ._inertia import Inertia, euler_coefficients
from ._integrate import cpu_compiler_options, rk4_step
from ._invariants import separatrix_margin
from ._numerics import safe_div, safe_sqrt
from ._pytree import unchecked
from ._quaternion import QuaternionState
from ._state import REPRESENTATIONS

# Fields of the summary, with units and meaning (also the metadata of saved sweeps).
SUMMARY_FIELDS = {
    "nutation_min": ("rad", "smallest angle between body z and the angular momentum"),
    "nutation_max": ("rad", "largest angle between body z and the angular momentum"),
    "nutation_mean": ("rad", "time mean of that angle over the horizon"),
    "r_amplitude": ("rad/s", "half the peak-to-peak range of r"),
    "r_period": ("s", "mean spacing of the maxima of r (NaN with fewer than two maxima)"),
    "r_maxima": ("1", "number of maxima of r seen in the horizon"),
    "spin_axis": (
        "1",
        "body axis (0 x, 1 y, 2 z) whose rate keeps its sign: the polhode's "
        "axis; -1 when none or several do (horizon too short, steady or separatrix)",
    ),
    "regime": (
        "1",
        "+1 rotation about the major axis, -1 about the minor axis, 0 undetermined "
        "(see spin_axis) or a spin about the intermediate axis",
    ),
    "flips": (
        "1",
        "1 when the body axis initially closest to the angular momentum turns over "
        "(its momentum component changes sign), as an intermediate-axis body does",
    ),
    "separatrix_margin": (
        "1",
        "|G|^2 / (2 T I_mid) - 1 at t = 0: > 0 major-axis, < 0 minor-axis regime (analytic)",
    ),
    "energy_drift": ("1", "|T(end) - T(0)| / T(0)"),
    "momentum_drift": ("1", "|G_I(end) - G_I(0)| / |G(0)|, inertial components"),
}

UNROLL = 10  # measured: 10 unrolled steps per sample beat 5 (1.25x vs 1.48x the bare run)


def _hermite_turn(r_a, f_a, r_b, f_b, h):
    """Where ``r'`` changes sign on ``[0, h]``: ``(turns, s, value)`` of the extremum of the
    cubic Hermite interpolant (``s`` in ``[0, 1]`` is the fraction of the interval)."""
    turns = (f_a * f_b <= 0) & (f_a != 0)
    sign = jnp.where(f_a > 0, 1, -1).astype(r_a.dtype)
    d, ca, cb = sign * (r_b - r_a), sign * h * f_a, sign * h * f_b  # now a maximum
    # d/ds of the interpolant: A s^2 + B s + C with C > 0 >= A + B + C; its root in (0, 1]
    # is 2C / (-B + sqrt(B^2 - 4AC)) in every case (concave, convex or linear).
    A, B, C = 3 * (ca + cb) - 6 * d, 6 * d - 4 * ca - 2 * cb, ca
    den = -B + jnp.sqrt(jnp.maximum(B * B - 4 * A * C, 0))
    ok = turns & (den > 0)
    s = jnp.where(ok, 2 * C / jnp.where(ok, den, 1), 1)
    s = jnp.clip(s, 0, 1)
    s2, s3 = s * s, s * s * s
    value = (
        (2 * s3 - 3 * s2 + 1) * r_a
        + (s3 - 2 * s2 + s) * h * f_a
        + (3 * s2 - 2 * s3) * r_b
        + (s3 - s2) * h * f_b
    )
    return turns, s, jnp.where(turns, value, r_b)


def _summarize_core(moments, omega0, q0, dt, *, n_steps, summary_every, unroll):
    """Summaries of ``N`` bodies given as component rows: ``moments`` ``(Ix, Iy, Iz)``,
    ``omega0`` ``(p, q, r)`` and ``q0`` ``(q1..q4)``, each of shape ``(N,)``."""
    Ix, Iy, Iz = moments
    coefficients = euler_coefficients(unchecked(Inertia, Ix=Ix, Iy=Iy, Iz=Iz))
    derivative = REPRESENTATIONS[QuaternionState].derivative
    p, q, r = omega0
    G_body0 = (Ix * p, Iy * q, Iz * r)
    G0 = jnp.sqrt(sum(g * g for g in G_body0))
    cos_scale = Iz / G0
    nutation = lambda r: jnp.arccos(jnp.clip(cos_scale * r, -1, 1))  # noqa: E731

    def nutation_rate(r, f):  # d theta / dt = -Iz r' / (|G| sin theta); 0 where sin theta = 0
        return -safe_div(cos_scale * f, safe_sqrt(1 - (cos_scale * r) ** 2))

    rate_of_r = lambda w: coefficients[2] * w[0] * w[1]  # noqa: E731

    def sample(acc, omega, t, h):
        """Fold the state at time ``t`` (``h`` after the previous sample) into ``acc``."""
        pn, qn, rn = omega
        f = rate_of_r(omega)
        turns, s, value = _hermite_turn(acc["r"], acc["f"], rn, f, h)
        is_max = turns & (acc["f"] > 0)
        t_max = t - h + s * h
        count = acc["r_maxima"] + is_max
        theta, theta_rate = nutation(rn), nutation_rate(rn, f)
        # trapezoid with the Hermite end correction: O(h^4) per interval
        area = 0.5 * h * (acc["theta"] + theta) + h * h / 12 * (acc["theta_rate"] - theta_rate)
        return {
            "r": rn,
            "f": f,
            "theta": theta,
            "theta_rate": theta_rate,
            "theta_integral": acc["theta_integral"] + area,
            "r_min": jnp.minimum(acc["r_min"], jnp.minimum(value, rn)),
            "r_max": jnp.maximum(acc["r_max"], jnp.maximum(value, rn)),
            "p_min": jnp.minimum(acc["p_min"], pn),
            "p_max": jnp.maximum(acc["p_max"], pn),
            "q_min": jnp.minimum(acc["q_min"], qn),
            "q_max": jnp.maximum(acc["q_max"], qn),
            "r_maxima": count,
            "t_first": jnp.where(is_max & (count == 1), t_max, acc["t_first"]),
            "t_last": jnp.where(is_max, t_max, acc["t_last"]),
        }

    zero = jnp.zeros_like(p)
    acc0 = {
        "r": r, "f": rate_of_r(omega0), "theta": nutation(r),
        "theta_rate": nutation_rate(r, rate_of_r(omega0)), "theta_integral": zero,
        "r_min": r, "r_max": r, "p_min": p, "p_max": p, "q_min": q, "q_max": q,
        "r_maxima": zero, "t_first": zero, "t_last": zero,
    }  # fmt: skip
    y0 = unchecked(QuaternionState, omega=tuple(omega0), q=tuple(q0))
    step = lambda _, y: rk4_step(derivative, y, dt, coefficients)  # noqa: E731
    h = summary_every * dt

    def block(carry, k):
        y, acc = carry
        y = jax.lax.fori_loop(0, summary_every, step, y, unroll=unroll)
        return (y, sample(acc, y.omega, (k + 1) * h, h)), None

    n_blocks, rest = divmod(n_steps, summary_every)
    (y, acc), _ = jax.lax.scan(block, (y0, acc0), jnp.arange(n_blocks, dtype=dt.dtype))
    if rest:
        y = jax.lax.fori_loop(0, rest, step, y, unroll=math.gcd(rest, unroll))
        acc = sample(acc, y.omega, n_steps * dt, rest * dt)
    return _finish(acc, moments, omega0, q0, y, G_body0, G0)


def finish_on_host(values, horizon):
    """The core's output as summaries: the nutation mean is divided by the horizon here, in
    numpy, because XLA compiles that division differently when sharded (1 ulp apart)."""
    values = dict(values)
    values["nutation_mean"] = values.pop("nutation_integral") / values["nutation_min"].dtype.type(horizon)
    return {k: values[k] for k in SUMMARY_FIELDS}


def _finish(acc, moments, omega0, q0, y, G_body0, G0):
    Ix, Iy, Iz = moments
    cos_scale = Iz / G0
    lo = jnp.stack([acc["p_min"], acc["q_min"], acc["r_min"]])
    hi = jnp.stack([acc["p_max"], acc["q_max"], acc["r_max"]])
    keeps = (lo > 0) | (hi < 0)
    n_keep = keeps.sum(axis=0)
    axis = jnp.where(n_keep == 1, jnp.argmax(keeps, axis=0), -1)
    I = jnp.stack(jnp.broadcast_arrays(Ix, Iy, Iz))  # noqa: E741
    I_axis = jnp.take_along_axis(I, jnp.maximum(axis, 0)[None], axis=0)[0]
    regime = jnp.where(I_axis >= I.max(axis=0), 1, jnp.where(I_axis <= I.min(axis=0), -1, 0))
    regime = jnp.where(axis >= 0, regime, 0)
    nearest = jnp.argmax(jnp.abs(jnp.stack(G_body0)), axis=0)
    flips = jnp.take_along_axis((lo < 0) & (hi > 0), nearest[None], axis=0)[0]

    count = acc["r_maxima"]
    period = jnp.where(count >= 2, (acc["t_last"] - acc["t_first"]) / jnp.maximum(count - 1, 1), jnp.nan)
    energy = lambda w: Ix * w[0] ** 2 + Iy * w[1] ** 2 + Iz * w[2] ** 2  # noqa: E731
    T0 = energy(omega0)
    G_inertial = lambda s, q: _rotate_to_inertial(q, (Ix * s[0], Iy * s[1], Iz * s[2]))  # noqa: E731
    dG = [a - b for a, b in zip(G_inertial(y.omega, y.q), G_inertial(omega0, q0), strict=True)]
    return {
        "nutation_min": jnp.arccos(jnp.clip(cos_scale * acc["r_max"], -1, 1)),
        "nutation_max": jnp.arccos(jnp.clip(cos_scale * acc["r_min"], -1, 1)),
        "nutation_integral": acc["theta_integral"],  # / horizon on the host: see finish_on_host
        "r_amplitude": 0.5 * (acc["r_max"] - acc["r_min"]),
        "r_period": period,
        "r_maxima": count.astype(jnp.int32),
        "spin_axis": axis.astype(jnp.int8),
        "regime": regime.astype(jnp.int8),
        "flips": flips,
        "separatrix_margin": separatrix_margin(unchecked(Inertia, Ix=Ix, Iy=Iy, Iz=Iz), tuple(omega0)),
        "energy_drift": jnp.abs(energy(y.omega) - T0) / T0,
        "momentum_drift": jnp.sqrt(sum(d * d for d in dG)) / G0,
    }


def _rotate_to_inertial(q, v):
    """``A(q)^T v`` on component rows, with ``A(q)`` of ``quaternion_to_matrix`` (also for a
    quaternion whose norm has drifted): ``(q4^2 - |e|^2) v + 2 (e.v) e + 2 q4 e x v``."""
    q1, q2, q3, q4 = q
    x, y, z = v
    scale = q4 * q4 - (q1 * q1 + q2 * q2 + q3 * q3)
    dot = 2 * (q1 * x + q2 * y + q3 * z)
    return (
        scale * x + dot * q1 + 2 * q4 * (q2 * z - q3 * y),
        scale * y + dot * q2 + 2 * q4 * (q3 * x - q1 * z),
        scale * z + dot * q3 + 2 * q4 * (q1 * y - q2 * x),
    )


_STATIC = ("n_steps", "summary_every", "unroll")


@functools.cache
def summarize_core():
    """The jitted core, with the CPU options of ``propagate`` where this backend accepts them."""
    return jax.jit(_summarize_core, static_argnames=_STATIC, compiler_options=cpu_compiler_options() or None)
