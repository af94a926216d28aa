"""Batched nonlinear least squares for the fits: Levenberg-Marquardt with Marquardt's scaling
(or optax's Adam) over a growing horizon, forward-mode Jacobians, and covariances from the
Fisher information.

A model is a static (hashable) object with ``n_t`` (samples per body), ``residuals(theta,
data) -> (B, m)`` (whitened, per body; ``data`` a pytree of arrays: the measurements and
whatever else varies between fits, so that fits of the same shapes share one compilation)
and ``mask(n_window) -> (B, m)`` (0/1 weights keeping each body's first ``n_window``
samples); every body is an independent problem. A model whose parameters each move only some
residuals (multiple shooting's) gives their ``sparsity``: fewer passes for its Jacobian.
"""

import jax
import jax.numpy as jnp
import numpy as np

from ..base._compile import jit
from ._models import Adam, LevenbergMarquardt


def jacobian(fn, theta, sparsity=None):
    """``(r (B, m), J (B, m, P))`` of a function acting on independent bodies ``theta (B, P)``:
    one forward-mode pass per parameter, shared by all bodies (no stored trajectory). With a
    ``sparsity`` (``_shooting.Sparsity``), one pass per colour instead, the columns of a colour
    taken apart by the residuals each can move (Curtis, Powell and Reid's compression)."""
    P = theta.shape[1]
    colors = np.arange(P) if sparsity is None else np.asarray(sparsity.colors)
    seeds = jnp.asarray(np.arange(colors.max() + 1)[:, None] == colors, theta.dtype)

    def column(e):
        return jax.jvp(fn, (theta,), (jnp.broadcast_to(e, theta.shape),))

    r, J = jax.vmap(column, out_axes=(None, 2))(seeds)
    if sparsity is None:
        return r, J
    segment, first, last = (jnp.asarray(x) for x in sparsity[1:])
    moves = (segment < 0) | ((first[:, None] <= segment) & (segment <= last[:, None]))
    return r, jnp.where(moves, J[:, :, colors], 0)


def window_mask(n_t, per_sample, n_window):
    """0/1 weights ``(B, m)`` of residuals laid out as ``per_sample // 3`` groups of ``(n_t, 3)``,
    keeping the first ``n_window[b]`` samples of each body."""
    keep = jnp.repeat((jnp.arange(n_t)[None, :] < n_window[:, None]).astype(float), 3, axis=1)
    return jnp.concatenate([keep] * (per_sample // 3), 1)


@jit(static_argnames=("model",))
def residuals(model, theta, data):
    """The model's whitened residuals ``(B, m)`` at ``theta``: the one compiled program of a
    model's evaluation, which the cost and every Levenberg-Marquardt trial run (the rest of a
    step is linear algebra that does not depend on the model, compiled once per shape)."""
    return model.residuals(theta, data)


@jit(static_argnames=("model",))
def _mask(model, n_window):
    """The model's 0/1 weights ``(B, m)`` of each body's first ``n_window`` samples."""
    return model.mask(n_window)


@jit
def _cost(r, mask):
    """Per body, half the sum of the squared residuals ``r`` that ``mask`` keeps."""
    r = r * mask.astype(r.dtype)
    return 0.5 * jnp.sum(r * r, axis=1)


def total_cost(model, theta, data, n_window):
    """Per body, half the sum of the squared residuals over its first ``n_window`` samples."""
    return _cost(residuals(model, theta, data), _mask(model, n_window))


@jit(static_argnames=("model",))
def _normal_equations(model, theta, data, n_window):
    """``(H, g)``: Gauss-Newton's ``J^T J`` ``(B, P, P)`` and ``J^T r`` ``(B, P)`` of the model's
    residuals at ``theta`` over each body's first ``n_window`` samples (the Jacobian's passes,
    the step's expensive part)."""
    mask = model.mask(n_window).astype(theta.dtype)
    r, J = jacobian(lambda th: model.residuals(th, data) * mask, theta, getattr(model, "sparsity", None))
    return jnp.einsum("bmp,bmq->bpq", J, J), jnp.einsum("bmp,bm->bp", J, r)


def _lm_step(model, theta, lam, cost, active, scale, data, mask, gain_tolerance, H, g):
    """One Levenberg-Marquardt iteration for every active body (Marquardt's diagonal scaling),
    on the normal equations ``H``, ``g`` at ``theta`` and the horizon's ``mask`` (``_mask``):
    ``(theta, lam, cost, done, accept)``. A rejected step leaves ``theta``, and so ``H`` and
    ``g``, as they were. Three programs: the trial step, the model's residuals there
    (``residuals``, as the cost) and the verdict."""
    trial, step = _lm_trial(theta, lam, scale, H, g)
    r_new = residuals(model, trial, data)
    return _lm_verdict(theta, trial, step, r_new, mask, lam, cost, active, scale, gain_tolerance, H)


@jit
def _lm_trial(theta, lam, scale, H, g):
    """``(trial, step)``: the damped Gauss-Newton step from ``theta`` and where it leads."""
    # Marquardt's scaling, floored (in units of ``scale``) at 1e-8 of the largest curvature:
    # a direction the data hardly see (a pure spin's ratios) takes no wild steps.
    d = jnp.diagonal(H, axis1=1, axis2=2) * scale**2
    d = jnp.maximum(d, 1e-8 * d.max(axis=1, keepdims=True) + jnp.finfo(theta.dtype).tiny) / scale**2
    step = -jnp.linalg.solve(H + lam[:, None, None] * jax.vmap(jnp.diag)(d), g[..., None])[..., 0]
    return theta + step, step


@jit
def _lm_verdict(theta, trial, step, r_new, mask, lam, cost, active, scale, gain_tolerance, H):
    """``_lm_step``'s result from the trial's residuals ``r_new``: accepted or not, the new
    damping, and which bodies are done."""
    mask = mask.astype(theta.dtype)
    cost_new = _cost(r_new, mask)
    small_step = jnp.max(jnp.abs(step) / scale, axis=1) < 1e-3 * gain_tolerance
    tiny_gain = (cost - cost_new) <= gain_tolerance * cost
    # statistically done: the step is under 1% of the parameters' standard errors, i.e.
    # step^T H step under 1e-4 of the residual variance 2 cost / (m - P). Such a step is taken
    # even when the cost rises: it changes the cost by about its rounding, which would otherwise
    # decide (and make the fit depend on the batch's size, through the sums' blocking)
    m = jnp.sum(mask, axis=1)
    variance = 2 * cost / jnp.maximum(m - theta.shape[1], 1)
    insignificant = jnp.einsum("bp,bpq,bq->b", step, H, step) <= 1e-4 * variance
    accept = active & jnp.isfinite(cost_new) & ((cost_new < cost) | insignificant)
    done = active & ((accept & (small_step | tiny_gain | insignificant)) | (cost == 0) | (lam > 1e10))
    theta = jnp.where(accept[:, None], trial, theta)
    cost = jnp.where(accept, cost_new, cost)
    lam = jnp.where(accept, jnp.maximum(lam / 3, 1e-12), jnp.where(active, lam * 5, lam))
    return theta, lam, cost, done, accept


def _adam_fit(model, theta, scale, data, n_window, steps, learning_rate):
    import optax

    optimizer = optax.adam(optax.cosine_decay_schedule(learning_rate, steps))

    def loss(x):
        return jnp.sum(total_cost(model, x * scale, data, n_window))

    @jit
    def update(x, opt_state):
        value, grad = jax.value_and_grad(loss)(x)
        with jax.numpy_dtype_promotion("standard"):  # optax's schedules mix int32 counts and floats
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


EXPLAINED = 1.5  # a fit explains its data when its residuals' rms is within this many noises


def explained_cost(model, n_window, noise):
    """Per body: the cost of residuals whose rms is ``EXPLAINED`` noises, over its first
    ``n_window`` samples."""
    m = np.asarray(_mask(model, n_window)).sum(axis=1)
    return 0.5 * m * (EXPLAINED * np.asarray(noise)) ** 2


def explains_history(model, theta, data, noise, n_t):
    """Per body: the residuals' rms over the whole history of ``n_t`` samples within
    ``EXPLAINED`` noises."""
    whole = np.full(theta.shape[0], n_t)
    return np.asarray(total_cost(model, theta, data, whole)) <= explained_cost(model, whole, noise)


WHOLE_FIRST_ITERATIONS = 30  # of the trial on the whole history, before the growing horizon
STALL_WINDOW = 10  # iterations over which a fit's rate of progress is measured


def stalled(costs, explained, iterations_left):
    """Per body: the cost (``costs``, the last ``STALL_WINDOW + 1`` iterations') falls too slowly
    to reach ``explained`` (``explained_cost``) in ``iterations_left``,
    were it to keep falling by as much per iteration as over the window: a fit creeping in a
    local minimum, whose cost falls by a small fraction per iteration."""
    now, before = costs[-1], costs[-1 - STALL_WINDOW]
    return now - (before - now) * iterations_left / STALL_WINDOW > explained


COMPACT_BELOW = 2  # a working batch shrinks when at most half of its bodies still iterate
MIN_COMPACT = 8  # to a power of two of at least 8 bodies: few compiled sizes, none for small fits


def compact_size(n):
    """The working batch of ``n`` iterating bodies: the power of two at or above, at least ``MIN_COMPACT``."""
    return max(MIN_COMPACT, 1 << max(n - 1, 0).bit_length())


def _lm_stage(model, theta, lam, scale, data, n_window, gain_tolerance, max_iterations, explained,
              iterations, compact):  # fmt: skip
    """Levenberg-Marquardt on one horizon, ``n_window`` samples per body, until every body is
    done, stuck (``stalled``, with ``explained``, the cost that explains the horizon) or out of
    ``max_iterations``: ``(theta, lam, finished, stuck)``, ``iterations`` counted in place.

    With ``compact``, the iterations run on a working batch (``rows`` of the whole, padded to
    ``compact_size`` with its last row, whose copies never move): when at most half of it
    still iterates (``COMPACT_BELOW``), those bodies move to a batch of their own size, with their data
    (``data.take``), and the others keep their results."""
    B = len(theta)
    theta, host_scale = theta.copy(), np.asarray(scale)
    cost = np.array(total_cost(model, jax.device_put(theta), data, n_window))
    stuck = np.zeros(B, bool)
    lam = np.maximum(lam, 1e-6)  # the damping carries over from the previous horizon
    costs = [cost.copy()]
    rows, n_real = np.arange(B), B

    def keep():
        """The working batch's parameters and damping back into the whole batch's rows."""
        real = rows[:n_real]
        theta[real], lam[real] = np.asarray(w_theta)[:n_real], np.asarray(w_lam)[:n_real]

    def working(rows):
        taken = (theta[rows], lam[rows], cost[rows], host_scale[rows], n_window[rows])
        part = data if len(rows) == B and (rows == np.arange(B)).all() else data.take(rows)
        return (*jax.device_put(taken), part)

    w_theta, w_lam, w_cost, w_scale, w_window, w_data = working(rows)
    w_active = np.ones(B, bool)
    normal, mask = _normal_equations(model, w_theta, w_data, w_window), _mask(model, w_window)
    for k in range(max_iterations):
        w_theta, w_lam, w_cost, w_done, accept = _lm_step(
            model, w_theta, w_lam, w_cost, w_active, w_scale, w_data, mask, gain_tolerance, *normal
        )
        real = rows[:n_real]
        iterations[real] += w_active[:n_real]
        w_active = w_active & ~np.asarray(w_done)
        cost[real] = np.asarray(w_cost)[:n_real]
        if explained is not None:
            costs = [*costs[-STALL_WINDOW:], cost.copy()]
            if len(costs) > STALL_WINDOW:
                active = np.zeros(B, bool)
                active[real] = w_active[:n_real]
                stop = active & stalled(costs, explained, max_iterations - 1 - k)
                stuck |= stop
                w_active[:n_real] &= ~stop[real]
        if not w_active.any():
            break
        n_left = int(w_active[:n_real].sum())
        if compact and n_left * COMPACT_BELOW <= len(rows) and compact_size(n_left) < len(rows):
            keep()
            left = real[w_active[:n_real]]
            rows = np.concatenate([left, np.full(compact_size(n_left) - n_left, left[-1])])
            n_real = n_left
            w_theta, w_lam, w_cost, w_scale, w_window, w_data = working(rows)
            w_active = np.arange(len(rows)) < n_real
            normal, mask = _normal_equations(model, w_theta, w_data, w_window), _mask(model, w_window)
        elif np.asarray(accept).any():  # after steps all rejected, the Jacobian is the same
            normal = _normal_equations(model, w_theta, w_data, w_window)
    keep()
    active = np.zeros(B, bool)
    active[rows[:n_real]] = w_active[:n_real]
    return theta, lam, ~active, stuck


def solve(solver, model, theta, scale, data, windows, noise=None, *, whole_first=False, compact=False,
          damping=1e-3):  # fmt: skip
    """Fit ``theta`` ``(B, P)`` over each horizon of ``windows`` in turn, by ``solver``: a
    ``LevenbergMarquardt`` (its ``max_iterations`` per horizon) or an ``Adam`` (its ``steps``
    and ``learning_rate``). A body whose current fit already explains the whole history (the residuals' rms
    within ``EXPLAINED`` times ``noise``, the data's own in the residuals' units) skips to the
    last horizon.

    With ``noise``, a body whose cost falls too slowly to explain its horizon within the
    iterations left (``stalled``) stops there, not converged: a fit in a local minimum would
    creep through all ``max_iterations``, and multiple shooting is the way out of it.

    With ``whole_first`` (and ``noise``) a good start is first fitted to the whole history, in
    at most ``WHOLE_FIRST_ITERATIONS``: the bodies that converge there and explain it are done,
    the others alone take the growing horizon from their start (``data.take(rows)`` gives
    their data).

    ``damping`` is Levenberg-Marquardt's first, relative to Marquardt's scaling. With
    ``compact`` (a ``data`` with ``take(rows)``), the bodies still iterating leave the
    finished ones behind (``_lm_stage``), so that a batch does not pay for its slowest body's
    iterations at its full size.

    The last horizon is the whole history: ``windows[-1]`` its count of samples, which the
    model's ``n_t`` may exceed (samples padded to a bucket, with zero weights)."""
    # on the device once (device_put compiles nothing, where jnp.asarray compiles a program per
    # shape); the bookkeeping between the programs' calls is numpy's
    data, theta, scale = jax.device_put((data, theta, scale))
    windows = np.array(windows)
    B, n_t = theta.shape[0], int(windows[-1].max())
    iterations = np.zeros(B, int)
    converged = np.zeros(B, bool)
    adam = isinstance(solver, Adam)
    if whole_first and noise is not None and not adam and len(windows) > 1:
        trial_solver = LevenbergMarquardt(min(solver.max_iterations, WHOLE_FIRST_ITERATIONS))
        trial, iterations, converged = solve(
            trial_solver, model, theta, scale, data, windows[-1:], compact=compact, damping=damping
        )
        trial, noise = np.array(trial), np.asarray(noise)
        done = converged & explains_history(model, trial, data, noise, n_t)
        if not done.all():
            rows = np.flatnonzero(~done)
            trial[rows], more, converged[rows] = solve(
                solver, model, theta[rows], scale[rows], data.take(rows), windows[:, rows], noise[rows],
                compact=compact,
            )  # fmt: skip
            iterations[rows] += more
        return trial, iterations, converged
    lam = np.full(B, damping, theta.dtype)  # strongly typed, as the other calls of the step
    for stage in range(len(windows)):
        last = stage == len(windows) - 1
        if noise is not None and not last:
            windows[stage:, explains_history(model, theta, data, noise, n_t)] = n_t
        if not last and (windows[stage] == n_t).all():
            continue  # every body is on the whole history: only the last pass is needed
        n_window = windows[stage]
        # a partial horizon only has to bring the fit near the next one's basin
        gain_tolerance = 1e-13 if last else 1e-4
        if adam:
            theta, settled = _adam_fit(
                model, theta, scale, data, n_window, solver.steps, solver.learning_rate
            )
            iterations += solver.steps
            converged[:] = settled
            continue
        theta, lam, done_here, stuck = _lm_stage(
            model, np.asarray(theta), np.asarray(lam), scale, data, n_window, gain_tolerance,
            solver.max_iterations, None if noise is None else explained_cost(model, n_window, noise),
            iterations, compact,
        )  # fmt: skip
        converged = done_here & ~stuck
        theta = jax.device_put(theta)  # as the steps' own results: one compiled program per shape
    return np.asarray(theta), iterations, converged


def gauss_newton_information(model, theta, data):
    """``J^T J`` ``(B, P, P)`` of the model's residuals at ``theta`` over the whole history: the
    Fisher information in units of the residuals' weights (the compiled normal equations)."""
    H, _ = _normal_equations(model, theta, data, np.full(theta.shape[0], model.n_t))
    return np.asarray(H)


NULL_EIGENVALUE = 1e-12  # of the equilibrated information, whose largest is at most P
UNSEEN = 1e-8  # a parameter's root information, scaled, below this of the largest: rounding, none


def covariance_from_information(F, S):
    """The covariances ``(B, P, P)`` of Fisher informations ``F`` in parameters of scales ``S``
    ``(B, P)``: the inverse on the information's range, with infinite variance (and NaN
    covariances) for parameters in its null space.

    The information is equilibrated by its diagonal first, so that the null space is what the
    data cannot tell apart, not a parameter's far larger sensitivity than the others': near a
    separatrix the rates' period is so sensitive to the inertia that the scaled information
    spans 1e13 and its equilibrated form only 1e11 (measured), every parameter finitely known.
    A parameter whose scaled root information is below ``UNSEEN`` of the largest is not seen
    at all (its derivative is rounding)."""
    covariance = np.empty_like(F)
    for b in range(len(F)):
        scaled = S[b][:, None] * F[b] * S[b][None, :]
        d = np.sqrt(np.maximum(np.diagonal(scaled), 0))
        seen = d > UNSEEN * d.max()
        d = np.where(seen, d, 1.0)
        equilibrated = np.where(seen[:, None] & seen[None, :], scaled / d[:, None] / d[None, :], 0.0)
        lam, V = np.linalg.eigh(equilibrated)
        null = lam <= NULL_EIGENVALUE * lam.max() if lam.max() > 0 else np.ones(len(lam), bool)
        inverse = (V[:, ~null] / lam[~null]) @ V[:, ~null].T
        unit = S[b] / d
        covariance[b] = unit[:, None] * inverse * unit[None, :]
        lost = (V[:, null] ** 2).sum(axis=1) > 1e-6
        covariance[b][lost, :] = np.nan
        covariance[b][:, lost] = np.nan
        covariance[b][lost, lost] = np.inf
    return covariance


# --- shared by the fits: the model's step, the data's period, the growing horizon ---
RK4_ERROR_CONSTANT = 1e-3  # |omega_rk4 - omega| <= C (w h)^4 (w T) w: C = 6e-4 measured on 20 bodies


def default_window(n):
    """Samples per local fit of the data-driven starts: a twentieth of the ``n``, odd, from 5
    to 31 (and at most ``n``)."""
    return int(min(max(5, (n // 20) | 1), 31, n if n % 2 else n - 1))


def model_step(omega, span, noise):
    """The longest RK4 step (s) that keeps the model's error below 1% of the noise, and below
    1e-11 of the rates for noise-free data, over ``span`` s (``inf`` for rates that are zero)."""
    w = np.sqrt((omega**2).sum(-1)).max()
    scale = np.sqrt(np.mean(omega**2))
    tolerance = max(1e-11, 0.01 * float(np.min(noise)) / scale) if scale > 0 else 1e-11
    if w == 0:
        return np.inf
    return (tolerance / (RK4_ERROR_CONSTANT * w * span)) ** 0.25 / w


def windows_of(n_t, dt, period):
    """Per-body sample counts of the growing horizon: a quarter period, doubling to all."""
    first = np.where(np.isfinite(period), np.ceil(period / 4 / dt), n_t)
    first = np.clip(first, min(n_t, 20), n_t).astype(int)
    windows = [first]
    while (windows[-1] < n_t).any():
        windows.append(np.minimum(2 * windows[-1], n_t))
    return windows


def oscillation_period(t, smooth):
    """Twice the mean spacing of the mean-crossings of the most varying of the smoothed rates
    ``(n, 3)`` over ``t``'s span (``inf`` when it never crosses)."""
    varying = np.argmax(smooth.std(axis=0))
    x = smooth[:, varying] - smooth[:, varying].mean()
    crossings = np.count_nonzero(np.signbit(x[1:]) != np.signbit(x[:-1]))
    return 2 * (t[-1] - t[0]) / crossings if crossings else np.inf
