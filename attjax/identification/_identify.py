"""Inertia identification from measured spin histories: Levenberg-Marquardt (or Adam) through
the propagator, a data-driven start, a growing horizon, and honest uncertainty.

Only ``Iy/Ix`` and ``Iz/Ix`` can be identified from torque-free motion: scaling all moments
leaves ``omega(t)`` (and the attitude) unchanged.

Parametrisation. With ``s = ((Iy + Iz - Ix), (Ix + Iz - Iy), (Ix + Iy - Iz)) / 2`` (the
second moments of the mass distribution), a body is physical exactly when ``s >= 0``. The
solver works on ``u = (log(s_x / s_z), log(s_y / s_z))``: every ``u`` in the plane is a
physical body, so every iterate is one (flat bodies, ``s_i = 0``, are the limit ``u -> inf``).
The rates ``omega0`` are free; the initial attitude (when quaternions are observed) is
``q0 = dq(delta) * q_ref``, a small body-frame rotation ``delta`` of a reference.

Recovery. A fit that stops in a local minimum (residuals significantly above the data's
noise: near the separatrix, where the time spent by the unstable axis moves every later
oscillation) is refitted by multiple shooting (the tensor fit's ``Segments`` and ``recover``,
on the principal model) and then once more over the whole history.

The times may have any increasing spacing: the start's local fits take any (``local_polynomial``),
the RK4 model takes each interval in equal steps (``time_blocks``, as ``propagate``'s ``times``),
and so do the segments of multiple shooting. The times are data to the compiled model (the
``clock``), so fits at other times of one layout (samples, steps per block) share its programs.
"""

import dataclasses
import math
import typing

import jax.numpy as jnp
import numpy as np

from ..base._compile import bucket, jit
from ..dynamics._rotations import quaternion_multiply, small_rotation
from ..solvers._integrate import time_blocks
from ._fit_result import DELTA_NAMES, RATE_NAMES, RATIO_NAMES, InertiaFit, explain_degeneracy, fitted_period
from ._least_squares import (
    covariance_from_information,
    default_window,
    jacobian,
    model_step,
    oscillation_period,
    residuals,
    solve,
    windows_of,
)
from ._models import Adam
from ._parameters import principal_layout, ratios_to_u, u_to_ratios
from ._telemetry import (
    MAX_PADDED_SAMPLES,
    TensorData,
    TensorProblem,
    fit_tensor,
    local_polynomial,
    padded_samples,
    recover,
)
from ._verdicts import MODEL_FLOOR, explains, local_minimum_margin, rate_floor, unexplained_message

MIN_SAMPLES = 3
# the tensor fit's start differentiates each sample's local cubic, a least-squares fit through
# at least 5 samples (order + 2: a cubic through 4 leaves no residual, so no noise to estimate)
TENSOR_MIN_SAMPLES = 5


# --- parametrisation -----------------------------------------------------------------
RATES_FIT = principal_layout(False)  # the rates-only first fit: its columns lead every layout


# --- the model -----------------------------------------------------------------------
def model_and_clock(t, substeps, kind):
    """``(model, clock)`` of rates sampled at the times ``t`` (s, any increasing spacing), in RK4
    steps of at most the median spacing over ``substeps``: the principal ``TensorProblem`` (rates
    only; ``dataclasses.replace`` adds the attitudes) and ``clock = (times, starts, ends,
    index)``, the times from the first, RK4's blocks and the block after which each sample
    falls. The clock is data, so that fits at other times of one layout share their programs."""
    times = np.asarray(t, float) - t[0]
    every, starts, ends, index = time_blocks(times, float(np.median(np.diff(times))) / substeps)
    blocks = tuple(int(i) for i in index)
    model = TensorProblem(len(times), 0, False, every, principal=True, propagator=kind, sample_blocks=blocks)
    return model, (times, starts, ends, index)


def principal_data(q_ref, omega, q, weights, clock, attitude):
    """The principal model's ``TensorData``: the rates ``omega`` ``(B, n_t, 3)``, with attitudes
    ``q`` ``(B, n_t, 4)`` and their reference ``q_ref`` ``(B, 4)``, each group weighted by its
    ``weights`` ``(B,)`` (one over its noise, as ``(B, 1, 1)``: one per body, broadcast over the
    samples), on the ``clock``."""
    times, starts, ends, index = clock
    w_rate, w_att = (jnp.asarray(w)[:, None, None] for w in weights)
    return TensorData(omega, w_rate, (starts, ends), q_ref=q_ref, q_obs=q if attitude else None,
                      q_weights=w_att if attitude else None, index=index, times=times)  # fmt: skip


def _natural(theta, q_ref, attitude):
    """``theta`` (``principal_layout(attitude)``) -> ``(ratios, omega0, q0)``."""
    x = principal_layout(attitude).split(theta)
    q0 = quaternion_multiply(small_rotation(x["delta"]), q_ref) if attitude else q_ref
    return u_to_ratios(x["u"]), x["omega0"], q0


# --- the data-driven start -----------------------------------------------------------
def initial_guess(t, omega):
    """Data-driven start for one history at any increasing times: ``(ratios (2,), omega0 (3,),
    period, noise)``.

    Rates are smoothed and differentiated by local cubic fits (``local_polynomial``; on a
    uniform grid, a Savitzky-Golay filter), and Euler's equations (``Ix = 1``) are solved for
    ``(Iy, Iz)`` by linear least squares on the samples whose fit is centred on them; the
    result is moved inside the physical region. ``omega0`` is the first sample's fit; the
    period is twice the mean spacing of the mean-crossings of the most varying rate; the noise
    (rad/s) is the centred fits' residual spread, corrected for each fit's own leverage.
    """
    n = len(t)
    window = default_window(n)
    order = min(3, window - 2)  # at least one degree of freedom left for the noise estimate
    value, slope, leverage = local_polynomial(t, omega, window, order)
    centred = slice(window // 2, n - (window - 1 - window // 2))  # away from the clipped ends
    (p, q, r), (dp, dq, dr) = value[centred].T, slope[centred].T
    blocks = [
        (np.stack([q * r, -q * r], -1), dp),
        (np.stack([dq, -p * r], -1), -p * r),
        (np.stack([p * q, dr], -1), p * q),
    ]
    # Unscaled rows: each residual carries the derivative's noise (times Ix, Iy or Iz), so
    # ordinary least squares weights them about equally, as they should be.
    A = np.concatenate([blk[0] for blk in blocks])
    b = np.concatenate([blk[1] for blk in blocks])
    ratios = np.array([0.9, 0.6])  # neutral fallback when the rates do not vary
    if np.linalg.matrix_rank(A, tol=1e-8 * max(np.abs(A).max(), 1e-300)) == 2:
        ratios = np.linalg.lstsq(A, b, rcond=None)[0]
    y, z = ratios
    s = np.array([(y + z - 1) / 2, (1 + z - y) / 2, (1 + y - z) / 2])
    if not np.all(np.isfinite(s)) or s.max() <= 0:
        s = np.array([0.25, 0.2, 0.1])
    s = np.maximum(s, 0.02 * s.max())
    ratios = np.array([(s[0] + s[2]) / (s[1] + s[2]), (s[0] + s[1]) / (s[1] + s[2])])
    residual = (omega - value)[centred] ** 2 / (1 - leverage[centred, None])
    return ratios, value[0], oscillation_period(t[centred], value[centred]), np.sqrt(np.mean(residual))


# --- the fit -------------------------------------------------------------------------
class PrincipalStart(typing.NamedTuple):
    """A principal fit's start (``principal_start``): the rates ``omega`` ``(B, n_t, 3)`` and
    attitudes ``q`` ``(B, n_t, 4)`` (zero without), the reference attitude ``q_ref`` ``(B, 4)``,
    the parameters' ``layout``, ``theta`` and their ``scale`` ``(B, P)``, the rates' period and
    noise per body from the local fits, the RK4 ``substeps`` per median spacing, and the rates'
    rms ``data_rms`` ``(B,)``."""

    omega: object
    q: object
    q_ref: object
    layout: object
    theta: object
    scale: object
    period: object
    noise: object
    substeps: int
    data_rms: object


def principal_start(history, model):
    """The data-driven start of a principal fit of ``history`` (``initial_guess`` per body, or
    the ``model``'s ``ratios_guess``): a ``PrincipalStart``."""
    t, sigma = history.t, history.sigma
    omega = history.omega[None] if history.single else history.omega
    B, n_t = omega.shape[:2]
    attitude = history.has_attitudes
    q = history.q.reshape(B, n_t, 4) if attitude else np.zeros((B, n_t, 4))
    guesses = [initial_guess(t, w) for w in omega]
    ratios0 = np.array([g[0] for g in guesses])
    if model.ratios_guess is not None:  # physical, checked by the model
        if model.ratios_guess.ndim == 2 and len(model.ratios_guess) != B:
            raise ValueError(f"ratios_guess has {len(model.ratios_guess)} rows for {B} spacecraft")
        ratios0 = np.broadcast_to(model.ratios_guess, (B, 2)).copy()
    omega0 = np.array([g[1] for g in guesses])
    period = np.array([g[2] for g in guesses])
    noise = np.array([g[3] for g in guesses])
    substeps = model.substeps
    if substeps is None:
        substeps = _model_substeps(
            omega, np.median(np.diff(t)), t[-1] - t[0], noise if sigma is None else np.asarray(sigma, float)
        )
    data_rms = np.sqrt(np.mean(omega**2, axis=(1, 2)))  # per body: the scale of the rates
    rate_scale = np.where(data_rms > 0, data_rms, 1.0)
    q_ref = q[:, 0] if attitude else np.tile([0.0, 0.0, 0.0, 1.0], (B, 1))
    layout = principal_layout(attitude)
    theta = layout.join({"u": np.asarray(ratios_to_u(jnp.asarray(ratios0))), "omega0": omega0,
                         "delta": np.zeros((B, 3))})  # fmt: skip
    scale = layout.join({"u": np.ones((B, 2)), "omega0": np.repeat(rate_scale[:, None], 3, 1),
                         "delta": np.ones((B, 3))})  # fmt: skip
    return PrincipalStart(omega, q, q_ref, layout, theta, scale, period, noise, substeps, data_rms)


def fit_principal(history, model, solver, max_relative_error):
    """The principal model's fit (``fit`` with a ``PrincipalModel``) of a ``History`` with rates
    and no inputs: an ``InertiaFit``.

    The start (``initial_guess``: Euler's equations on locally fitted, differentiated rates, or
    the model's ``ratios_guess``) begins a fit whose fitted horizon grows from a quarter of the
    rates' oscillation period, doubling, to the whole history, so that long, multi-modal misfits
    are approached from a basin that contains the answer. A fit that stops in a local minimum is
    refitted by multiple shooting. With attitudes, the rates are fitted first, then both groups,
    each weighted by its noise."""
    t, sigma, sigma_attitude, single = history.t, history.sigma, history.sigma_attitude, history.single
    adam = isinstance(solver, Adam)
    start = principal_start(history, model)
    omega, q, q_ref, layout, theta, scale, period, noise, substeps, data_rms = start
    kind = model.propagator
    B, n_t = omega.shape[:2]
    attitude = history.has_attitudes
    P = layout.size
    rates = layout.columns(*RATES_FIT.names)
    windows = windows_of(n_t, (t[-1] - t[0]) / (n_t - 1), period)

    rate_model, clock = model_and_clock(t, substeps, kind)
    full_model = dataclasses.replace(rate_model, attitude=attitude)
    # Rates first (any weight: one group), then with attitudes, weighted by the estimated noise.
    rate_data = principal_data(q_ref, omega, q, (jnp.ones(B), jnp.ones(B)), clock, False)
    theta[:, rates], iterations, converged = solve(
        solver, rate_model, theta[:, rates], scale[:, rates], rate_data, windows, noise
    )
    sigmas, rms = _noise(rate_model, clock, theta[:, rates], q_ref, omega, q, sigma, None, P, data_rms)
    # Perhaps a local minimum: residuals significantly above the noise the data show by
    # themselves (4 standard deviations of a rms over 3 n_t residuals). Multiple shooting
    # (Levenberg-Marquardt's) tries again, and the better fit is kept.
    significant = local_minimum_margin(n_t)
    suspect = (rms[0] > (1 + significant) * np.maximum(noise, rate_floor(data_rms))) & (not adam)
    recovered, n_segments = np.zeros(B, bool), 0
    if suspect.any():
        at = np.flatnonzero(suspect)
        weights = (1 / jnp.asarray(noise[at]), jnp.ones(len(at)))
        some = principal_data(q_ref[at], omega[at], q[at], weights, clock, False)
        retry, more, retry_converged, n_segments = recover(
            rate_model, theta[at][:, rates], scale[at][:, rates], some, 1 / noise[at][None],
            windows[0][at].max(), solver, n_t,
        )  # fmt: skip
        iterations[at] += more
        _, retry_rms = _noise(
            rate_model, clock, retry, q_ref[at], omega[at], q[at], sigma, None, P, data_rms[at]
        )
        better = retry_rms[0] < rms[0][at]
        theta[at[better], rates], converged[at[better]] = retry[better], retry_converged[better]
        recovered[at] = retry_rms[0] < (1 - significant) * rms[0][at]
        sigmas, rms = _noise(rate_model, clock, theta[:, rates], q_ref, omega, q, sigma, None, P, data_rms)
    if attitude:
        sigmas, rms = _noise(full_model, clock, theta, q_ref, omega, q, sigma, sigma_attitude, P, data_rms)
        for _ in range(2):  # refit with the noise-weighted attitudes, then re-estimate the noise
            weights = (1 / jnp.asarray(sigmas[0]), 1 / jnp.asarray(sigmas[1]))
            theta, more, converged = solve(
                solver,
                full_model,
                theta,
                scale,
                principal_data(q_ref, omega, q, weights, clock, True),
                windows[-1:],
            )
            iterations = iterations + more
            sigmas, rms = _noise(
                full_model, clock, theta, q_ref, omega, q, sigma, sigma_attitude, P, data_rms
            )
    return _result(full_model, clock, start, theta, sigmas, rms, iterations, converged, max_relative_error, t,
                   single, recovered, n_segments)  # fmt: skip


def _model_substeps(omega, dt, span, noise):
    """RK4 steps per ``dt`` s, the median spacing (see ``model_step``)."""
    return max(1, math.ceil(dt / model_step(omega, span, noise)))


def _noise(model, clock, theta, q_ref, omega, q, sigma, sigma_attitude, P, data_rms):
    """Per body ``((sigma_rates, sigma_attitude), (rms_rates, rms_attitude))``: the noise
    given, or from the residuals (with a floor at the model's own accuracy, 1e-9 of the
    rates' rms ``data_rms``, for noise-free data); and the residuals' plain rms (the fit's
    compiled ``residuals`` at unit weights)."""
    B, n_t = omega.shape[:2]
    unit = (jnp.ones(B), jnp.ones(B))
    r = residuals(model, jnp.asarray(theta), principal_data(q_ref, omega, q, unit, clock, model.attitude))
    rms_rates, *rms_attitude = np.sqrt(np.mean(np.asarray(r).reshape(B, -1, n_t * 3) ** 2, axis=2)).T
    m = n_t * (6 if model.attitude else 3)
    dof = max(m - P, 1) / m
    floor = rate_floor(data_rms)
    s_rate = (
        np.broadcast_to(np.asarray(sigma, float), (B,))
        if sigma is not None
        else np.maximum(rms_rates / np.sqrt(dof), floor)
    )
    if not model.attitude:
        return (s_rate, np.ones(B)), (rms_rates, None)
    (att_rms,) = rms_attitude
    s_att = (
        np.broadcast_to(np.asarray(sigma_attitude, float), (B,))
        if sigma_attitude is not None
        else np.maximum(att_rms / np.sqrt(dof), MODEL_FLOOR)
    )
    return (s_rate, s_att), (rms_rates, att_rms)


@jit(static_argnames=("model",))
def _information(model, natural, data):
    """Fisher information ``J^T J`` of the whitened residuals in the natural parameters
    ``(Iy/Ix, Iz/Ix, p0, q0, r0[, delta])``, ``(B, P, P)``, on the principal model's ``data``
    (``q_ref`` the fitted ``q0``)."""

    def whitened(nat):
        x = principal_layout(model.attitude, natural=True).split(nat)
        q_start = (
            quaternion_multiply(small_rotation(x["delta"]), data.q_ref) if model.attitude else data.q_ref
        )
        return model.natural_residuals(x["ratios"], x["omega0"], q_start, data)

    _, J = jacobian(whitened, natural)
    return jnp.einsum("bmp,bmq->bpq", J, J)


def _result(model, clock, start, theta, sigmas, rms, iterations, converged, max_relative_error, t, single,
            recovered, n_segments):  # fmt: skip
    """The ``InertiaFit`` at the optimum ``theta`` from the fit's ``start`` (its data, noise,
    period and rates' scale ``data_rms``); ``rms`` are its residuals' (rates, attitudes), per
    body; ``recovered`` the bodies that multiple shooting over ``n_segments`` took out of a local
    minimum."""
    omega, q, q_ref, period, noise, data_rms = (
        getattr(start, k) for k in ("omega", "q", "q_ref", "period", "noise", "data_rms")
    )
    B = omega.shape[0]
    ratios, omega0, q0 = (
        np.asarray(x) for x in _natural(jnp.asarray(theta), jnp.asarray(q_ref), model.attitude)
    )
    weights = (1 / jnp.asarray(sigmas[0]), 1 / jnp.asarray(sigmas[1]))
    layout = principal_layout(model.attitude, natural=True)
    natural = layout.join({"ratios": ratios, "omega0": omega0, "delta": np.zeros((B, 3))})
    data = principal_data(jnp.asarray(q0), jnp.asarray(omega), jnp.asarray(q), weights, clock, model.attitude)
    F = np.asarray(_information(model, jnp.asarray(natural), data))
    S = np.ones((B, F.shape[-1]))
    S[:, layout.columns("omega0")] = data_rms[:, None]
    covariance = covariance_from_information(F, S)
    errors = np.sqrt(np.diagonal(covariance, axis1=1, axis2=2))
    ratio_errors = layout.split(errors)["ratios"]
    identifiable = np.isfinite(ratio_errors) & (ratio_errors < max_relative_error * np.abs(ratios))
    degenerate = ~identifiable.all(axis=1)

    rate_rms, attitude_rms = rms
    # The optimiser may stop in a wrong minimum: the fit must also explain the data, to
    # within twice the noise the data show by themselves (plus the model's floor).
    floor = rate_floor(data_rms)
    explained = explains(rate_rms, np.maximum(noise, floor))
    tried = f"a local minimum, also after multiple shooting over {n_segments} segments; try ratios_guess"
    messages = tuple(
        explain_degeneracy(
            omega[b],
            max(noise[b], floor[b]),
            identifiable[b],
            ratio_errors[b] / np.abs(ratios[b]),
            fitted_period(ratios[b], omega0[b], period[b]),
            t,
        )
        if degenerate[b]
        else ""
        if explained[b]
        else unexplained_message(rate_rms[b], noise[b], "rad/s", after=tried)
        for b in range(B)
    )
    converged = converged & (explained | degenerate)
    names = layout.labels(ratios=RATIO_NAMES, omega0=RATE_NAMES, delta=DELTA_NAMES)
    pick = (lambda x: None if x is None else x[0]) if single else (lambda x: x)
    return InertiaFit(
        ratios=pick(ratios),
        omega0=pick(omega0),
        q0=pick(q0) if model.attitude else None,
        covariance=pick(covariance),
        standard_errors=pick(errors),
        parameters=names,
        sigma=pick(np.asarray(sigmas[0])),
        sigma_attitude=pick(np.asarray(sigmas[1])) if model.attitude else None,
        residual_rms=pick(rate_rms),
        attitude_rms=pick(attitude_rms),
        iterations=pick(iterations),
        converged=pick(converged),
        identifiable=pick(identifiable),
        degenerate=pick(degenerate),
        message=messages[0] if single else messages,
        recovered=pick(recovered),
    )


def tensor_arguments(history, model, pad_bodies=True):
    """The validated arguments of ``_telemetry.fit_tensor`` (and ``tensor_start``) for a
    ``TensorModel`` of a ``History``, their bodies padded to a bucket where ``pad_bodies`` and
    the fit is small, and the number of bodies: ``(kwargs, n_bodies)``."""
    t, omega, q = history.t, history.omega, history.q
    sigma, sigma_attitude = history.sigma, history.sigma_attitude
    if len(t) < TENSOR_MIN_SAMPLES:
        raise ValueError(
            f"t has {len(t)} samples; the tensor fit needs at least {TENSOR_MIN_SAMPLES} (its start "
            "fits a cubic through each sample's neighbours)"
        )
    gyro_bias = model.gyro_bias
    rates = history.has_rates
    if not rates:
        asked = {"gyro_bias": gyro_bias or None, "scale_factors": model.scale_factors or None}
        for name, value in asked.items():
            if value is not None:
                raise ValueError(
                    f"TensorModel's {name} needs measured rates (omega); this history has attitudes only"
                )
    torque_model = model.torque_model
    if torque_model is not None and q is None:
        raise ValueError(
            "the torque_model needs the attitude: give the History's q (star-tracker quaternions), whose "
            "local fits start the fit and whose first sample starts its attitude"
        )
    dipole = model.residual_dipole
    if dipole is not None and q is None:
        raise ValueError(
            "fitting a residual dipole needs the attitude: its torque m x B_body turns with the body, "
            "and from rates alone the field's direction in the body is unknown. Give the History's q "
            "(star-tracker quaternions)"
        )
    single, n_bodies = history.single, history.n_bodies
    omega, q = (x[None] if single and x is not None else x for x in (omega, q))
    rotor, torque = history.rotor_momentum, history.torque
    # the bodies padded to a bucket (each fit is its body's own), so that other counts in the
    # bucket share the compiled programs; the padding bodies are the last one again, cut below
    small = bucket(n_bodies) * len(t) <= MAX_PADDED_SAMPLES
    n_padded = bucket(n_bodies) if pad_bodies and small else n_bodies

    def padded(x, per_body_ndim):  # only what has one entry per body (sigma may be a scalar)
        return x if np.ndim(x) != per_body_ndim else padded_samples(np.asarray(x, float), n_padded, axis=0)

    omega, q, sigma, sigma_attitude = (
        padded(x, k) for x, k in ((omega, 3), (q, 3), (sigma, 1), (sigma_attitude, 1))
    )
    rotor, torque = (None if x is None else (x[0], padded(x[1], 3)) for x in (rotor, torque))
    kwargs = dict(
        t=t,
        omega=omega,
        sigma=sigma,
        rotor_momentum=rotor,
        gyro_bias=rates if gyro_bias is None else bool(gyro_bias),
        torque=torque,
        disturbance=model.disturbance,
        huber=None if model.loss is None else model.loss.threshold,
        scale_factors=model.scale_factors,
        q_obs=q,
        sigma_attitude=sigma_attitude,
        torque_model=torque_model,
        dipole=dipole,
    )
    return kwargs, n_bodies


def fit_tensor_model(history, model, solver, max_relative_error):
    """The tensor model's fit (``fit`` with a ``TensorModel``) of a ``History``: an ``InertiaFit``
    (see ``_telemetry.fit_tensor``)."""
    if isinstance(solver, Adam):
        raise ValueError("the tensor model is fitted by LevenbergMarquardt(), not Adam")
    kwargs, n_bodies = tensor_arguments(history, model)
    t, omega = kwargs.pop("t"), kwargs.pop("omega")
    fields = fit_tensor(t, omega, max_iterations=solver.max_iterations, max_relative_error=max_relative_error,
                        **kwargs)  # fmt: skip
    pick = (lambda x: x[0]) if history.single else (lambda x: x[:n_bodies])
    shared = ("parameters", "scale_observable")
    fields = {k: v if k in shared or v is None else pick(v) for k, v in fields.items()}
    return InertiaFit(**(dict(q0=None, sigma_attitude=None, attitude_rms=None) | fields))
