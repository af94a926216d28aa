"""The sweep's per-body summaries, an observer of the integration loop (``SweepSummaries``).

Sweep summaries. Every ``summary_every`` steps (a "sample") the accumulators are updated.
Between two samples ``r(t)`` is the cubic Hermite interpolant of its values and rates at
both ends: where ``r'`` changes sign, the interpolant's extremum gives the time and value of
a maximum or minimum of ``r`` to ``O(h^4)`` in the value and ``O(h^3)`` in the time, for
``h = summary_every * dt``. Torque-free and rotor-free, ``|G|`` is conserved, so the
nutation angle ``theta = arccos(Iz r / |G|)`` is a decreasing function of ``r``: its
extremes are those of ``r``, and its time mean is the trapezoidal rule with the Hermite end
correction (``h^2/12`` times the change of ``theta'``) over the samples. With torques or a
rotor momentum ``|G|`` changes, so the nutation comes from the actual total momentum
``M = J omega + h``: ``theta = arccos(M_z / |M|)``, with ``theta'`` from ``M' = J omega' + h'``,
and its extremes from the same Hermite rule applied to ``theta`` itself.

The loop stores each sampled state before the summaries read it (``materialize``): otherwise
XLA's CPU backend fuses every accumulator's update with the steps before it and recomputes
those steps once per accumulator, which made the summaries cost more than the propagation
itself. With it, 5 unrolled steps per sample beat 10.
"""

import dataclasses
from typing import ClassVar

import jax.numpy as jnp

from ..base._numerics import arccos, safe_div, safe_sqrt
from ..base._pytree import unchecked
from ..base._spline import hermite
from ..dynamics._inertia import Inertia
from ..dynamics._invariants import separatrix_margin
from ..solvers._observers import AbstractObserver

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
        "|G|^2 / (2 T I_mid) - 1 at t = 0: > 0 major-axis, < 0 minor-axis regime (analytic; "
        "the rigid body's, NaN with a rotor momentum)",
    ),
    "energy_drift": ("1", "|T(end) - T(0)| / T(0) (with torques: their work, not an error)"),
    "momentum_drift": (
        "1",
        "|M_I(end) - M_I(0)| / |M(0)| of the total momentum M = J omega + h, inertial components "
        "(with torques: their impulse, not an error)",
    ),
}
"""The sweep summaries' fields: ``name -> (unit, meaning)`` (also the metadata of saved sweeps)."""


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
    value = hermite(s, h, r_a, f_a, r_b, f_b)
    return turns, s, jnp.where(turns, value, r_b)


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


@dataclasses.dataclass(frozen=True)
class SweepSummaries(AbstractObserver):
    """The sweep's per-body summaries (``SUMMARY_FIELDS``), sampled every ``every`` steps, of a
    ``QuaternionState`` run with principal moments (see the module notes). ``finish`` gives a
    dict of ``(n,)`` arrays, with ``nutation_integral`` in place of the mean and
    ``momentum_change``, ``momentum_scale`` in place of the drift (see ``finish_on_host``)."""

    every: int
    partial_block: ClassVar[bool] = True
    max_unroll: ClassVar[int] = 5  # see the module notes
    materialize: ClassVar[bool] = True

    def _nutation(self, terms, omega, rates, t):
        """``(theta, theta')`` from the total momentum ``M = J omega + h`` and ``M'``."""
        I = terms.dynamics.inertia
        h, h_rate = terms.rotor(t)
        M = [m * w for m, w in zip((I.Ix, I.Iy, I.Iz), omega, strict=True)]
        dM = [m * w for m, w in zip((I.Ix, I.Iy, I.Iz), rates, strict=True)]
        if h is not None:
            M = [a + b for a, b in zip(M, h, strict=True)]
        if h_rate is not None:
            dM = [a + b for a, b in zip(dM, h_rate, strict=True)]
        size = jnp.sqrt(sum(m * m for m in M))
        cos = jnp.clip(M[2] / size, -1, 1)
        cos_rate = (dM[2] - cos * sum(a * b for a, b in zip(M, dM, strict=True)) / size) / size
        return arccos(cos), -safe_div(cos_rate, safe_sqrt(1 - cos * cos))

    def init(self, t0, y0, field):
        terms = field.terms
        I = terms.dynamics.inertia
        p, q, r = y0.omega
        f = field(t0, y0).omega
        zero = jnp.zeros_like(p)
        acc = {
            "r": r, "f": f[2], "theta_integral": zero,
            "r_min": r, "r_max": r, "p_min": p, "p_max": p, "q_min": q, "q_max": q,
            "r_maxima": zero, "t_first": zero, "t_last": zero,
        }  # fmt: skip
        # the initial total momentum |M0| (|G0| for a rigid body), computed once
        M0 = (I.Ix * p, I.Iy * q, I.Iz * r)
        h0, _ = terms.rotor(t0)
        if h0 is not None:
            M0 = tuple(m + x for m, x in zip(M0, h0, strict=True))
        acc["M0"] = jnp.sqrt(sum(g * g for g in M0))
        if terms.free:
            acc["cos_scale"] = cos_scale = I.Iz / acc["M0"]
            acc["theta"] = arccos(jnp.clip(cos_scale * r, -1, 1))
            acc["theta_rate"] = -safe_div(cos_scale * f[2], safe_sqrt(1 - (cos_scale * r) ** 2))
        else:
            acc["t"] = acc["t0"] = jnp.asarray(t0)
            acc["theta"], acc["theta_rate"] = self._nutation(terms, y0.omega, f, t0)
            acc["theta_min"], acc["theta_max"] = acc["theta"], acc["theta"]
        return acc

    def update(self, acc, t, h, y, flag, field):
        """Fold the state at time ``t`` (``h`` after the previous sample) into ``acc``."""
        pn, qn, rn = y.omega
        rates = field(t, y).omega
        f = rates[2]
        turns, s, value = _hermite_turn(acc["r"], acc["f"], rn, f, h)
        is_max = turns & (acc["f"] > 0)
        t_max = t - h + s * h
        count = acc["r_maxima"] + is_max.astype(acc["r_maxima"].dtype)
        terms = field.terms
        out = {"M0": acc["M0"]}
        if terms.free:
            out["cos_scale"] = cos_scale = acc["cos_scale"]
            theta = arccos(jnp.clip(cos_scale * rn, -1, 1))
            theta_rate = -safe_div(cos_scale * f, safe_sqrt(1 - (cos_scale * rn) ** 2))
        else:
            theta, theta_rate = self._nutation(terms, y.omega, rates, t)
            _, _, extremum = _hermite_turn(acc["theta"], acc["theta_rate"], theta, theta_rate, h)
            out["theta_min"] = jnp.minimum(acc["theta_min"], jnp.minimum(extremum, theta))
            out["theta_max"] = jnp.maximum(acc["theta_max"], jnp.maximum(extremum, theta))
            out["t"], out["t0"] = jnp.asarray(t, acc["t"].dtype), acc["t0"]
        # trapezoid with the Hermite end correction: O(h^4) per interval
        area = 0.5 * h * (acc["theta"] + theta) + h * h / 12 * (acc["theta_rate"] - theta_rate)
        out.update(
            {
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
        )
        return out, None

    def finish(self, acc, outputs, y0, y, flag, field):
        terms = field.terms
        I = terms.dynamics.inertia
        Ix, Iy, Iz = I.Ix, I.Iy, I.Iz
        omega0, q0 = y0.omega, y0.q
        G_body0 = (Ix * omega0[0], Iy * omega0[1], Iz * omega0[2])
        lo = jnp.stack([acc["p_min"], acc["q_min"], acc["r_min"]])
        hi = jnp.stack([acc["p_max"], acc["q_max"], acc["r_max"]])
        keeps = (lo > 0) | (hi < 0)
        n_keep = keeps.sum(axis=0)
        axis = jnp.where(n_keep == 1, jnp.argmax(keeps, axis=0), -1)
        moments = jnp.stack(jnp.broadcast_arrays(Ix, Iy, Iz))
        I_axis = jnp.take_along_axis(moments, jnp.maximum(axis, 0)[None], axis=0)[0]
        regime = jnp.where(I_axis >= moments.max(axis=0), 1, jnp.where(I_axis <= moments.min(axis=0), -1, 0))
        regime = jnp.where(axis >= 0, regime, 0)
        h0, _ = terms.rotor(acc["t0"]) if terms.dynamics.rotor_momentum is not None else (None, None)
        total0 = G_body0 if h0 is None else tuple(g + x for g, x in zip(G_body0, h0, strict=True))
        nearest = jnp.argmax(jnp.abs(jnp.stack(jnp.broadcast_arrays(*total0))), axis=0)
        flips = jnp.take_along_axis((lo < 0) & (hi > 0), nearest[None], axis=0)[0]

        count = acc["r_maxima"]
        period = jnp.where(count >= 2, (acc["t_last"] - acc["t_first"]) / jnp.maximum(count - 1, 1), jnp.nan)
        energy = lambda w: Ix * w[0] ** 2 + Iy * w[1] ** 2 + Iz * w[2] ** 2  # noqa: E731
        T0 = energy(omega0)
        h_end, _ = terms.rotor(acc["t"]) if terms.dynamics.rotor_momentum is not None else (None, None)

        def total_inertial(s, q, h):
            m = (Ix * s[0], Iy * s[1], Iz * s[2])
            return _rotate_to_inertial(q, m if h is None else tuple(a + b for a, b in zip(m, h, strict=True)))

        dG = [
            a - b
            for a, b in zip(total_inertial(y.omega, y.q, h_end), total_inertial(omega0, q0, h0), strict=True)
        ]
        if terms.free:
            cos_scale = acc["cos_scale"]
            nutation_min = arccos(jnp.clip(cos_scale * acc["r_max"], -1, 1))
            nutation_max = arccos(jnp.clip(cos_scale * acc["r_min"], -1, 1))
        else:
            nutation_min, nutation_max = acc["theta_min"], acc["theta_max"]
        margin = separatrix_margin(unchecked(Inertia, Ix=Ix, Iy=Iy, Iz=Iz), tuple(omega0))
        if terms.dynamics.rotor_momentum is not None:
            margin = jnp.full_like(margin, jnp.nan)
        return {
            "nutation_min": nutation_min,
            "nutation_max": nutation_max,
            "nutation_integral": acc["theta_integral"],  # / horizon on the host: see finish_on_host
            "r_amplitude": 0.5 * (acc["r_max"] - acc["r_min"]),
            "r_period": period,
            "r_maxima": count.astype(jnp.int32),
            "spin_axis": axis.astype(jnp.int8),
            "regime": regime.astype(jnp.int8),
            "flips": flips,
            "separatrix_margin": margin,
            "energy_drift": jnp.abs(energy(y.omega) - T0) / T0,
            "momentum_change": jnp.sqrt(sum(d * d for d in dG)),  # / |M0| on the host: finish_on_host
            "momentum_scale": acc["M0"],
        }


def finish_on_host(values, horizon):
    """The summaries from ``SweepSummaries.finish``: the nutation mean and the momentum drift
    are divided here, in numpy, because XLA compiles those divisions differently when
    sharded (1 ulp apart, measured)."""
    values = dict(values)
    values["nutation_mean"] = values.pop("nutation_integral") / values["nutation_min"].dtype.type(horizon)
    values["momentum_drift"] = values.pop("momentum_change") / values.pop("momentum_scale")
    return {k: values[k] for k in SUMMARY_FIELDS}
