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
"""

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import check_finite, first_bad, where_text
from ._exact import exact
from ._inertia import Inertia
from ._integrate import positive_int, propagate
from ._pytree import unchecked
from ._quaternion import QuaternionState, check_unit_quaternions
from ._rotations import quaternion_multiply

RATIO_NAMES = ("Iy/Ix", "Iz/Ix")
MIN_SAMPLES = 3


@dataclasses.dataclass(frozen=True, eq=False)
class InertiaFit:
    """Result of ``fit_inertia``; leading axes are the batch of histories (none for one).

    ``ratios`` ``(..., 2)``: ``(Iy/Ix, Iz/Ix)``; ``omega0`` ``(..., 3)``; ``q0`` ``(..., 4)`` or
    ``None``. ``covariance`` ``(..., P, P)`` over ``parameters`` (the ratios, ``p0, q0, r0``
    and, with attitudes, the rotation ``delta`` of ``q0``), ``standard_errors`` its diagonal's
    square root; an unidentifiable parameter has infinite variance. ``sigma`` is the noise
    level that scales it (the one given, or the residuals' own). ``residual_rms`` (rates,
    rad/s) and ``attitude_rms`` (rad), ``iterations``, ``converged``, ``identifiable``
    ``(..., 2)`` per ratio, ``degenerate`` and ``message`` (why, when degenerate).
    """

    ratios: np.ndarray
    omega0: np.ndarray
    q0: np.ndarray | None
    covariance: np.ndarray
    standard_errors: np.ndarray
    parameters: tuple
    sigma: np.ndarray
    sigma_attitude: np.ndarray | None
    residual_rms: np.ndarray
    attitude_rms: np.ndarray | None
    iterations: np.ndarray
    converged: np.ndarray
    identifiable: np.ndarray
    degenerate: np.ndarray
    message: object

    @property
    def ratio_errors(self):
        """Standard errors of ``(Iy/Ix, Iz/Ix)``, ``(..., 2)``."""
        return self.standard_errors[..., :2]

    @property
    def ratio_covariance(self):
        """Covariance of ``(Iy/Ix, Iz/Ix)``, ``(..., 2, 2)``."""
        return self.covariance[..., :2, :2]

    @property
    def inertia(self):
        """The fitted body as an ``Inertia`` with ``Ix = 1``."""
        return Inertia(np.ones_like(self.ratios[..., 0]), self.ratios[..., 0], self.ratios[..., 1])


# --- parametrisation -----------------------------------------------------------------
def ratios_to_u(ratios):
    y, z = ratios[..., 0], ratios[..., 1]
    sx, sy, sz = (y + z - 1) / 2, (1 + z - y) / 2, (1 + y - z) / 2
    return jnp.stack([jnp.log(sx / sz), jnp.log(sy / sz)], -1)


def u_to_ratios(u):
    sx, sy = jnp.exp(u[..., 0]), jnp.exp(u[..., 1])
    Ix = sy + 1
    return jnp.stack([(sx + 1) / Ix, (sx + sy) / Ix], -1)


def _small_rotation(delta):
    """Unit quaternion ``(delta/2, 1) / |.|``: a rotation by about ``|delta|`` rad."""
    q = jnp.concatenate([0.5 * delta, jnp.ones_like(delta[..., :1])], -1)
    return q / jnp.linalg.norm(q, axis=-1, keepdims=True)


def attitude_error(q_model, q_obs):
    """Small-angle rotation (rad, body frame) from ``q_obs`` to ``q_model``, ``(..., 3)``."""
    conj = q_obs * jnp.array([-1.0, -1.0, -1.0, 1.0], q_obs.dtype)
    e = quaternion_multiply(q_model, conj)
    return 2 * e[..., :3] * jnp.where(e[..., 3:] < 0, -1, 1)


# --- the model -----------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Model:
    """Static description of the forward model: how many samples, the step, the method."""

    n_t: int
    dt: float
    substeps: int
    kind: str  # "rk4" or "exact"
    attitude: bool

    def states(self, ratios, omega0, q0):
        n = ratios.shape[0]
        inertia = unchecked(Inertia, Ix=jnp.ones(n, ratios.dtype), Iy=ratios[:, 0], Iz=ratios[:, 1])
        state0 = unchecked(QuaternionState, omega=omega0, q=q0)
        if self.kind == "exact":
            t = jnp.arange(self.n_t, dtype=ratios.dtype) * self.dt
            return exact(state0, inertia, t)
        h = self.dt / self.substeps
        _, traj = propagate(
            state0, inertia, dt=h, n_steps=(self.n_t - 1) * self.substeps, save_every=self.substeps
        )
        return traj


@functools.partial(jax.jit, static_argnames=("model",))
def _states(model, ratios, omega0, q0):
    """The model's trajectory, compiled (and so never re-validated: the fitted bodies are
    physical by construction, and a flat one at rounding distance must not raise)."""
    return model.states(ratios, omega0, q0)


def _natural(theta, q_ref):
    """``theta = (u1, u2, p0, q0, r0[, delta])`` -> ``(ratios, omega0, q0)``."""
    q0 = q_ref if theta.shape[-1] == 5 else quaternion_multiply(_small_rotation(theta[:, 5:8]), q_ref)
    return u_to_ratios(theta[:, :2]), theta[:, 2:5], q0


def _residuals(model, ratios, omega0, q0, omega_obs, q_obs, weights):
    """Weighted residuals ``(B, m)``: rates over ``sigma``, then attitude over its sigma."""
    traj = model.states(ratios, omega0, q0)
    w_rate, w_att = weights
    r = ((traj.omega - omega_obs) * w_rate[:, None, None]).reshape(len(ratios), -1)
    if model.attitude:
        a = attitude_error(traj.q, q_obs) * w_att[:, None, None]
        r = jnp.concatenate([r, a.reshape(len(ratios), -1)], -1)
    return r


def _jacobian(fn, theta):
    """``(r (B, m), J (B, m, P))`` of a function acting on independent bodies ``theta (B, P)``:
    one forward-mode pass per parameter, shared by all bodies (no stored trajectory)."""
    basis = jnp.eye(theta.shape[1], dtype=theta.dtype)

    def column(e):
        return jax.jvp(fn, (theta,), (jnp.broadcast_to(e, theta.shape),))

    r, J = jax.vmap(column, out_axes=(None, 2))(basis)
    return r, J


def _window_mask(model, n_window):
    """0/1 weights ``(B, m)`` keeping the first ``n_window[b]`` samples of each body."""
    keep = (jnp.arange(model.n_t)[None, :] < n_window[:, None]).astype(float)
    keep = jnp.repeat(keep, 3, axis=1)
    return jnp.concatenate([keep, keep], 1) if model.attitude else keep


@functools.partial(jax.jit, static_argnames=("model",))
def _cost(model, theta, q_ref, omega_obs, q_obs, weights, n_window):
    ratios, omega0, q0 = _natural(theta, q_ref)
    r = _residuals(model, ratios, omega0, q0, omega_obs, q_obs, weights) * _window_mask(model, n_window)
    return 0.5 * jnp.sum(r * r, axis=1)


@functools.partial(jax.jit, static_argnames=("model", "gain_tolerance"))
def _lm_step(
    model, theta, lam, cost, active, scale, q_ref, omega_obs, q_obs, weights, n_window, gain_tolerance
):
    """One Levenberg-Marquardt iteration for every active body (Marquardt's diagonal scaling)."""
    mask = _window_mask(model, n_window).astype(theta.dtype)

    def residuals(th):
        ratios, omega0, q0 = _natural(th, q_ref)
        return _residuals(model, ratios, omega0, q0, omega_obs, q_obs, weights) * mask

    r, J = _jacobian(residuals, theta)
    H = jnp.einsum("bmp,bmq->bpq", J, J)
    g = jnp.einsum("bmp,bm->bp", J, r)
    # Marquardt's scaling, floored (in units of ``scale``) at 1e-8 of the largest curvature:
    # a direction the data hardly see (a pure spin's ratios) takes no wild steps.
    d = jnp.diagonal(H, axis1=1, axis2=2) * scale**2
    d = jnp.maximum(d, 1e-8 * d.max(axis=1, keepdims=True) + jnp.finfo(theta.dtype).tiny) / scale**2
    step = -jnp.linalg.solve(H + lam[:, None, None] * jax.vmap(jnp.diag)(d), g[..., None])[..., 0]
    trial = theta + step
    ratios, omega0, q0 = _natural(trial, q_ref)
    r_new = _residuals(model, ratios, omega0, q0, omega_obs, q_obs, weights) * mask
    cost_new = 0.5 * jnp.sum(r_new * r_new, axis=1)
    accept = active & jnp.isfinite(cost_new) & (cost_new < cost)
    small_step = jnp.max(jnp.abs(step) / scale, axis=1) < 1e-3 * gain_tolerance
    tiny_gain = (cost - cost_new) <= gain_tolerance * cost
    # statistically done: the step is under 1% of the parameters' standard errors, i.e.
    # step^T H step under 1e-4 of the residual variance 2 cost / (m - P)
    m = jnp.sum(mask, axis=1)
    variance = 2 * cost / jnp.maximum(m - theta.shape[1], 1)
    insignificant = jnp.einsum("bp,bpq,bq->b", step, H, step) <= 1e-4 * variance
    done = active & ((accept & (small_step | tiny_gain | insignificant)) | (cost == 0) | (lam > 1e10))
    theta = jnp.where(accept[:, None], trial, theta)
    cost = jnp.where(accept, cost_new, cost)
    lam = jnp.where(accept, jnp.maximum(lam / 3, 1e-12), jnp.where(active, lam * 5, lam))
    return theta, lam, cost, done


def _adam_fit(model, theta, scale, q_ref, omega_obs, q_obs, weights, n_window, steps, learning_rate):
    import optax

    optimizer = optax.adam(optax.cosine_decay_schedule(learning_rate, steps))

    def loss(x):
        return jnp.sum(_cost(model, x * scale, q_ref, omega_obs, q_obs, weights, n_window))

    @jax.jit
    def update(x, opt_state):
        value, grad = jax.value_and_grad(loss)(x)
        updates, opt_state = optimizer.update(grad, opt_state, x)
        return optax.apply_updates(x, updates), opt_state, value

    x = theta / scale
    opt_state = optimizer.init(x)
    best, best_x, best_at_tenth = np.inf, x, np.inf
    for step in range(steps):
        previous = x
        x, opt_state, value = update(x, opt_state)  # value: the loss at ``previous``
        if float(value) < best:
            best, best_x = float(value), previous
        if step == steps - max(1, steps // 10):
            best_at_tenth = best
    # settled: the best loss improved by under 0.1% over the last tenth of the steps
    settled = best_at_tenth - best <= 1e-3 * best_at_tenth
    x = best_x
    return x * scale, settled


# --- the data-driven start -----------------------------------------------------------
def _savgol(window, order, offset):
    """Weights giving the value and the derivative (per sample) of the degree-``order``
    least-squares polynomial through ``window`` samples, at sample ``offset``."""
    x = np.arange(window) - offset
    V = np.vander(x, order + 1, increasing=True)
    pinv = np.linalg.pinv(V)
    return pinv[0], pinv[1]


def initial_guess(t, omega):
    """Data-driven start for one history: ``(ratios (2,), omega0 (3,), period, noise)``.

    Rates are smoothed and differentiated by a cubic Savitzky-Golay filter, and Euler's
    equations (``Ix = 1``) are solved for ``(Iy, Iz)`` by linear least squares; the result
    is moved inside the physical region. ``omega0`` is the filter's value at ``t[0]``; the
    period is twice the mean spacing of the mean-crossings of the most varying rate; the
    noise (rad/s) is the filter residual's spread, corrected for the filter's own leverage.
    """
    n, dt = len(t), t[1] - t[0]
    window = int(min(max(5, (n // 20) | 1), 31, n if n % 2 else n - 1))
    order = min(3, window - 2)  # at least one degree of freedom left for the noise estimate
    value, slope = _savgol(window, order, window // 2)
    smooth = np.stack([np.convolve(omega[:, i], value[::-1], "valid") for i in range(3)], -1)
    rate = np.stack([np.convolve(omega[:, i], slope[::-1], "valid") for i in range(3)], -1) / dt
    p, q, r = smooth.T
    dp, dq, dr = rate.T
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
    first, _ = _savgol(window, order, 0)
    omega0 = first @ omega[:window]
    varying = np.argmax(smooth.std(axis=0))
    x = smooth[:, varying] - smooth[:, varying].mean()
    crossings = np.count_nonzero(np.signbit(x[1:]) != np.signbit(x[:-1]))
    period = 2 * (t[-1] - t[0]) / crossings if crossings else np.inf
    residual = omega[window // 2 : window // 2 + len(smooth)] - smooth
    noise = np.sqrt(np.mean(residual**2) / (1 - value[window // 2]))
    return ratios, omega0, period, noise


# --- the fit -------------------------------------------------------------------------
def uniform_grid_problem(t):
    """``(problem, i, step)`` of a time grid: ``problem`` is ``None``, ``"order"`` (``t[i]``
    does not exceed ``t[i - 1]``) or ``"spacing"`` (``t[i] - t[i - 1]`` is off the mean step
    by more than 1e-6 of it); ``step`` is the mean step."""
    dt = np.diff(t)
    step = (t[-1] - t[0]) / (len(t) - 1)
    if not (dt > 0).all():
        return "order", first_bad(~(dt > 0))[0] + 1, step
    off = np.abs(dt - step) > 1e-6 * step
    if off.any():
        return "spacing", first_bad(off)[0] + 1, step
    return None, None, step


def _validate(t, omega_obs, q_obs, sigma, sigma_attitude):
    t = np.asarray(t, float)
    if t.ndim != 1:
        raise ValueError(f"t must be a 1-D time grid, got shape {t.shape}")
    if len(t) < MIN_SAMPLES:
        raise ValueError(f"t has {len(t)} samples; a fit needs at least {MIN_SAMPLES}")
    check_finite("t", t)
    problem, i, step = uniform_grid_problem(t)
    if problem == "order":
        raise ValueError(f"t must increase, but t[{i}] = {t[i]} follows t[{i - 1}] = {t[i - 1]}")
    if problem == "spacing":
        raise ValueError(f"t must be uniform (step {step:g}), but t[{i}] - t[{i - 1}] = {t[i] - t[i - 1]:g}")
    omega = np.asarray(omega_obs)
    if omega.ndim not in (2, 3) or omega.shape[-2:] != (len(t), 3):
        raise ValueError(f"omega_obs must have shape ({len(t)}, 3) or (n, {len(t)}, 3), got {omega.shape}")
    check_finite("omega_obs", omega)
    if q_obs is not None:
        q = np.asarray(q_obs)
        if q.shape != omega.shape[:-1] + (4,):
            raise ValueError(f"q_obs must have shape {omega.shape[:-1] + (4,)}, got {q.shape}")
        check_finite("q_obs", q)
        check_unit_quaternions("q_obs", q)
    for name, value in (("sigma", sigma), ("sigma_attitude", sigma_attitude)):
        if value is not None:
            value = np.asarray(value, float)
            check_finite(name, value)
            if (value <= 0).any():
                raise ValueError(f"{name} must be positive, got {value[first_bad(value <= 0)]}")
    return t, step


def fit_inertia(
    t,
    omega_obs,
    q_obs=None,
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
):
    """Fit ``(Iy/Ix, Iz/Ix)`` and ``omega0`` (and ``q0``) to measured rates (and attitudes).

    ``t``: uniform grid ``(n_t,)``, s. ``omega_obs``: body rates ``(n_t, 3)`` rad/s, or
    ``(n, n_t, 3)`` for ``n`` spacecraft fitted in one call (same grid). ``q_obs``
    (optional): scalar-last attitude quaternions of the same samples. ``sigma`` (rad/s) and
    ``sigma_attitude`` (rad) are the measurement noise; when omitted they are estimated
    from the residuals. Only the ratios are identifiable: scaling the inertia changes
    nothing observable.

    The default needs no initial guess: ``initial_guess`` (Euler's equations on filtered,
    differentiated rates) starts a Levenberg-Marquardt fit whose Jacobian is ``jax.jvp``
    through the model (``"rk4"``: ``propagate``, ``substeps`` steps per sample, by default
    enough for ``dt * |omega| <= 0.005`` rad per step; or ``"exact"``). The fitted horizon
    grows from a quarter of the rates' oscillation period, doubling, to the whole history, so that long,
    multi-modal misfits are approached from a basin that contains the answer.
    ``ratios_guess`` replaces the start's ratios; ``method="adam"`` uses optax's Adam instead.

    The covariance is the inverse Fisher information (Gauss-Newton) at the optimum, in units
    of the given or estimated noise. A ratio is ``identifiable`` when its standard error is
    finite and below ``max_relative_error`` of its value; otherwise the fit is
    ``degenerate`` and ``message`` says why (a pure spin, an axisymmetric uniform rotation,
    too short a history). The fit computes in the default float precision (float64 with
    ``jax_enable_x64``); float32 data are promoted.

    >>> import jax.numpy as jnp, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0, 0, 1]))
    >>> t = jnp.arange(1000.0)
    >>> data = aj.exact(s0, aj.Inertia(1.0, 0.95, 0.26), t)
    >>> fit = aj.fit_inertia(t, data.omega)
    >>> [round(float(x), 9) for x in fit.ratios], bool(fit.converged), bool(fit.degenerate)
    ([0.95, 0.26], True, False)
    """
    t, dt = _validate(t, omega_obs, q_obs, sigma, sigma_attitude)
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
            omega, dt, t[-1] - t[0], noise if sigma is None else np.asarray(sigma, float)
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
    windows = _windows(n_t, dt, period)

    rate_model = _Model(n_t, float(dt), substeps, model, False)
    full_model = _Model(n_t, float(dt), substeps, model, attitude)
    # Rates first (any weight: one group), then with attitudes, weighted by the estimated noise.
    unit = (jnp.ones(B), jnp.ones(B))
    theta5, iterations, converged = _solve(
        method,
        rate_model,
        theta[:, :5],
        scale[:, :5],
        q_ref,
        omega,
        q,
        unit,
        windows,
        max_iterations,
        adam_steps,
        learning_rate,
        noise,
    )
    theta[:, :5] = theta5
    sigmas, rms = _noise(rate_model, theta[:, :5], q_ref, omega, q, sigma, None, P, data_rms)
    if attitude:
        sigmas, rms = _noise(full_model, theta, q_ref, omega, q, sigma, sigma_attitude, P, data_rms)
        for _ in range(2):  # refit with the noise-weighted attitudes, then re-estimate the noise
            weights = (1 / jnp.asarray(sigmas[0]), 1 / jnp.asarray(sigmas[1]))
            theta, more, converged = _solve(
                method,
                full_model,
                theta,
                scale,
                q_ref,
                omega,
                q,
                weights,
                windows[-1:],
                max_iterations,
                adam_steps,
                learning_rate,
            )
            iterations = iterations + more
            sigmas, rms = _noise(full_model, theta, q_ref, omega, q, sigma, sigma_attitude, P, data_rms)
    return _result(
        full_model,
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
    )


RK4_ERROR_CONSTANT = 1e-3  # |omega_rk4 - omega| <= C (w h)^4 (w T) w: C = 6e-4 measured on 20 bodies


def _model_substeps(omega, dt, span, noise):
    """RK4 steps per sample so that the model's error stays below 1% of the noise, and below
    1e-11 of the rates for noise-free data."""
    w = np.sqrt((omega**2).sum(-1)).max()
    scale = np.sqrt(np.mean(omega**2))
    tolerance = max(1e-11, 0.01 * float(np.min(noise)) / scale) if scale > 0 else 1e-11
    if w == 0:
        return 1
    h = (tolerance / (RK4_ERROR_CONSTANT * w * span)) ** 0.25 / w
    return max(1, math.ceil(dt / h))


def _windows(n_t, dt, period):
    """Per-body sample counts of the growing horizon: a quarter period, doubling to all."""
    first = np.where(np.isfinite(period), np.ceil(period / 4 / dt), n_t)
    first = np.clip(first, min(n_t, 20), n_t).astype(int)
    windows = [first]
    while (windows[-1] < n_t).any():
        windows.append(np.minimum(2 * windows[-1], n_t))
    return windows


def _solve(
    method, model, theta, scale, q_ref, omega, q, weights, windows, max_iterations, adam_steps, lr, noise=None
):
    """Fit over each horizon in turn. A body whose current fit already explains the whole
    history (rms within 1.5x of ``noise``, the data's own) skips to the last horizon."""
    args = (jnp.asarray(q_ref), jnp.asarray(omega), jnp.asarray(q), weights)
    theta = jnp.asarray(theta)
    scale = jnp.asarray(scale)
    B, n_t = omega.shape[:2]
    iterations = np.zeros(B, int)
    converged = np.zeros(B, bool)
    windows = np.array(windows)
    lam = jnp.full(B, 1e-3)
    for stage in range(len(windows)):
        last = stage == len(windows) - 1
        if noise is not None and not last:
            full = np.asarray(_cost(model, theta, *args, jnp.full(B, n_t)))
            explained = np.sqrt(2 * full / (3 * n_t)) <= 1.5 * noise
            windows[stage:, explained] = n_t
        if not last and (windows[stage] == n_t).all():
            continue  # every body is on the whole history: only the last pass is needed
        n_window = jnp.asarray(windows[stage])
        # a partial horizon only has to bring the fit near the next one's basin
        gain_tolerance = 1e-13 if last else 1e-4
        if method == "adam":
            theta, settled = _adam_fit(model, theta, scale, *args, n_window, adam_steps, lr)
            iterations += adam_steps
            converged[:] = settled
            continue
        cost = _cost(model, theta, *args, n_window)
        lam = jnp.maximum(lam, 1e-6)  # the damping carries over from the previous horizon
        active = jnp.ones(B, bool)
        for _ in range(max_iterations):
            theta, lam, cost, done = _lm_step(
                model, theta, lam, cost, active, scale, *args, n_window, gain_tolerance
            )
            iterations += np.asarray(active)
            active = active & ~done
            if not active.any():
                break
        converged = ~np.asarray(active)
    return np.asarray(theta), iterations, converged


def _noise(model, theta, q_ref, omega, q, sigma, sigma_attitude, P, data_rms):
    """Per body ``((sigma_rates, sigma_attitude), (rms_rates, rms_attitude))``: the noise
    given, or from the residuals (with a floor at the model's own accuracy, 1e-9 of the
    rates' rms ``data_rms``, for noise-free data); and the residuals' plain rms."""
    B, n_t = omega.shape[:2]
    ratios, omega0, q0 = _natural(jnp.asarray(theta), jnp.asarray(q_ref))
    traj = _states(model, ratios, omega0, q0)
    m = n_t * (6 if model.attitude else 3)
    dof = max(m - P, 1) / m
    rate_rms = np.sqrt(np.mean((np.asarray(traj.omega) - omega) ** 2, axis=(1, 2)))
    floor = 1e-9 * data_rms
    s_rate = (
        np.broadcast_to(np.asarray(sigma, float), (B,))
        if sigma is not None
        else np.maximum(rate_rms / np.sqrt(dof), floor)
    )
    if not model.attitude:
        return (s_rate, np.ones(B)), (rate_rms, None)
    att_rms = np.sqrt(np.mean(np.asarray(attitude_error(traj.q, jnp.asarray(q))) ** 2, axis=(1, 2)))
    s_att = (
        np.broadcast_to(np.asarray(sigma_attitude, float), (B,))
        if sigma_attitude is not None
        else np.maximum(att_rms / np.sqrt(dof), 1e-9)
    )
    return (s_rate, s_att), (rate_rms, att_rms)


AXES = "xyz"


@functools.partial(jax.jit, static_argnames=("model",))
def _information(model, natural, q0, omega_obs, q_obs, weights):
    """Fisher information ``J^T J`` of the whitened residuals in the natural parameters
    ``(Iy/Ix, Iz/Ix, p0, q0, r0[, delta])``, ``(B, P, P)``."""

    def whitened(nat):
        q_start = quaternion_multiply(_small_rotation(nat[:, 5:8]), q0) if model.attitude else q0
        return _residuals(model, nat[:, :2], nat[:, 2:5], q_start, omega_obs, q_obs, weights)

    _, J = _jacobian(whitened, natural)
    return jnp.einsum("bmp,bmq->bpq", J, J)


def _result(
    model,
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
):
    """The ``InertiaFit`` at the optimum ``theta``; ``rms`` are its residuals' (rates,
    attitudes), ``data_rms`` the rates' own scale, per body."""
    B = omega.shape[0]
    ratios, omega0, q0 = (np.asarray(x) for x in _natural(jnp.asarray(theta), jnp.asarray(q_ref)))
    weights = (1 / jnp.asarray(sigmas[0]), 1 / jnp.asarray(sigmas[1]))
    natural = np.concatenate([ratios, omega0] + ([np.zeros((B, 3))] if model.attitude else []), 1)
    F = np.asarray(
        _information(
            model, jnp.asarray(natural), jnp.asarray(q0), jnp.asarray(omega), jnp.asarray(q), weights
        )
    )
    P = F.shape[-1]
    S = np.ones((B, P))
    S[:, 2:5] = data_rms[:, None]
    covariance = np.empty_like(F)
    for b in range(B):  # eigen-decomposition of the scaled information: rank and null space
        scaled = S[b][:, None] * F[b] * S[b][None, :]
        lam, V = np.linalg.eigh(scaled)
        null = lam <= 1e-12 * max(lam.max(), 0) if lam.max() > 0 else np.ones(P, bool)
        inverse = (V[:, ~null] / lam[~null]) @ V[:, ~null].T
        covariance[b] = S[b][:, None] * inverse * S[b][None, :]
        lost = (V[:, null] ** 2).sum(axis=1) > 1e-6
        covariance[b][lost, :] = np.nan
        covariance[b][:, lost] = np.nan
        covariance[b][lost, lost] = np.inf
    errors = np.sqrt(np.diagonal(covariance, axis1=1, axis2=2))
    identifiable = np.isfinite(errors[:, :2]) & (errors[:, :2] < max_relative_error * np.abs(ratios))
    degenerate = ~identifiable.all(axis=1)

    rate_rms, attitude_rms = rms
    # The optimiser may stop in a wrong minimum: the fit must also explain the data, to
    # within twice the noise the data show by themselves (plus the model's floor).
    floor = 1e-9 * data_rms
    explains = rate_rms <= 2 * np.maximum(noise, floor)
    messages = tuple(
        _explain(
            omega[b],
            max(noise[b], floor[b]),
            identifiable[b],
            errors[b, :2] / np.abs(ratios[b]),
            _fitted_period(ratios[b], omega0[b], period[b]),
            t,
        )
        if degenerate[b]
        else ""
        if explains[b]
        else (
            f"the fit does not explain the data: residual rms {rate_rms[b]:.3g} rad/s against a noise of "
            f"{noise[b]:.3g} rad/s (a local minimum; try ratios_guess)"
        )
        for b in range(B)
    )
    converged = converged & (explains | degenerate)
    names = ("Iy/Ix", "Iz/Ix", "p0", "q0", "r0") + (
        ("delta_x", "delta_y", "delta_z") if model.attitude else ()
    )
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
    )


def _fitted_period(ratios, omega0, fallback):
    """The exact period of the fitted body's rates (``fallback`` where it is not defined)."""
    from .paper import polhode_period

    with np.errstate(all="ignore"):
        try:
            period = polhode_period(Inertia(1.0, *ratios), omega0)
        except (ValueError, ZeroDivisionError, FloatingPointError):
            return fallback
    return period if np.isfinite(period) and period > 0 else fallback


def _explain(omega, sigma, identifiable, relative_errors, period, t):
    """Why the ratios that are not identifiable are not."""
    lost = " and ".join(n for n, ok in zip(RATIO_NAMES, identifiable, strict=True) if not ok)
    mean = omega.mean(axis=0)
    constant = np.abs(omega - mean).max() <= 5 * sigma
    still = np.abs(mean) <= 5 * sigma
    if constant and still.sum() >= 1:
        if still.sum() >= 2:
            axis = AXES[int(np.argmax(np.abs(mean)))]
            return (
                f"the rates are constant to within the noise: a pure spin about the body {axis} axis, "
                f"from which {lost} cannot be identified"
            )
        if still.sum() == 1:
            a, b = (AXES[i] for i in np.flatnonzero(~still))
            return (
                f"the rates are constant to within the noise although omega is off the principal axes: "
                f"an axisymmetric body (I{a} = I{b}) in uniform rotation, from which {lost} cannot be "
                "identified"
            )
    span = t[-1] - t[0]
    worst = np.nanmax(np.where(identifiable, 0, relative_errors))
    verb = "are" if " and " in lost else "is"
    if constant or not np.isfinite(period) or span < 2 * period:
        cover = f"{span / period:.2g} of the fitted period" if np.isfinite(period) else "no oscillation"
        cover += "; the rates do not change beyond the noise" if constant else ""
        return (
            f"too short a history: {len(t)} samples over {span:g} s ({cover}), so {lost} {verb} not "
            f"determined (relative standard error {worst:.2g})"
        )
    return f"{lost} not identifiable from these data (relative standard error {worst:.2g})"
