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
oscillation) is refitted by multiple shooting (``_Segments``) and then once more over the whole history.

The times may have any increasing spacing: the start's local fits take any (``local_polynomial``),
the RK4 model takes each interval in equal steps (``time_blocks``, as ``propagate``'s ``times``),
and so do the segments of multiple shooting. The times are data to the compiled model (the
``clock``), so fits at other times of one layout (samples, steps per block) share its programs.
"""

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from ..base._checks import check_finite, check_increasing, first_bad, where_text
from ..base._compile import bucket, jit
from ..base._pytree import unchecked
from ..dynamics._inertia import Inertia
from ..dynamics._quaternion import QuaternionState, check_unit_quaternions
from ..dynamics._rotations import attitude_error, quaternion_multiply, small_rotation
from ..dynamics._state import from_rows
from ..dynamics._torques import as_torque
from ..dynamics._vector_field import unchecked_dynamics
from ..exact._exact import exact
from ..solvers._integrate import on_grid, positive_int, time_blocks
from ..typing import Samples3, Samples4, SampleTimes
from ._fit_result import RATE_NAMES, InertiaFit, explain_degeneracy, fitted_period
from ._least_squares import (
    covariance_from_information,
    default_window,
    jacobian,
    model_step,
    oscillation_period,
    residuals,
    solve,
    window_mask,
    windows_of,
)
from ._shooting import CONTINUITY_WEIGHTS, segment_blocks, segment_length, segmented, shoot, shooting_sparsity
from ._telemetry import MAX_PADDED_SAMPLES, fit_tensor, local_polynomial, padded_samples

MIN_SAMPLES = 3
# the tensor fit's start differentiates each sample's local cubic, a least-squares fit through
# at least 5 samples (order + 2: a cubic through 4 leaves no residual, so no noise to estimate)
TENSOR_MIN_SAMPLES = 5


# --- parametrisation -----------------------------------------------------------------
def ratios_to_u(ratios):
    y, z = ratios[..., 0], ratios[..., 1]
    sx, sy, sz = (y + z - 1) / 2, (1 + z - y) / 2, (1 + y - z) / 2
    return jnp.stack([jnp.log(sx / sz), jnp.log(sy / sz)], -1)


def u_to_ratios(u):
    sx, sy = jnp.exp(u[..., 0]), jnp.exp(u[..., 1])
    Ix = sy + 1
    return jnp.stack([(sx + 1) / Ix, (sx + sy) / Ix], -1)


# --- the model -----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Model:
    """Static description of the forward model: ``n_t`` samples, RK4's blocks of ``every``
    steps ending at the samples ``index`` (see ``time_blocks``), the method, what is measured.
    The times themselves are data, the ``clock`` (``model_and_clock``), so that fits at other
    times of one layout share their compiled programs."""

    n_t: int
    every: int
    index: tuple
    kind: str  # "rk4" or "exact"
    attitude: bool

    def states(self, ratios, omega0, q0, clock):
        n = ratios.shape[0]
        inertia = unchecked(Inertia, Ix=jnp.ones(n, ratios.dtype), Iy=ratios[:, 0], Iz=ratios[:, 1])
        state0 = unchecked(QuaternionState, omega=omega0, q=q0)
        times, starts, ends = (jnp.asarray(x, ratios.dtype) for x in clock)
        if self.kind == "exact":
            return exact(state0, inertia, times)
        ys, _ = on_grid(
            state0, unchecked_dynamics(inertia, None, None), (starts, ends), self.every, self.index, (n,)
        )
        return from_rows(ys, (n,), time_axis=True)

    def residuals(self, theta, data):
        """Weighted residuals ``(B, m)`` of the parameters ``theta`` (see ``_natural``) on
        ``data = (q_ref, omega_obs, q_obs, weights, clock)``."""
        q_ref, omega_obs, q_obs, weights, clock = data
        return _residuals(self, *_natural(theta, q_ref), omega_obs, q_obs, weights, clock)

    def mask(self, n_window):
        """0/1 weights ``(B, m)`` keeping the first ``n_window[b]`` samples of each body."""
        return window_mask(self.n_t, 6 if self.attitude else 3, n_window)


def model_and_clock(t, substeps, kind):
    """``(model, clock)`` of rates sampled at the times ``t`` (s, any increasing spacing), in RK4
    steps of at most the median spacing over ``substeps``: the static ``_Model`` and its data,
    ``clock = (times, starts, ends)``, the times from the first and RK4's blocks."""
    times = np.asarray(t, float) - t[0]
    every, starts, ends, index = time_blocks(times, float(np.median(np.diff(times))) / substeps)
    model = _Model(len(times), every, tuple(int(i) for i in index), kind, attitude=False)
    return model, (times, starts, ends)


def _natural(theta, q_ref):
    """``theta = (u1, u2, p0, q0, r0[, delta])`` -> ``(ratios, omega0, q0)``."""
    q0 = q_ref if theta.shape[-1] == 5 else quaternion_multiply(small_rotation(theta[:, 5:8]), q_ref)
    return u_to_ratios(theta[:, :2]), theta[:, 2:5], q0


def _residuals(model, ratios, omega0, q0, omega_obs, q_obs, weights, clock):
    """Weighted residuals ``(B, m)``: rates over ``sigma``, then attitude over its sigma."""
    traj = model.states(ratios, omega0, q0, clock)
    w_rate, w_att = weights
    r = ((traj.omega - omega_obs) * w_rate[:, None, None]).reshape(len(ratios), -1)
    if model.attitude:
        a = attitude_error(traj.q, q_obs) * w_att[:, None, None]
        r = jnp.concatenate([r, a.reshape(len(ratios), -1)], -1)
    return r


# --- recovery from a local minimum: multiple shooting ---------------------------------
@dataclasses.dataclass(frozen=True)
class _Segments:
    """Multiple shooting on the rates (see ``_shooting``): the history cut into
    ``n_segments`` segments of ``length`` samples, each propagated from rates of its own,
    ``theta = (u1, u2, omega_1, ..., omega_K)``. Residuals are the misfit of every sample and
    the jump from each segment's end to the next one's start, weighted by ``continuity``.

    ``data = (omega_obs, present, weights, continuity, grid, positions)``: the rates laid out
    ``(B, K, L, 3)`` (zero past the history's end), ``present`` ``(K, L)`` (0 there), the
    weights ``1 / sigma`` ``(B,)``, the continuity weight, and the segments' blocks and
    sample positions (``segment_blocks``), in RK4 blocks of ``every`` steps."""

    n_t: int
    n_segments: int
    length: int
    every: int

    @property
    def sparsity(self):
        return shooting_sparsity(2, 1, self.n_segments, self.length, 1)

    def residuals(self, theta, data):
        omega_obs, present, weights, continuity, grid, positions = data
        B, K = theta.shape[0], self.n_segments
        ratios = u_to_ratios(theta[:, :2])
        inertia = unchecked(Inertia, Ix=jnp.ones(B, theta.dtype), Iy=ratios[:, 0], Iz=ratios[:, 1])
        starts = theta[:, 2:].reshape(B, K, 3)
        q = jnp.zeros((B, K, 4), theta.dtype).at[..., 3].set(1)
        state0 = unchecked(QuaternionState, omega=starts, q=q)
        states = shoot(state0, unchecked_dynamics(inertia, None, None), self.every, grid, positions, (B,))
        misfit = (states.omega[:, :, :-1] - omega_obs) * present[None, :, :, None]
        jumps = (states.omega[:, :-1, -1] - starts[:, 1:]) * continuity
        return jnp.concatenate([misfit.reshape(B, -1), jumps.reshape(B, -1)], 1) * weights[:, None]

    def mask(self, n_window):
        return jnp.ones((len(n_window), 3 * (self.n_segments * self.length + self.n_segments - 1)))


def _recover(model, theta, t, data, noise, first_window, max_iterations):
    """Multiple shooting from the fitted ratios ``theta (B, 5)`` (``segment_length``), then the
    whole history in one shot from its result, on the rate fit's ``data``: ``(theta,
    iterations, converged, n_segments)``."""
    omega = data[1]
    B, n_t = omega.shape[:2]
    length = segment_length(first_window, n_t)
    observed = segmented(omega, length)
    present = segmented(np.ones((1, n_t)), length)[0]
    K = observed.shape[1]
    _, block_starts, block_ends = data[-1]  # the clock
    blocks = (model.every, block_starts, block_ends, np.asarray(model.index))
    every, grid, positions = segment_blocks(blocks, length)
    segments = _Segments(n_t, K, length, every)
    smooth = [local_polynomial(t, w, min(default_window(n_t), n_t))[0] for w in omega]
    starts = np.stack([s[::length] for s in smooth])  # (B, K, 3)
    x = np.concatenate([theta[:, :2], starts.reshape(B, -1)], 1)
    rate_scale = np.sqrt(np.mean(omega**2, axis=(1, 2)))[:, None]
    x_scale = np.concatenate([np.ones((B, 2)), np.repeat(rate_scale, 3 * K, 1)], 1)
    iterations = np.zeros(B, int)
    for weight in CONTINUITY_WEIGHTS:
        shots = (observed, present, 1 / noise, weight, grid, positions)
        x, more, _ = solve("lm", segments, x, x_scale, shots, [np.full(B, n_t)], max_iterations, 0, 0)
        iterations += more
    one_shot = np.concatenate([x[:, :2], x[:, 2:5]], 1)
    one_shot, more, converged = solve(
        "lm", model, one_shot, x_scale[:, :5], data, [np.full(B, n_t)], max_iterations, 0, 0
    )
    return one_shot, iterations + more, converged, K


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
def _validate(t, omega_obs, q_obs, sigma, sigma_attitude, tensor=False):
    t = np.asarray(t, float)
    if t.ndim != 1:
        raise ValueError(f"t must be a 1-D array of times, got shape {t.shape}")
    if len(t) < MIN_SAMPLES:
        raise ValueError(f"t has {len(t)} samples; a fit needs at least {MIN_SAMPLES}")
    check_finite("t", t)
    check_increasing("t", "t", t)
    if tensor and len(t) < TENSOR_MIN_SAMPLES:
        raise ValueError(
            f"t has {len(t)} samples; the tensor fit needs at least {TENSOR_MIN_SAMPLES} (its start "
            "fits a cubic through each sample's neighbours)"
        )
    if omega_obs is None and (q_obs is None or not tensor):
        raise ValueError("omega_obs is missing: fits from attitudes alone take tensor=True and q_obs")
    if omega_obs is not None:
        omega = np.asarray(omega_obs)
        if omega.ndim not in (2, 3) or omega.shape[-2:] != (len(t), 3):
            raise ValueError(
                f"omega_obs must have shape ({len(t)}, 3) or (n, {len(t)}, 3), got {omega.shape}"
            )
        check_finite("omega_obs", omega)
    if q_obs is not None:
        q = np.asarray(q_obs)
        shape = omega.shape[:-1] + (4,) if omega_obs is not None else None
        if shape is None and (q.ndim not in (2, 3) or q.shape[-2:] != (len(t), 4)):
            raise ValueError(f"q_obs must have shape ({len(t)}, 4) or (n, {len(t)}, 4), got {q.shape}")
        if shape is not None and q.shape != shape:
            raise ValueError(f"q_obs must have shape {shape}, got {q.shape}")
        check_finite("q_obs", q)
        check_unit_quaternions("q_obs", q)
    for name, value in (("sigma", sigma), ("sigma_attitude", sigma_attitude)):
        if value is not None:
            value = np.asarray(value, float)
            check_finite(name, value)
            if (value <= 0).any():
                raise ValueError(f"{name} must be positive, got {value[first_bad(value <= 0)]}")
    return t


def fit_inertia(
    t: SampleTimes,
    omega_obs: Samples3 | None,
    q_obs: Samples4 | None = None,
    *,
    sigma=None,
    sigma_attitude=None,
    ratios_guess=None,
    method="lm",
    model="rk4",
    substeps=None,
    max_iterations=100,
    max_relative_error=0.1,
    adam_steps=3000,
    learning_rate=1e-3,
    tensor=False,
    rotor_momentum=None,
    gyro_bias=None,
    torque=None,
    disturbance_torque=False,
    loss="squared",
    gyro_scale_factors=False,
    torque_model=None,
):
    """Fit ``(Iy/Ix, Iz/Ix)`` and ``omega0`` (and ``q0``) to measured rates (and attitudes).

    ``t``: sample times ``(n_t,)``, s, increasing at any spacing (gaps included).
    ``omega_obs``: body rates ``(n_t, 3)`` rad/s, or ``(n, n_t, 3)`` for ``n`` spacecraft
    fitted in one call (same times). ``q_obs``
    (optional): scalar-last attitude quaternions of the same samples. ``sigma`` (rad/s) and
    ``sigma_attitude`` (rad) are the measurement noise; when omitted they are estimated
    from the residuals. Only the ratios are identifiable: scaling the inertia changes
    nothing observable.

    The default needs no initial guess: ``initial_guess`` (Euler's equations on locally
    fitted, differentiated rates) starts a Levenberg-Marquardt fit whose Jacobian is
    ``jax.jvp`` through the model (``"rk4"``: ``propagate`` at the times ``t``, ``substeps``
    equal steps per median spacing, by default enough for the model error to stay under 1%
    of the noise; or ``"exact"``). The fitted horizon
    grows from a quarter of the rates' oscillation period, doubling, to the whole history, so that long,
    multi-modal misfits are approached from a basin that contains the answer.
    ``ratios_guess`` replaces the start's ratios; ``method="adam"`` uses optax's Adam instead.
    The times are data to the compiled fit: a later fit with as many samples, laid out alike
    (evenly spaced, and the same ``substeps``), reuses its programs (measured: 0.1 s instead
    of 5 s for a second fit of two bodies, 200 samples, at another spacing).

    The covariance is the inverse Fisher information (Gauss-Newton) at the optimum, in units
    of the given or estimated noise. A ratio is ``identifiable`` when its standard error is
    finite and below ``max_relative_error`` of its value; otherwise the fit is
    ``degenerate`` and ``message`` says why (a pure spin, an axisymmetric uniform rotation,
    too short a history). The fit computes in the default float precision (float64 with
    ``jax_enable_x64``); float32 data are promoted.

    ``tensor=True`` fits the whole inertia tensor in the gyro (body) frame instead (see
    ``_telemetry``): a constant gyro bias is estimated unless ``gyro_bias=False``;
    ``rotor_momentum=(t_h, h)`` gives the known wheel momentum as samples ``(n_h,)``,
    ``(n_h, 3)`` (or ``(n, n_h, 3)``), interpolated by a not-a-knot cubic spline, which makes
    the tensor's scale observable (without it the tensor is at unit trace); ``torque=(t_tau,
    tau)`` a known body torque history the same way (so does it); ``disturbance_torque=True``
    also fits an unknown constant body torque. The
    result adds ``tensor``, ``principal_moments``, ``principal_axes``, ``gyro_bias`` (and
    ``disturbance_torque``) with their errors; ``gyro_scale_factors=True`` fits the gyro's
    scale factors ``s`` too (measured rates ``(1 + s) omega + bias``, per axis);
    ``loss="huber"`` uses Huber's loss (iteratively reweighted, the noise from the inliers)
    and reports the ``outliers``, samples beyond 4.5 standard deviations; a principal axis
    whose angle error exceeds ``max_relative_error`` rad also makes the fit degenerate.
    Attitudes ``q_obs`` may join the rates, or stand alone (``omega_obs=None``: star-tracker
    quaternions with no gyro, so no bias); each group is weighted by its noise, given
    (``sigma``, ``sigma_attitude``) or from its residuals, and the result adds ``q0`` (with
    the errors of its rotation ``delta``). ``torque_model`` (with attitudes) adds a torque of
    the attitude, one for all bodies of the call, e.g. ``GravityGradient(CircularOrbit(...))``
    on the absolute times ``t``: gravity gradient scales with the tensor, so by itself it
    leaves the scale unobservable (a torque that is not zero at ``J = 0`` makes it
    observable). The tensor fit uses the RK4 model and Levenberg-Marquardt.

    >>> import jax.numpy as jnp, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0, 0, 1]))
    >>> t = jnp.arange(1000.0)
    >>> data = aj.exact(s0, aj.Inertia(1.0, 0.95, 0.26), t)
    >>> fit = aj.fit_inertia(t, data.omega)
    >>> [round(float(x), 9) for x in fit.ratios], bool(fit.converged), bool(fit.degenerate)
    ([0.95, 0.26], True, False)
    """
    if loss not in ("squared", "huber"):
        raise ValueError(f"loss must be 'squared' or 'huber', got {loss!r}")
    if tensor:
        inputs = dict(rotor_momentum=rotor_momentum, torque=torque, disturbance=bool(disturbance_torque),
                      huber=loss == "huber", scale_factors=bool(gyro_scale_factors),
                      torque_model=torque_model)  # fmt: skip
        return _fit_tensor(t, omega_obs, q_obs, sigma, sigma_attitude, inputs, gyro_bias, method,
                           model, substeps, ratios_guess, max_iterations, max_relative_error)  # fmt: skip
    for name, value in (("rotor_momentum", rotor_momentum), ("gyro_bias", gyro_bias), ("torque", torque),
                        ("disturbance_torque", disturbance_torque or None),
                        ("loss='huber'", None if loss == "squared" else loss),
                        ("gyro_scale_factors", gyro_scale_factors or None),
                        ("torque_model", torque_model)):  # fmt: skip
        if value is not None:
            raise ValueError(f"{name} needs the tensor fit (tensor=True)")
    t = _validate(t, omega_obs, q_obs, sigma, sigma_attitude)
    if method not in ("lm", "adam"):
        raise ValueError(f"method must be 'lm' or 'adam', got {method!r}")
    if model not in ("rk4", "exact"):
        raise ValueError(f"model must be 'rk4' or 'exact', got {model!r}")
    max_iterations = positive_int("max_iterations", max_iterations)
    omega = np.asarray(omega_obs, float)
    single = omega.ndim == 2
    omega = omega[None] if single else omega
    B, n_t = omega.shape[:2]
    attitude = q_obs is not None
    q = np.asarray(q_obs, float).reshape(B, n_t, 4) if attitude else np.zeros((B, n_t, 4))

    guesses = [initial_guess(t, w) for w in omega]
    ratios0 = np.array([g[0] for g in guesses])
    if ratios_guess is not None:
        ratios0 = np.broadcast_to(np.asarray(ratios_guess, float), (B, 2)).copy()
        bad = ~(
            (ratios0 > 0).all(-1)
            & (ratios0[:, 0] <= 1 + ratios0[:, 1])
            & (ratios0[:, 1] <= 1 + ratios0[:, 0])
            & (1 <= ratios0[:, 0] + ratios0[:, 1])
        )
        if bad.any():
            i = first_bad(bad)
            raise ValueError(f"ratios_guess {ratios0[i].tolist()} is not a physical body{where_text(i)}")
    omega0 = np.array([g[1] for g in guesses])
    period = np.array([g[2] for g in guesses])
    noise = np.array([g[3] for g in guesses])
    if substeps is None:
        substeps = _model_substeps(
            omega, np.median(np.diff(t)), t[-1] - t[0], noise if sigma is None else np.asarray(sigma, float)
        )
    substeps = positive_int("substeps", substeps)

    data_rms = np.sqrt(np.mean(omega**2, axis=(1, 2)))  # per body: the scale of the rates
    rate_scale = np.where(data_rms > 0, data_rms, 1.0)
    q_ref = q[:, 0] if attitude else np.tile([0.0, 0.0, 0.0, 1.0], (B, 1))
    P = 8 if attitude else 5
    theta = np.concatenate(
        [np.asarray(ratios_to_u(jnp.asarray(ratios0))), omega0] + ([np.zeros((B, 3))] if attitude else []), 1
    )
    scale = np.concatenate(
        [np.ones((B, 2)), np.repeat(rate_scale[:, None], 3, 1)] + ([np.ones((B, 3))] if attitude else []), 1
    )
    windows = windows_of(n_t, (t[-1] - t[0]) / (n_t - 1), period)

    rate_model, clock = model_and_clock(t, substeps, model)
    full_model = dataclasses.replace(rate_model, attitude=attitude)
    # Rates first (any weight: one group), then with attitudes, weighted by the estimated noise.
    unit = (jnp.ones(B), jnp.ones(B))
    theta5, iterations, converged = solve(
        method,
        rate_model,
        theta[:, :5],
        scale[:, :5],
        (q_ref, omega, q, unit, clock),
        windows,
        max_iterations,
        adam_steps,
        learning_rate,
        noise,
    )
    theta[:, :5] = theta5
    sigmas, rms = _noise(rate_model, clock, theta[:, :5], q_ref, omega, q, sigma, None, P, data_rms)
    # Perhaps a local minimum: residuals significantly above the noise the data show by
    # themselves (4 standard deviations of a rms over 3 n_t residuals). Multiple shooting
    # (Levenberg-Marquardt's) tries again, and the better fit is kept.
    significant = 4 / np.sqrt(3 * n_t)
    suspect = (rms[0] > (1 + significant) * np.maximum(noise, 1e-9 * data_rms)) & (method == "lm")
    recovered, n_segments = np.zeros(B, bool), 0
    if suspect.any():
        at = np.flatnonzero(suspect)
        rate_data = (q_ref[at], omega[at], q[at], (jnp.ones(len(at)), jnp.ones(len(at))), clock)
        retry, more, retry_converged, n_segments = _recover(
            rate_model, theta[at, :5], t, rate_data, noise[at], windows[0][at].max(), max_iterations
        )
        iterations[at] += more
        _, retry_rms = _noise(
            rate_model, clock, retry, q_ref[at], omega[at], q[at], sigma, None, P, data_rms[at]
        )
        better = retry_rms[0] < rms[0][at]
        theta[at[better], :5], converged[at[better]] = retry[better], retry_converged[better]
        recovered[at] = retry_rms[0] < (1 - significant) * rms[0][at]
        sigmas, rms = _noise(rate_model, clock, theta[:, :5], q_ref, omega, q, sigma, None, P, data_rms)
    if attitude:
        sigmas, rms = _noise(full_model, clock, theta, q_ref, omega, q, sigma, sigma_attitude, P, data_rms)
        for _ in range(2):  # refit with the noise-weighted attitudes, then re-estimate the noise
            weights = (1 / jnp.asarray(sigmas[0]), 1 / jnp.asarray(sigmas[1]))
            theta, more, converged = solve(
                method,
                full_model,
                theta,
                scale,
                (q_ref, omega, q, weights, clock),
                windows[-1:],
                max_iterations,
                adam_steps,
                learning_rate,
            )
            iterations = iterations + more
            sigmas, rms = _noise(
                full_model, clock, theta, q_ref, omega, q, sigma, sigma_attitude, P, data_rms
            )
    return _result(
        full_model,
        clock,
        theta,
        q_ref,
        omega,
        q,
        sigmas,
        rms,
        data_rms,
        iterations,
        converged,
        max_relative_error,
        period,
        noise,
        t,
        single,
        recovered,
        n_segments,
    )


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
    r = residuals(model, jnp.asarray(theta), (q_ref, omega, q, unit, clock))
    rms_rates, *rms_attitude = np.sqrt(np.mean(np.asarray(r).reshape(B, -1, n_t * 3) ** 2, axis=2)).T
    m = n_t * (6 if model.attitude else 3)
    dof = max(m - P, 1) / m
    floor = 1e-9 * data_rms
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
        else np.maximum(att_rms / np.sqrt(dof), 1e-9)
    )
    return (s_rate, s_att), (rms_rates, att_rms)


@jit(static_argnames=("model",))
def _information(model, natural, q0, omega_obs, q_obs, weights, clock):
    """Fisher information ``J^T J`` of the whitened residuals in the natural parameters
    ``(Iy/Ix, Iz/Ix, p0, q0, r0[, delta])``, ``(B, P, P)``."""

    def whitened(nat):
        q_start = quaternion_multiply(small_rotation(nat[:, 5:8]), q0) if model.attitude else q0
        return _residuals(model, nat[:, :2], nat[:, 2:5], q_start, omega_obs, q_obs, weights, clock)

    _, J = jacobian(whitened, natural)
    return jnp.einsum("bmp,bmq->bpq", J, J)


def _result(
    model,
    clock,
    theta,
    q_ref,
    omega,
    q,
    sigmas,
    rms,
    data_rms,
    iterations,
    converged,
    max_relative_error,
    period,
    noise,
    t,
    single,
    recovered,
    n_segments,
):
    """The ``InertiaFit`` at the optimum ``theta``; ``rms`` are its residuals' (rates,
    attitudes), ``data_rms`` the rates' own scale, per body; ``recovered`` the bodies that
    multiple shooting over ``n_segments`` took out of a local minimum."""
    B = omega.shape[0]
    ratios, omega0, q0 = (np.asarray(x) for x in _natural(jnp.asarray(theta), jnp.asarray(q_ref)))
    weights = (1 / jnp.asarray(sigmas[0]), 1 / jnp.asarray(sigmas[1]))
    natural = np.concatenate([ratios, omega0] + ([np.zeros((B, 3))] if model.attitude else []), 1)
    F = np.asarray(
        _information(
            model, jnp.asarray(natural), jnp.asarray(q0), jnp.asarray(omega), jnp.asarray(q), weights, clock
        )
    )
    S = np.ones((B, F.shape[-1]))
    S[:, 2:5] = data_rms[:, None]
    covariance = covariance_from_information(F, S)
    errors = np.sqrt(np.diagonal(covariance, axis1=1, axis2=2))
    identifiable = np.isfinite(errors[:, :2]) & (errors[:, :2] < max_relative_error * np.abs(ratios))
    degenerate = ~identifiable.all(axis=1)

    rate_rms, attitude_rms = rms
    # The optimiser may stop in a wrong minimum: the fit must also explain the data, to
    # within twice the noise the data show by themselves (plus the model's floor).
    floor = 1e-9 * data_rms
    explains = rate_rms <= 2 * np.maximum(noise, floor)
    messages = tuple(
        explain_degeneracy(
            omega[b],
            max(noise[b], floor[b]),
            identifiable[b],
            errors[b, :2] / np.abs(ratios[b]),
            fitted_period(ratios[b], omega0[b], period[b]),
            t,
        )
        if degenerate[b]
        else ""
        if explains[b]
        else (
            f"the fit does not explain the data: residual rms {rate_rms[b]:.3g} rad/s against a noise of "
            f"{noise[b]:.3g} rad/s (a local minimum, also after multiple shooting over {n_segments} "
            "segments; try ratios_guess)"
        )
        for b in range(B)
    )
    converged = converged & (explains | degenerate)
    names = ("Iy/Ix", "Iz/Ix") + RATE_NAMES + (("delta_x", "delta_y", "delta_z") if model.attitude else ())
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


def _fit_tensor(t, omega_obs, q_obs, sigma, sigma_attitude, inputs, gyro_bias, method, model,
                substeps, ratios_guess, max_iterations, max_relative_error):  # fmt: skip
    """``fit_inertia(..., tensor=True)``: validated, fitted, wrapped as an ``InertiaFit``."""
    unsupported = {"substeps": substeps, "ratios_guess": ratios_guess}
    given = [name for name, value in unsupported.items() if value is not None]
    if method != "lm" or model != "rk4":
        given.append(f"method={method!r}" if method != "lm" else f"model={model!r}")
    if given:
        raise ValueError(f"the tensor fit does not take {', '.join(given)} yet (an RK4 model, LM)")
    t = _validate(t, omega_obs, q_obs, sigma, sigma_attitude, tensor=True)
    max_iterations = positive_int("max_iterations", max_iterations)
    rates = omega_obs is not None
    if not rates:
        asked = {"gyro_bias": gyro_bias or None, "gyro_scale_factors": inputs["scale_factors"] or None,
                 "sigma": sigma}  # fmt: skip
        for name, value in asked.items():
            if value is not None:
                raise ValueError(f"{name} needs measured rates (omega_obs); this fit has attitudes only")
    torque_model = _torque_model(inputs["torque_model"], q_obs is not None)
    omega, q = (None if x is None else np.asarray(x, float) for x in (omega_obs, q_obs))
    single = (omega if rates else q).ndim == 2
    omega, q = (x[None] if single and x is not None else x for x in (omega, q))
    n_bodies = (omega if rates else q).shape[0]
    rotor, torque = (
        None if inputs[name] is None else _input_samples(name, inputs[name], n_bodies)
        for name in ("rotor_momentum", "torque")
    )
    # the bodies padded to a bucket (each fit is its body's own), so that other counts in the
    # bucket share the compiled programs; the padding bodies are the last one again, cut below
    n_padded = bucket(n_bodies) if bucket(n_bodies) * len(t) <= MAX_PADDED_SAMPLES else n_bodies

    def padded(x, per_body_ndim):  # only what has one entry per body (sigma may be a scalar)
        return x if np.ndim(x) != per_body_ndim else padded_samples(np.asarray(x, float), n_padded, axis=0)

    omega, q, sigma, sigma_attitude = (
        padded(x, k) for x, k in ((omega, 3), (q, 3), (sigma, 1), (sigma_attitude, 1))
    )
    rotor, torque = (None if x is None else (x[0], padded(x[1], 3)) for x in (rotor, torque))
    fields = fit_tensor(
        t, omega, sigma=sigma, rotor_momentum=rotor,
        gyro_bias=rates if gyro_bias is None else bool(gyro_bias),
        max_iterations=max_iterations, max_relative_error=max_relative_error, torque=torque,
        disturbance=inputs["disturbance"], huber=inputs["huber"], scale_factors=inputs["scale_factors"],
        q_obs=q, sigma_attitude=sigma_attitude, torque_model=torque_model,
    )  # fmt: skip
    pick = (lambda x: x[0]) if single else (lambda x: x[:n_bodies])
    shared = ("parameters", "scale_observable")
    fields = {k: v if k in shared or v is None else pick(v) for k, v in fields.items()}
    return InertiaFit(**(dict(q0=None, sigma_attitude=None, attitude_rms=None) | fields))


def _torque_model(torque_model, attitude):
    """The tensor fit's ``torque_model`` as one ``TorqueSum`` (or ``None``), validated: it needs
    the attitudes, and is one model for all bodies of the call."""
    if torque_model is None:
        return None
    if not attitude:
        raise ValueError(
            "torque_model needs the attitude: give q_obs (star-tracker quaternions), whose local "
            "fits start the fit and whose first sample starts its attitude"
        )
    total = as_torque(torque_model)
    batch = total.batch_shape if total is not None else ()
    if batch != ():
        raise ValueError(
            f"torque_model must be one model for all bodies of the fit, got batch shape {batch}: "
            "fit bodies on different orbits in separate calls"
        )
    return total


_SAMPLES = {"rotor_momentum": ("t_h", "h", "momenta"), "torque": ("t_tau", "tau", "torques")}


def _input_samples(name, samples, n_bodies):
    """Validated samples of a known input ``(t_k (n_k,), y (n_k, 3) or (B, n_k, 3))``."""
    t_name, y_name, what = _SAMPLES[name]
    try:
        t_k, y = samples
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be samples ({t_name}, {y_name}): times (n,) and {what} (n, 3)"
        ) from None
    t_k, y = np.asarray(t_k, float), np.asarray(y, float)
    if t_k.ndim != 1 or len(t_k) < 2:
        raise ValueError(f"{name}'s times must be 1-D with at least 2 samples, got shape {t_k.shape}")
    check_finite(f"{name} times", t_k)
    check_increasing(f"{name}'s times", t_name, t_k)
    if y.shape not in ((len(t_k), 3), (n_bodies, len(t_k), 3)):
        shapes = f"({len(t_k)}, 3) or ({n_bodies}, {len(t_k)}, 3)"
        raise ValueError(f"{name}'s {what} must have shape {shapes}, got {y.shape}")
    check_finite(name, y)
    return t_k, y
