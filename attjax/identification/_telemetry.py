"""Inertia identification from telemetry: the whole inertia tensor in the gyro (body) frame,
from rates and/or attitudes sampled at any increasing times, with a gyro bias, known wheel
momentum and torque histories, and torque models of the attitude (gravity gradient).

Parametrisation. A body is physical exactly when its mass second-moment matrix ``S`` is
positive semi-definite, with ``J = tr(S) I - S`` (this is the triangle inequality of the
principal moments, and ``J``'s positive definiteness). The solver works on a Cholesky factor
``S = L L^T``, lower triangular with a log diagonal and ``L00 = 1``, so every iterate is a
physical body: the shape ``(log L11, log L22, L10, L20, L21)``, at unit trace. Torque-free and
rotor-free only the shape is observable (scaling ``J`` leaves ``omega(t)`` unchanged); a wheel
or a known torque makes the scale observable, and its log ``log tr(J)`` comes first, a
coordinate of its own (in Cholesky factors with a free ``L00``, a weakly seen scale mixes
with the shape, and Levenberg-Marquardt crawled along that valley without converging).

The start needs no guess: Euler's equations ``J omega' + omega x (J omega + h) + h' = 0`` are
linear in ``J``'s six components, with ``omega`` and ``omega'`` from a local cubic fit to the
rates (any spacing: ``local_polynomial``); so is gravity gradient's torque ``3 n^2 c x J c``,
evaluated on the attitudes' local fits (``torque_model_terms``). Levenberg-Marquardt then fits the RK4 model
(``propagate`` at the sample times) with the rates' initial value and the gyro bias: over
the whole history first, and for the bodies whose fit does not converge there and explain
the data, again from their start over a growing horizon (``solve``'s ``whole_first``). A fit
whose residuals stay significantly above the noise is refitted by multiple shooting
(``Segments``, ``recover``), then once more in one shot.

Uncertainty. The covariance is taken in the tensor's own components (``components_to_tensor``:
the log trace, then the unit-trace shape's), which stay regular on a flat body, the edge of the
physical region where the Cholesky factor's log diagonal runs off to infinity.
"""

import dataclasses
import functools
import itertools
import typing

import jax
import jax.numpy as jnp
import numpy as np

from ..analytic._exact import exact
from ..base._compile import bucket, jit
from ..base._pytree import unchecked
from ..base._spline import CubicSpline, spline_second_derivatives
from ..dynamics._inertia import Inertia
from ..dynamics._magnetic import MagneticDipole
from ..dynamics._quaternion import QuaternionState
from ..dynamics._rotations import attitude_error, quaternion_multiply, small_rotation
from ..dynamics._state import from_rows
from ..dynamics._tensor import InertiaTensor, principal_axes
from ..dynamics._torques import ConstantTorque, TorqueHistory, sum_of
from ..dynamics._vector_field import unchecked_dynamics
from ..solvers._integrate import on_grid, time_blocks
from ._fit_result import RATE_NAMES, RATIO_NAMES, explain_degeneracy
from ._least_squares import (
    covariance_from_information,
    default_window,
    gauss_newton_information,
    model_step,
    residuals,
    solve,
    window_mask,
    windows_of,
)
from ._models import HUBER, LevenbergMarquardt
from ._parameters import Layout, principal_layout, u_to_ratios
from ._shooting import CONTINUITY_WEIGHTS, segment_blocks, segment_length, segmented, shoot, shooting_sparsity
from ._verdicts import MODEL_FLOOR, explains, local_minimum_margin, rate_floor, unexplained_message

TENSOR_NAMES = ("xx", "yy", "zz", "xy", "xz", "yz")
_TRIANGLE = ((0, 0), (1, 1), (2, 2), (1, 0), (2, 0), (2, 1))  # L's entries, in theta's order
_SPLINE = ("t", "values", "second_derivatives")


# --- derivatives of unevenly sampled rates ----------------------------------------
def local_polynomial(t, y, window, order=3):
    """``(value, slope, leverage)`` of the degree-``order`` least-squares polynomial through
    the ``window`` samples nearest each ``t[k]`` (in index; clipped at the ends), at ``t[k]``.

    ``t`` ``(n,)`` increasing at any spacing, ``y`` ``(n, m)``. ``leverage`` ``(n,)`` is the
    fit's weight on the sample itself (the hat matrix's diagonal), for the noise estimate. On
    a uniform grid the fits centred on their sample share one set of weights, a Savitzky-Golay
    filter, applied as one (several times faster).

    >>> t = np.array([0.0, 1.0, 3.0, 4.5, 7.0, 8.0, 11.0])
    >>> value, slope, _ = local_polynomial(t, (t**3 - t)[:, None], 5)
    >>> bool(np.allclose(slope[:, 0], 3 * t**2 - 1))
    True
    """
    n = len(t)
    first = np.clip(np.arange(n) - window // 2, 0, n - window)
    centred = np.arange(n) - first == window // 2
    gaps = np.diff(t)
    if np.ptp(gaps) > 1e-9 * gaps.mean() or centred.sum() < 2:  # one set of weights per sample
        near, w_value, w_slope, leverage = _local_weights(t.tobytes(), window, order)
        return np.einsum("rw,rwm->rm", w_value, y[near]), np.einsum("rw,rwm->rm", w_slope, y[near]), leverage
    value, slope = np.empty((n, y.shape[1])), np.empty((n, y.shape[1]))
    leverage = np.empty(n)
    ends = np.flatnonzero(~centred)
    value[ends], slope[ends], leverage[ends] = _local_fits(t, y, first, ends, window, order)
    # the weights of the first centred fit: its fits to the window's unit vectors
    unit = np.eye(n, window)
    w_value, w_slope, leverage[centred] = _local_fits(t, unit, first, [window // 2], window, order)
    windows = np.lib.stride_tricks.sliding_window_view(y, window, axis=0)  # (n - window + 1, m, window)
    value[centred], slope[centred] = windows @ w_value[0], windows @ w_slope[0]
    return value, slope, leverage


def _local_design(t, first, rows, window, order):
    """``(near, V, normal, width)`` of the local fits at the samples ``rows``, each through the
    ``window`` samples ``near`` it from ``first[row]``: the powers ``V`` ``(rows, order + 1,
    window)`` of the offsets scaled to [-1, 1] by ``width`` (well conditioned), and ``V V^T``."""
    near = first[rows, None] + np.arange(window)
    offset = t[near] - t[rows, None]
    width = np.abs(offset).max(axis=1)
    powers = [np.ones_like(offset)]
    for _ in range(2 * order):
        powers.append(powers[-1] * offset / width[:, None])
    k = np.arange(order + 1)
    normal = np.stack([x.sum(axis=1) for x in powers], -1)[:, k[:, None] + k]  # V^T V
    return near, np.stack(powers[: order + 1], 1), normal, width


def _solve_local(normal, rhs, width):
    """``(value, slope, leverage)`` from the normal equations of the local fits and their
    right-hand sides ``rhs`` ``(rows, order + 1, m)``. The sample itself sits at offset 0, where
    V's row is (1, 0, ...): its leverage is the first entry of (V^T V)^-1."""
    first_unit = np.broadcast_to(np.eye(normal.shape[-1])[:, :1], (*normal.shape[:2], 1))
    c = np.linalg.solve(normal, np.concatenate([rhs, first_unit], -1))
    return c[:, 0, :-1], c[:, 1, :-1] / width[:, None], c[:, 0, -1]


def _local_fits(t, y, first, rows, window, order):
    """``local_polynomial``'s fits at the samples ``rows``, each through the ``window`` samples
    from ``first[row]``, by their normal equations."""
    near, V, normal, width = _local_design(t, first, np.asarray(rows), window, order)
    return _solve_local(normal, V @ y[near], width)


@functools.lru_cache(maxsize=16)
def _local_weights(t_bytes, window, order):
    """``(near, w_value, w_slope, leverage)`` of ``local_polynomial`` at every sample of the
    times ``t`` (given as their bytes, the cache's key): the ``window`` samples ``near`` each
    fit ``(n, window)``, and the fit's weights on them for its value and its slope. The
    weights depend on the times alone, so every history sampled at them (every body of a
    batch) shares them."""
    t = np.frombuffer(t_bytes)
    n = len(t)
    first = np.clip(np.arange(n) - window // 2, 0, n - window)
    near, V, normal, width = _local_design(t, first, np.arange(n), window, order)
    return near, *_solve_local(normal, V, width)


def fastest_period(t, omega):
    """Twice the mean spacing of the mean-crossings of the fastest-crossing rate, after a first
    pass of 7-sample local fits (``inf`` when none crosses)."""
    x = local_polynomial(t, omega, min(7, len(t)))[0]
    x = x - x.mean(axis=0)
    crossings = np.count_nonzero(np.signbit(x[1:]) != np.signbit(x[:-1]), axis=0).max()
    return 2 * (t[-1] - t[0]) / crossings if crossings else np.inf


def smoothing_window(t, period):
    """Samples per local fit: ``default_window``, and no wider than a sixth of the
    ``period``, so that a cubic follows the rates where samples are sparse."""
    n = len(t)
    window = default_window(n)
    if np.isfinite(period):
        per_sixth = int(period / 6 / ((t[-1] - t[0]) / (n - 1)))
        window = max(min(5, window), min(window, per_sixth - 1 + per_sixth % 2))
    return window


# --- the linear start -------------------------------------------------------------
def _times_components(v):
    """``M(v)`` ``(..., 3, 6)`` with ``J v = M(v) j`` for ``j = (xx, yy, zz, xy, xz, yz)``."""
    x, y, z = (v[..., i] for i in range(3))
    zero = np.zeros_like(x)
    rows = ((x, zero, zero, y, z, zero), (zero, y, zero, x, zero, z), (zero, zero, z, zero, x, y))
    return np.stack([np.stack(r, -1) for r in rows], -2)


def _cross_matrix(v):
    x, y, z = (v[..., i] for i in range(3))
    zero = np.zeros_like(x)
    return np.stack([np.stack(r, -1) for r in ((zero, -z, y), (z, zero, -x), (-y, x, zero))], -2)


def linear_tensor_estimate(omega, omega_dot, h=None, h_dot=None, tau=None, disturbance=False,
                           tau_matrix=None, field=None):  # fmt: skip
    """``(j, d, m)``: Euler's equations ``J w' + w x (J w + h) + h' = tau + T j + d + m x B``
    solved by least squares for ``j = (xx, yy, zz, xy, xz, yz)`` (with ``disturbance``, a
    constant torque ``d``, else ``None``; with the body field ``B`` ``field`` ``(n, 3)``, a
    residual dipole ``m``, else ``None``) from samples ``(n, 3)`` of the rates and their
    derivative, the rotor momentum and its derivative and the known torque, and
    ``tau_matrix`` ``T`` ``(n, 3, 6)``, a torque model's part that is linear in the tensor
    (gravity gradient's). With neither rotor nor torque the equations are homogeneous:
    ``(j, d, m)`` is their least singular vector, at unit trace."""
    omega, omega_dot = np.asarray(omega), np.asarray(omega_dot)
    A = _times_components(omega_dot) + _cross_matrix(omega) @ _times_components(omega)
    if tau_matrix is not None:
        A = A - tau_matrix
    if disturbance:
        A = np.concatenate([A, np.broadcast_to(-np.eye(3), (len(A), 3, 3))], -1)
    if field is not None:  # - m x B = B x m
        A = np.concatenate([A, _cross_matrix(np.asarray(field))], -1)
    A = A.reshape(-1, A.shape[-1])
    if h is None and tau is None:
        x = np.linalg.svd(A, full_matrices=False)[2][-1]
        x = x / x[:3].sum()
    else:
        b = np.zeros(omega.shape) if tau is None else np.array(tau, float)
        if h is not None:
            b -= np.cross(omega, h) + (0 if h_dot is None else h_dot)
        x = np.linalg.lstsq(A, b.reshape(-1), rcond=None)[0]
    d = x[6:9] if disturbance else None
    return x[:6], d, x[-3:] if field is not None else None


def nearest_physical(j, floor=0.02):
    """``j`` moved inside the physical region: ``S = tr(J)/2 I - J`` with its eigenvalues raised
    to at least ``floor`` of the largest (and the trace's sign made positive)."""
    J = _matrix(j * np.sign(j[:3].sum() or 1.0))
    trace = np.trace(J)
    w, V = np.linalg.eigh(trace / 2 * np.eye(3) - J)
    w = np.maximum(w, floor * max(w.max(), trace / 2 * 1e-3, 1e-300))
    S = (V * w) @ V.T
    return np.trace(S) * np.eye(3) - S


def _matrix(j, xp=np):
    """The symmetric ``J`` ``(3, 3)`` of ``j = (xx, yy, zz, xy, xz, yz)`` (``xp``: numpy, or
    jax.numpy under a trace)."""
    xx, yy, zz, xy, xz, yz = (j[k] for k in range(6))
    return xp.stack([xp.stack([xx, xy, xz]), xp.stack([xy, yy, yz]), xp.stack([xz, yz, zz])])


# --- parametrisation --------------------------------------------------------------
def tensor_to_theta(J, scale_observable):
    """The parameters of a physical ``J`` ``(3, 3)``: the shape's five Cholesky parameters (``L``
    with ``L00 = 1``), after the log of the trace when the scale is observable."""
    S = np.trace(J) / 2 * np.eye(3) - J
    L = np.linalg.cholesky(S)
    L = L / L[0, 0]
    shape = np.array([np.log(L[1, 1]), np.log(L[2, 2]), L[1, 0], L[2, 0], L[2, 1]])
    return np.concatenate([[np.log(np.trace(J))], shape]) if scale_observable else shape


LOG_TRACE_BOUND = 40.0


@jit
def theta_to_tensor(theta):
    """``J (..., 3, 3)`` of the shape's five Cholesky parameters ``(..., 5)``, at unit trace, or
    of ``(..., 6)``: the log of the trace, then the shape's. The scale is a coordinate of its
    own: when the data hardly see it (a weak wheel), it is the one direction they do not fix."""
    shape = theta[..., -5:]
    theta6 = jnp.concatenate([jnp.zeros_like(shape[..., :1]), shape], -1)
    L = jnp.zeros((*theta.shape[:-1], 3, 3), theta.dtype)
    for k, (a, b) in enumerate(_TRIANGLE):
        L = L.at[..., a, b].set(jnp.exp(theta6[..., k]) if a == b else theta6[..., k])
    S = L @ jnp.swapaxes(L, -1, -2)
    trace = jnp.trace(S, axis1=-2, axis2=-1)[..., None, None]
    J = (trace * jnp.eye(3, dtype=theta.dtype) - S) / (2 * trace)
    if theta.shape[-1] == 5:
        return J
    # a scale the data do not see drifts: held within e^+-40 (no physical body lies beyond)
    return jnp.exp(jnp.clip(theta[..., :1, None], -LOG_TRACE_BOUND, LOG_TRACE_BOUND)) * J


def components_to_tensor(phi):
    """``J (..., 3, 3)`` of the uncertainty's coordinates ``(..., 5)``: the unit-trace shape's
    components ``(xx, yy, xy, xz, yz)`` (``zz = 1 - xx - yy``), or ``(..., 6)``: the log of the
    trace first, as in ``theta_to_tensor``. Linear in the shape, they stay regular on the edge
    of the physical region (a flat body), where the Cholesky factor's log diagonal does not."""
    xx, yy, xy, xz, yz = (phi[..., k] for k in range(-5, 0))
    rows = [[xx, xy, xz], [xy, yy, yz], [xz, yz, 1 - xx - yy]]
    J = jnp.stack([jnp.stack(row, -1) for row in rows], -2)
    if phi.shape[-1] == 5:
        return J
    x = phi[..., :1, None]  # the log trace, held within the bound as the fit's, its derivative kept:
    held = x + jax.lax.stop_gradient(jnp.clip(x, -LOG_TRACE_BOUND, LOG_TRACE_BOUND) - x)
    return jnp.exp(held) * J  # a trace at the bound is then unknown, not exactly known


def theta_to_components(theta):
    """``theta``'s tensor parameters ``(B, 5 or 6)`` in ``components_to_tensor``'s coordinates."""
    J = np.asarray(theta_to_tensor(theta))
    unit = J / np.trace(J, axis1=1, axis2=2)[:, None, None]
    shape = unit[:, [0, 1, 0, 0, 1], [0, 1, 1, 2, 2]]
    return np.concatenate([theta[:, :1], shape], 1) if theta.shape[1] == 6 else shape


def tensor_components(J):
    """``(..., 6)``: ``(xx, yy, zz, xy, xz, yz)`` of ``J (..., 3, 3)``."""
    return jnp.stack([J[..., a, b] for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))], -1)


# --- the model --------------------------------------------------------------------
# Fits of up to this many body-samples are padded to buckets (``padded_layout``, and the bodies
# in ``fit``): a single satellite's history, where a new count would cost a compile of
# seconds and padding adds under 25% to a run of under a second. Larger fits are batches, run
# as they are: padded, 100 bodies x 2,000 samples ran at 0.70-0.84x, and 100 x 285 in 0.7-0.8 s
# against 0.4-0.6 s.
MAX_PADDED_SAMPLES = 2**13


def padded_layout(t, step, pad=True):
    """``(every, grid, index)``: ``time_blocks(t, step)`` with (if ``pad``) the blocks padded
    to ``bucket(n_blocks)`` by empty ones at the last time and the sample positions ``index``
    to ``bucket(n_t)`` by the last block's (see ``TensorData``).

    >>> every, (starts, ends), index = padded_layout(np.linspace(0.0, 9.0, 10), 1.0)
    >>> every, len(ends), ends[-3:].tolist(), index.tolist()
    (1, 10, [8.0, 9.0, 9.0], [0, 1, 2, 3, 4, 5, 6, 7, 8, 9])
    """
    every, starts, ends, index = time_blocks(t, step)
    if not pad:
        return every, (starts, ends), index
    pad_blocks = bucket(len(starts)) - len(starts)
    starts, ends = (np.append(x, np.full(pad_blocks, t[-1])) for x in (starts, ends))
    return every, (starts, ends), padded_samples(index[None], bucket(len(t)))[0]


def padded_samples(x, n, fill=None, axis=1):
    """Per-sample data ``x`` ``(B, n_t, ...)`` padded to ``n`` samples (along ``axis``; 0 pads
    the bodies): with ``fill`` (the weights' zero), or by repeating the last one (data whose
    misfits stay finite)."""
    if x is None or x.shape[axis] == n:
        return x
    last = np.take(x, [-1], axis=axis)
    pad = last if fill is None else np.full_like(last, fill)
    return np.concatenate([x, np.repeat(pad, n - x.shape[axis], axis=axis)], axis)


class TensorData(typing.NamedTuple):
    """What a tensor fit's residuals take besides the parameters (a pytree: what varies between
    fits of one layout). ``omega`` the measured rates ``(B, n_t, 3)`` and ``weights`` theirs
    (Huber's over the noise), or ``None`` for attitudes only; ``grid`` the model's blocks
    ``(starts, ends)``; ``rotor`` and ``torque`` the splines ``(t_k, values, M)`` of the rotor
    momentum and the known torque, or ``None``; with attitudes, ``q_ref`` ``(B, 4)`` (the first
    measured one, which ``delta`` turns into ``q0``), ``q_obs`` ``(B, n_t, 4)`` and
    ``q_weights`` ``(B, n_t, 3)``; ``torque_model`` a ``TorqueSum`` shared by all bodies (gravity
    gradient on its orbit), or ``None``; ``dipole`` the fitted residual dipole's ``MagneticDipole``
    (its field and orbit, shared), or ``None``; ``components`` a boolean array ``()``: the parameters'
    tensor is in ``components_to_tensor``'s coordinates (the uncertainty's), not the fit's: as
    data, not a static flag, so that the uncertainty's information runs the fit's compiled
    programs; ``index`` ``(n_t,)`` the block after which each sample falls (``time_blocks``).

    With ``padded_layout``, the samples and the blocks are padded to buckets: the padding
    samples repeat the last one, with zero weights, and fall after the padding blocks, which
    are empty (zero-length steps at the last time). So histories whose counts share a bucket
    share the fit's compiled programs, and the padding adds nothing to any residual."""

    omega: object
    weights: object
    grid: tuple
    rotor: object = None
    torque: object = None
    q_ref: object = None
    q_obs: object = None
    q_weights: object = None
    torque_model: object = None
    components: object = np.array(False)
    index: object = None
    times: object = None
    dipole: object = None

    def take(self, rows):
        """The data of the bodies ``rows`` (an index array): the fields per body sliced, the
        blocks and the splines shared by all bodies kept."""

        def spline(s):  # (t_k, values, M): values (n_k, 3) shared, or (B, n_k, 3) per body
            return None if s is None or s[1].ndim == 2 else (s[0], s[1][rows], s[2][rows])

        per_body = ("omega", "weights", "q_ref", "q_obs", "q_weights")
        taken = {
            name: None if getattr(self, name) is None else getattr(self, name)[rows] for name in per_body
        }
        return self._replace(
            **taken, rotor=spline(self.rotor) or self.rotor, torque=spline(self.torque) or self.torque
        )


# Levenberg-Marquardt's first damping for the tensor: its parameters are strongly correlated, and
# Marquardt-scaled damping of 1e-3 (the default) holds their weak directions back for several
# iterations (6.3 instead of 9.9 per body, measured on 100 tumbling bodies)
TENSOR_DAMPING = 1e-6
VECTORS = ("delta", "bias", "scale", "torque", "dipole")  # the tensor fit's optional 3-vectors


@dataclasses.dataclass(frozen=True)
class TensorProblem:
    """The forward model of a tensor fit: its static layout (``n_t`` samples, padded to a
    bucket, on blocks of ``every`` steps: ``TensorData.grid`` and ``index``, see
    ``padded_layout``), and what is measured (``rates``, ``attitude``) and fitted.

    ``theta`` ``(B, P)``: the tensor's ``n_tensor`` parameters, ``omega0``, then the 3-vectors
    of ``extras``: with attitudes ``delta`` (``q0 = small_rotation(delta) * q_ref``), with
    ``bias`` the gyro bias, with ``scale_factors`` the gyro's (the measured rates are ``(1 +
    scale) omega(t) + bias``), with ``disturbance`` a constant body torque and with ``dipole`` a
    residual magnetic dipole in ``data.dipole``'s field; ``data`` a ``TensorData``.

    With ``principal``, the same forward model is the principal fit's, constrained to a body
    whose gyro frame is principal: ``theta`` is ``principal_layout``'s (``u``, ``omega0``, with
    attitudes ``delta``), the body's moments ``(1, Iy/Ix, Iz/Ix)`` with no inputs, propagated by
    RK4 or (``propagator="exact"``) the exact solution at ``data.times``."""

    n_t: int
    n_tensor: int
    bias: bool
    every: int
    disturbance: bool = False
    scale_factors: bool = False
    rates: bool = True
    attitude: bool = False
    principal: bool = False
    propagator: str = "rk4"
    sample_blocks: tuple | None = None  # a principal model's data.index, static: gathers compile to slices
    dipole: bool = False

    @property
    def extras(self):
        """The fitted 3-vectors after ``omega0``, in ``theta``'s order."""
        fitted = (("delta", self.attitude), ("bias", self.bias), ("scale", self.scale_factors),
                  ("torque", self.disturbance), ("dipole", self.dipole))  # fmt: skip
        return tuple(name for name, on in fitted if on)

    @property
    def layout(self):
        """``theta``'s blocks: the tensor's (``TENSOR_BLOCKS``), ``omega0``, then ``extras``; for a
        principal model ``principal_layout``'s."""
        if self.principal:
            return principal_layout(self.attitude)
        return tensor_layout(self.n_tensor, omega0=3, **{name: 3 for name in self.extras})

    def body(self, theta, layout, data):
        """``(dynamics, vectors)`` of the shared parameters of ``theta`` in ``layout`` (the
        model's, or its segments'): the bodies' ``Dynamics`` (a principal model's moments ``(1,
        Iy/Ix, Iz/Ix)`` with no inputs, else the tensor of ``theta_to_tensor`` with ``data``'s
        inputs) and ``fitted_vectors``' of the blocks ``bias``, ``scale``, ``torque`` and
        ``dipole``."""
        parts = layout.split(theta)
        vectors = fitted_vectors({name: parts[name] for name in VECTORS[1:] if name in parts}, theta)
        if self.principal:
            return principal_dynamics(u_to_ratios(parts["u"])), vectors
        return self.dynamics(theta_to_tensor(theta[:, tensor_columns(layout)]), vectors, data), vectors

    def parts(self, theta, components):
        """``(J, omega0, vectors)``: ``vectors`` maps ``delta``, ``bias``, ``scale``, ``torque``
        and ``dipole`` to ``(B, 3)``, zero when not fitted; ``components``: the tensor's parameters
        are in ``components_to_tensor``'s coordinates (a bool, or a boolean array: both are
        evaluated and one is selected)."""
        layout = self.layout
        x = theta[:, tensor_columns(layout)]
        if isinstance(components, bool):
            J = (components_to_tensor if components else theta_to_tensor)(x)
        else:
            J = jnp.where(components, components_to_tensor(x), theta_to_tensor(x))
        parts = layout.split(theta)
        return J, parts["omega0"], fitted_vectors(parts, theta)

    def misfits(self, theta, data):
        """The model's measurements minus the data, unweighted, ``(B, n_t, 3)`` per group: the
        rates ``(1 + scale) omega(t) + bias``, then the attitude errors (rad)."""
        states, v = self.states(theta, data)
        rates = states.omega if self.principal else self.measured_rates(states.omega, v)
        return self._misfits(states, rates, data)

    def _misfits(self, states, rates, data):
        groups = []
        if self.rates:
            groups.append(rates - data.omega)
        if self.attitude:
            groups.append(attitude_error(states.q, data.q_obs))
        return groups

    def states(self, theta, data):
        """``(states, vectors)``: the states at the samples, fields ``(B, n_t, ...)``, and
        ``parts``' vectors."""
        if self.principal:
            x = self.layout.split(theta)
            q0 = quaternion_multiply(small_rotation(x["delta"]), data.q_ref) if self.attitude else data.q_ref
            return self.principal_states(u_to_ratios(x["u"]), x["omega0"], q0, data), fitted_vectors(
                {}, theta
            )
        J, omega0, v = self.parts(theta, data.components)
        q0 = jnp.zeros((len(theta), 4), theta.dtype).at[:, 3].set(1)
        if self.attitude:
            q0 = quaternion_multiply(small_rotation(v["delta"]), data.q_ref)
        state0 = unchecked(QuaternionState, omega=omega0, q=q0)
        ys, _ = on_grid(state0, self.dynamics(J, v, data), data.grid, self.every, data.index, (len(theta),))
        return from_rows(ys, (len(theta),), time_axis=True), v

    def principal_states(self, ratios, omega0, q0, data):
        """A principal model's states at the samples, fields ``(B, n_t, ...)``: the body of
        principal moments ``(1, Iy/Ix, Iz/Ix)`` from ``omega0`` and ``q0``, by RK4 on the blocks of
        ``data`` or by the exact solution at its ``times``."""
        n = len(ratios)
        state0 = unchecked(QuaternionState, omega=omega0, q=q0)
        dynamics = principal_dynamics(ratios)
        if self.propagator == "exact":
            return exact(state0, dynamics.inertia, jnp.asarray(data.times, ratios.dtype))
        grid = tuple(jnp.asarray(x, ratios.dtype) for x in data.grid)
        index = data.index if self.sample_blocks is None else self.sample_blocks
        ys, _ = on_grid(state0, dynamics, grid, self.every, index, (n,))
        return from_rows(ys, (n,), time_axis=True)

    def natural_residuals(self, ratios, omega0, q0, data):
        """A principal model's residuals (as ``residuals``) in the natural parameters."""
        states = self.principal_states(ratios, omega0, q0, data)
        return self._weighted(self._misfits(states, states.omega, data), data, len(ratios))

    def dynamics(self, J, vectors, data):
        """The bodies' ``Dynamics``: the tensors ``J`` ``(B, 3, 3)``, the rotor and torque
        histories of ``data``, its torque model, the fitted disturbance ``vectors["torque"]`` and
        residual dipole ``vectors["dipole"]``."""
        rotor = None if data.rotor is None else CubicSpline(*data.rotor)
        terms = []
        if data.torque is not None:
            terms.append(unchecked(TorqueHistory, **dict(zip(_SPLINE, data.torque, strict=True))))
        terms += (
            [unchecked(ConstantTorque, body=vectors["torque"], inertial=None)] if self.disturbance else []
        )
        terms += [] if data.torque_model is None else list(data.torque_model.terms)
        if self.dipole:
            field, orbit = data.dipole.field, data.dipole.orbit
            terms.append(unchecked(MagneticDipole, field=field, orbit=orbit, moment=vectors["dipole"]))
        torque = sum_of(terms) if terms else None
        return unchecked_dynamics(unchecked(InertiaTensor, matrix=J), torque, rotor)

    @staticmethod
    def measured_rates(omega, vectors):
        """What the gyro reads of the rates ``omega`` ``(B, ..., 3)``: ``(1 + scale) omega + bias``."""
        shape = (len(omega),) + (1,) * (omega.ndim - 2) + (3,)
        return (1 + vectors["scale"].reshape(shape)) * omega + vectors["bias"].reshape(shape)

    def residuals(self, theta, data):
        """The misfits over their noise, ``(B, n_t * 3)`` per group, concatenated."""
        return self._weighted(self.misfits(theta, data), data, len(theta))

    @staticmethod
    def _weighted(misfits, data, B):
        weights = [w for w in (data.weights, data.q_weights) if w is not None]
        return jnp.concatenate([(r * w).reshape(B, -1) for r, w in zip(misfits, weights, strict=True)], -1)

    def mask(self, n_window):
        return window_mask(self.n_t, 3 * (self.rates + self.attitude), n_window)


def principal_dynamics(ratios):
    """The torque-free ``Dynamics`` of bodies of principal moments ``(1, Iy/Ix, Iz/Ix)``, the
    ``ratios`` ``(B, 2)``."""
    ones = jnp.ones(len(ratios), ratios.dtype)
    return unchecked_dynamics(unchecked(Inertia, Ix=ones, Iy=ratios[:, 0], Iz=ratios[:, 1]), None, None)


def fitted_vectors(parts, theta):
    """``VECTORS`` ``(B, 3)`` of the named ``parts`` of ``theta``, zero where not fitted."""
    zero = jnp.zeros((len(theta), 3), theta.dtype)
    return {name: parts.get(name, zero) for name in VECTORS}


TENSOR_BLOCKS = ("log_trace", "log_diagonal", "off_diagonal")  # the tensor's parameters, in order


def tensor_columns(layout, *more):
    """The columns of ``layout``'s tensor parameters (``log_trace`` only where the scale is
    fitted), and of the blocks ``more`` after them."""
    return layout.columns(*(name for name in TENSOR_BLOCKS if name in layout), *more)


def tensor_layout(n_tensor, **blocks):
    """A ``Layout`` whose tensor parameters (``theta_to_tensor``'s, or ``components_to_tensor``'s
    in the same places) come first: the log of the trace where the scale is observable
    (``n_tensor`` 6), the shape's Cholesky log diagonal and off-diagonal entries; then ``blocks``."""
    return Layout.of(log_trace=n_tensor - 5, log_diagonal=2, off_diagonal=3, **blocks)


class Shots(typing.NamedTuple):
    """``Segments``' data: a ``TensorData`` laid out per segment (``segmented``: rates,
    attitudes and weights ``(B, K, L, ...)``, zero weights past the history's end, ``q_ref``
    each segment's first measured attitude ``(B, K, 4)``, ``grid`` the segments' blocks ``(K,
    n_blocks)``), the samples' ``positions`` ``(K, L + 1)`` (``segment_blocks``), the jumps'
    weights ``(G, B)`` (one over each group's noise) and the ``continuity`` weight."""

    data: TensorData
    positions: object
    jump_weights: object
    continuity: object


@dataclasses.dataclass(frozen=True)
class Segments:
    """Multiple shooting for a fit (see ``_shooting``): ``shot``'s model (a tensor or a principal
    ``TensorProblem``) cut into ``n_segments`` segments of ``length`` samples, each propagated
    from rates (and an attitude) of its own over the history's blocks of ``every`` steps.
    ``theta`` ``(B, P)``: the model's parameters shared by all segments (all but ``omega0`` and
    ``delta``), then each segment's ``omega`` ``(3 K)``, and with attitudes each one's ``delta``
    ``(3 K)``; the data are ``Shots``. Residuals: every sample's misfit, then the jumps from each
    segment's end to the next one's start (rates, then attitudes), over their noise and times
    ``continuity``."""

    shot: TensorProblem
    n_segments: int
    length: int
    every: int

    @property
    def n_t(self):
        return self.shot.n_t

    @property
    def shared(self):
        """The layout of the parameters shared by all segments."""
        return self.shot.layout.without("omega0", "delta")

    @property
    def layout(self):
        """``theta``'s blocks: the ``shared`` ones, each segment's ``omega`` and, with
        attitudes, each one's ``delta``."""
        K = self.n_segments
        return Layout.of(**dict(self.shared.blocks), omega=3 * K, delta=3 * K * self.shot.attitude)

    @property
    def sparsity(self):
        m = self.shot
        groups = m.rates + m.attitude
        return shooting_sparsity(self.shared.size, 1 + m.attitude, self.n_segments, self.length, groups)

    def starts(self, theta):
        """``(omega, delta)`` of each segment ``(B, K, 3)`` (``delta`` ``None`` without attitudes)."""
        B, K, parts = len(theta), self.n_segments, self.layout.split(theta)
        omega = parts["omega"].reshape(B, K, 3)
        return omega, parts["delta"].reshape(B, K, 3) if self.shot.attitude else None

    def residuals(self, theta, shots):
        m, data, B = self.shot, shots.data, len(theta)
        dynamics, vectors = m.body(theta, self.layout, data)
        omega0, delta = self.starts(theta)
        q0 = jnp.zeros((B, self.n_segments, 4), theta.dtype).at[..., 3].set(1)
        if m.attitude:
            q0 = quaternion_multiply(small_rotation(delta), data.q_ref)
        state0 = unchecked(QuaternionState, omega=omega0, q=q0)
        states = shoot(state0, dynamics, self.every, data.grid, shots.positions, (B,))
        parts, k = [], 0
        if m.rates:
            rates = states.omega[:, :, :-1]
            rates = rates if m.principal else m.measured_rates(rates, vectors)
            misfit = (rates - data.omega) * data.weights
            jumps = (states.omega[:, :-1, -1] - omega0[:, 1:]) * shots.jump_weights[k][:, None, None]
            parts += [misfit, jumps * shots.continuity]
            k += 1
        if m.attitude:
            misfit = attitude_error(states.q[:, :, :-1], data.q_obs) * data.q_weights
            jumps = attitude_error(states.q[:, :-1, -1], q0[:, 1:]) * shots.jump_weights[k][:, None, None]
            parts += [misfit, jumps * shots.continuity]
        return jnp.concatenate([x.reshape(B, -1) for x in parts], -1)

    def mask(self, n_window):
        K, L = self.n_segments, self.length
        groups = self.shot.rates + self.shot.attitude
        return jnp.ones((len(n_window), 3 * groups * (K * L + K - 1)))


def recover(model, theta, scale, data, jump_weights, first_window, solver, n_t):
    """Multiple shooting (``Segments``, ``segment_length``) from the fitted ``theta`` ``(B, P)``
    of the one-shot ``model`` (a tensor or a principal ``TensorProblem``; parameter scales
    ``scale``) on its weighted ``data`` of ``n_t`` samples (before their padding), then the whole
    history in one shot from its result: ``(theta, iterations, converged, n_segments)``. Each
    segment starts from the one-shot fit's own state at its first sample. The segments are laid
    out on the samples themselves, not padded to buckets."""
    B = len(theta)
    length = segment_length(first_window, n_t)
    index = np.asarray(data.index)[:n_t]
    starts, ends = (np.asarray(x)[: index[-1]] for x in data.grid)
    every, grid, positions = segment_blocks((model.every, starts, ends, index), length)
    segments = Segments(model, positions.shape[0], length, every)
    first = np.arange(0, n_t, length)
    states = _states(model, jnp.asarray(theta), data)
    q_ref = None if data.q_obs is None else np.asarray(data.q_obs)[:, first]  # each segment's first
    per_sample = {name: getattr(data, name) for name in ("omega", "weights", "q_obs", "q_weights")}
    per_sample = {name: None if x is None else segmented(_per_sample(x, n_t), length)
                  for name, x in per_sample.items()}  # fmt: skip
    laid_out = data._replace(grid=grid, q_ref=q_ref, index=None, **per_sample)
    starts = [states.omega[:, first].reshape(B, -1)]
    if model.attitude:  # the one shot's attitudes at the segments' starts, as rotations of q_ref
        starts.append(
            np.asarray(attitude_error(jnp.asarray(states.q[:, first]), jnp.asarray(q_ref))).reshape(B, -1)
        )
    shared = model.layout.columns(*segments.shared.names)
    x = np.concatenate([np.asarray(theta)[:, shared], *starts], 1)
    start_scales = [np.tile(scale[:, model.layout.columns("omega0")], len(first))] + [
        np.ones((B, 3 * len(first)))
    ] * model.attitude
    x_scale = np.concatenate([scale[:, shared], *start_scales], 1)
    iterations = np.zeros(B, int)
    for weight in CONTINUITY_WEIGHTS:
        shots = Shots(laid_out, positions, jump_weights, weight)
        whole = [np.full(B, segments.n_t)]
        x, more, _ = solve(solver, segments, x, x_scale, shots, whole)
        iterations += more
    one_shot = np.array(theta)
    one_shot[:, shared] = x[:, segments.layout.columns(*segments.shared.names)]
    omega, delta = (None if v is None else np.asarray(v)[:, 0] for v in segments.starts(jnp.asarray(x)))
    one_shot[:, model.layout.columns("omega0")] = omega  # the first segment's start is the history's
    if model.attitude:
        one_shot[:, model.layout.columns("delta")] = delta
    one_shot, more, converged = solve(solver, model, one_shot, scale, data, [np.full(B, n_t)])
    return one_shot, iterations + more, converged, segments.n_segments


def _per_sample(x, n_t):
    """The first ``n_t`` samples of ``x`` ``(B, n, ...)``, broadcast over them where ``n`` is 1
    (a weight per body)."""
    x = np.asarray(x)
    return np.broadcast_to(x, (x.shape[0], max(x.shape[1], n_t), *x.shape[2:]))[:, :n_t]


@jit(static_argnums=0)
def _model_states(model, theta, data):
    return model.states(theta, data)[0]


def _states(model, theta, data):
    """The one-shot model's states at the samples, fields ``(B, n_t, ...)``, as numpy arrays."""
    states = _model_states(model, theta, data)
    return unchecked(QuaternionState, omega=np.asarray(states.omega), q=np.asarray(states.q))


# --- the fit ----------------------------------------------------------------------
def _at_samples(spline, t, shape):
    """``(value, slope)`` of a spline ``(t_k, y, M)`` at the times ``t``, each ``shape``."""
    pairs = jax.vmap(lambda s: jax.jvp(CubicSpline(*spline), (s,), (jnp.ones_like(s),)))(jnp.asarray(t))
    return tuple(np.broadcast_to(np.moveaxis(np.asarray(x), 0, -2), shape) for x in pairs)


@jit
def _body_field(dipole, t, q):
    return dipole.body_field(t, q)


@jit
def torque_model_terms(torque, t, omega, q):
    """``(a, T)``: a torque model at the samples ``t`` ``(n,)`` of the rates ``omega`` and unit
    attitudes ``q`` written ``tau(J) = a + T j`` (``(n, 3)`` and ``(n, 3, 6)``, ``j = (xx, yy,
    zz, xy, xz, yz)``): its value at ``J = 0`` and its slope at the unit tensor, exact for a
    torque affine in ``J`` (gravity gradient is linear in it, constant and measured torques are
    independent of it)."""

    def at(j):
        args = unchecked_dynamics(unchecked(InertiaTensor, matrix=_matrix(j, jnp)), None, None)
        state = unchecked(QuaternionState, omega=omega, q=q)
        return jax.vmap(lambda tk, s: torque(tk, s, args))(t, state)

    unit = jnp.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0], t.dtype)
    return at(jnp.zeros_like(unit)), jax.jacfwd(at)(unit)


INLIER_WEIGHT = 0.3  # Huber's weight above which a sample is an inlier: |r| < k / 0.3 noises (4.5 at HUBER)
OUTLIER = 4.5  # a sample is reported an outlier beyond this many (robust) standard deviations
ROBUST_PASSES = 3  # reweighting passes of the Huber fit


def robust_sigma(r):
    """The noise of residuals ``(B, n, 3)`` per body from their median absolute deviation."""
    r = r.reshape(len(r), -1)
    return 1.4826 * np.median(np.abs(r - np.median(r, axis=1, keepdims=True)), axis=1)


def huber_weights(r, sigma, threshold=HUBER):
    """Huber's weights ``min(1, k sigma / |r|)`` of residuals ``(B, n, 3)`` (``k``: the ``threshold``)."""
    with np.errstate(divide="ignore"):
        return np.minimum(1.0, threshold * sigma[:, None, None] / np.abs(r))


ATTITUDE_NOISE = 4 / np.sqrt(3)  # attitude noise (rad per axis) over its quaternion components


def continuous_signs(q):
    """Quaternions ``(..., n, 4)`` with each sign chosen to follow its predecessor's (``q`` and
    ``-q`` are one attitude), for local fits across the samples."""
    q = np.array(q, float)
    flips = np.cumsum(np.sum(q[..., 1:, :] * q[..., :-1, :], -1) < 0, axis=-1) % 2
    q[..., 1:, :] *= np.where(flips, -1.0, 1.0)[..., None]
    return q


def rates_of_attitudes(q, q_dot):
    """Body rates ``2 vec(q' q*) / |q|^2`` ``(..., 3)`` of (smoothed) quaternions and their
    derivatives ``(..., 4)``."""
    conj = q * np.array([-1.0, -1.0, -1.0, 1.0])
    product = np.asarray(quaternion_multiply(jnp.asarray(q_dot), jnp.asarray(conj)))
    return 2 * product[..., :3] / np.sum(q**2, -1, keepdims=True)


def _local_fit(t, y, window, robust):
    """``(smooth, slope, noise, far)`` of local cubic fits to ``y`` ``(n, m)``, the noise from
    their residuals (corrected for the leverage); with ``robust`` the samples beyond ``OUTLIER``
    robust spreads (``far``) are replaced by the first fit's values and fitted again."""
    smooth, slope, leverage = local_polynomial(t, y, window)
    far = np.zeros(y.shape, bool)
    if robust:
        spread = robust_sigma((y - smooth)[None])[0] / np.sqrt(1 - np.mean(leverage))
        far = np.abs(y - smooth) > OUTLIER * spread
        smooth, slope, leverage = local_polynomial(t, np.where(far, smooth, y), window)
    noise = np.sqrt(np.mean((y - smooth)[~far] ** 2) / (1 - np.mean(leverage)))
    return smooth, slope, noise, far


def linear_start(layout, t, omega, known, robust=False):
    """One body's start ``(theta, noise, far, period)`` from its rates ``omega`` ``(n_t, 3)``
    (measured, or of the attitudes) with no guess: local cubic fits over a fraction of the
    fastest ``period``, the linear least squares of Euler's equations on them (with the
    ``known`` rotor momentum ``h``, ``h_dot``, torque ``tau``, torque model's ``tau_matrix``
    and body ``field`` at the samples, see ``linear_tensor_estimate``), the nearest
    physical tensor, ``omega0`` the first smoothed rate and zero for the other 3-vectors but
    the disturbance's and the dipole's linear estimates; ``noise`` the local fits' (``far``: their outliers).

    >>> import jax.numpy as jnp, numpy as np, attjax as aj
    >>> t = np.arange(400.0)
    >>> truth = aj.InertiaTensor(jnp.array([[2.0, 0.1, 0.0], [0.1, 3.0, 0.2], [0.0, 0.2, 4.0]]))
    >>> state = aj.QuaternionState(jnp.array([0.05, 0.02, 0.03]), jnp.array([0.0, 0, 0, 1]))
    >>> omega = np.asarray(aj.exact(state, truth, t).omega)
    >>> theta, *_ = linear_start(TensorProblem(400, 5, False, 1), t, omega, {})
    >>> J = np.asarray(theta_to_tensor(jnp.asarray(theta[None, :5])))[0]  # the shape: unit trace
    >>> bool(np.abs(9 * J - truth.matrix).max() < 1e-4)  # the local fits' own error: 3e-5
    True
    """
    period = fastest_period(t, omega)
    smooth, slope, noise, far = _local_fit(t, omega, smoothing_window(t, period), robust)
    j, d, m = linear_tensor_estimate(smooth, slope, **known, disturbance=layout.disturbance)
    J0 = nearest_physical(j)
    d, m = (np.zeros(3) if x is None else x * np.trace(J0) / np.sum(j[:3]) for x in (d, m))  # at J0's scale
    tensor = tensor_to_theta(J0, layout.n_tensor == 6)
    names = layout.layout
    parts = names.split(np.concatenate([tensor, np.zeros(names.size - len(tensor))]))  # the tensor's blocks
    parts |= dict(
        omega0=smooth[0], delta=np.zeros(3), bias=np.zeros(3), scale=np.zeros(3), torque=d, dipole=m
    )
    return names.join(parts), noise, far, period


class TensorStart(typing.NamedTuple):
    """A tensor fit's start (``tensor_start``): its ``layout`` (a ``TensorProblem`` of the
    history's samples), the parameters ``theta`` and their scales ``scale`` ``(B, P)``, and what
    the local fits saw: the rates ``seen`` ``(B, n_t, 3)`` (measured, or of the attitudes), the
    groups' noise ``(G, B)``, the rates' noise and fastest period ``(B,)``, Huber's weights
    ``robust`` ``(G, B, n_t, 3)``, the attitudes with continuous signs, the rotor's and the
    torque's splines, whether the scale is observable, the rates' rms ``(B,)`` and the fitted
    dipole's ``MagneticDipole`` (or ``None``)."""

    layout: object
    theta: object
    scale: object
    seen: object
    noise: object
    rate_noise: object
    period: object
    robust: object
    q_obs: object
    spline: object
    torque_spline: object
    scale_observable: bool
    data_rms: object
    dipole: object = None


def tensor_start(t, omega, *, rotor_momentum, gyro_bias, torque=None, disturbance=False, huber=None,
                 scale_factors=False, q_obs=None, torque_model=None, dipole=None):  # fmt: skip
    """The start of a tensor fit with no guess (``linear_start`` per body), on ``fit_tensor``'s
    arguments: a ``TensorStart``."""
    rates, attitude = omega is not None, q_obs is not None
    groups = ("rates",) * rates + ("attitude",) * attitude
    B, n_t = (omega if rates else q_obs).shape[:2]
    spline = torque_spline = None
    h = h_dot = tau = np.zeros((B, n_t, 3))
    if rotor_momentum is not None:
        spline = (*rotor_momentum, spline_second_derivatives(*rotor_momentum))
        h, h_dot = _at_samples(spline, t, (B, n_t, 3))
    if torque is not None:
        torque_spline = (*torque, spline_second_derivatives(*torque))
        tau = _at_samples(torque_spline, t, (B, n_t, 3))[0]
    seen = np.empty((B, n_t, 3))  # the rates: measured, or of the attitudes' local fits
    noise, rate_noise, period = np.empty((len(groups), B)), np.empty(B), np.empty(B)
    robust = np.ones((len(groups), B, n_t, 3))  # Huber's weights, per group
    q_smooth = np.empty((B, n_t, 4)) if attitude else None
    if attitude:
        q_obs = continuous_signs(q_obs)
    for b in range(B):
        if attitude:
            q_window = smoothing_window(t, fastest_period(t, q_obs[b]))
            q_smooth[b], q_dot, q_noise, far = _local_fit(t, q_obs[b], q_window, huber)
            noise[-1, b] = ATTITUDE_NOISE * q_noise
            robust[-1, b][far.any(-1)] = 0.0
        seen[b] = omega[b] if rates else rates_of_attitudes(q_smooth[b], q_dot)
    model_tau = model_slope = field = None
    q_unit = None if q_smooth is None else q_smooth / np.linalg.norm(q_smooth, axis=-1, keepdims=True)
    if dipole is not None:  # the body field at the attitudes' local fits
        field = np.asarray(
            _body_field(dipole, jnp.asarray(np.tile(t, B)), jnp.asarray(q_unit.reshape(-1, 4)))
        )
        field = field.reshape(B, n_t, 3)
    if torque_model is not None:  # the torque at the attitudes' local fits, in the tensor
        flat = (
            jnp.asarray(np.tile(t, B)),
            jnp.asarray(seen.reshape(-1, 3)),
            jnp.asarray(q_unit.reshape(-1, 4)),
        )
        model_tau, model_slope = (np.asarray(x) for x in torque_model_terms(torque_model, *flat))
        model_tau, model_slope = model_tau.reshape(B, n_t, 3), model_slope.reshape(B, n_t, 3, 6)
    # a torque that scales with the tensor (gravity gradient's, zero at J = 0) leaves the scale unseen
    scaled_torque = model_tau is not None and bool(np.any(model_tau != 0))
    scale_observable = rotor_momentum is not None or torque is not None or scaled_torque
    n_tensor = 6 if scale_observable else 5
    layout = TensorProblem(n_t, n_tensor, bool(gyro_bias), 1, disturbance, scale_factors, rates, attitude,
                           dipole=dipole is not None)  # fmt: skip
    starts = []
    for b in range(B):
        known = dict(h=h[b], h_dot=h_dot[b]) if rotor_momentum is not None else {}
        known |= dict(tau=tau[b]) if torque is not None else {}
        if model_slope is not None:
            known["tau_matrix"] = model_slope[b]
        if scaled_torque:
            known["tau"] = known.get("tau", 0) + model_tau[b]
        if field is not None:
            known["field"] = field[b]
        start, rate_noise[b], far, period[b] = linear_start(layout, t, seen[b], known, huber)
        starts.append(start)
        if rates:
            noise[0, b] = rate_noise[b]
            robust[0, b][far] = 0.0
    theta = np.stack(starts)
    data_rms = np.sqrt(np.mean(seen**2, axis=(1, 2)))
    rate_scale = np.where(data_rms > 0, data_rms, 1.0)
    # the parameters' scales: 1 for L's log diagonal, L's own size for its other entries, the
    # rates' for omega0 and the bias, 1 for the attitude's rotation and the scale factors, the
    # gyroscopic torque tr(J) |omega|^2 for the disturbance, and that torque over the field's rms
    # for the dipole
    names = layout.layout
    logs = np.concatenate([np.zeros((B, 1)), theta[:, names.columns("log_diagonal")]], 1)
    scale = np.ones(theta.shape)
    scale[:, names.columns("off_diagonal")] = np.exp(logs.mean(axis=1))[:, None]
    scale[:, names.columns("omega0")] = rate_scale[:, None]
    trace = np.trace(np.asarray(theta_to_tensor(theta[:, tensor_columns(names)])), axis1=1, axis2=2)
    unit = dict(delta=1.0, bias=rate_scale[:, None], scale=1.0, torque=(trace * rate_scale**2)[:, None])
    if field is not None:
        unit["dipole"] = unit["torque"] / np.sqrt(np.mean(field**2, axis=(1, 2)))[:, None]
    for name in layout.extras:
        scale[:, names.columns(name)] = unit[name]
    return TensorStart(layout, theta, scale, seen, noise, rate_noise, period, robust, q_obs, spline,
                       torque_spline, scale_observable, data_rms, dipole)  # fmt: skip


def rates_equivalent(x, groups, span):
    """The most demanding of the groups' accuracies ``x`` ``(G, B)``, in rates (attitudes over the
    ``span``)."""
    per_span = np.array([1.0 if g == "rates" else span for g in groups])[:, None]
    return (x / per_span).min(axis=0)


def first_noise(start, t, sigma, sigma_attitude):
    """The first fits' noise per group ``(G, B)`` (the given ``sigma`` and ``sigma_attitude``, else
    the start's local fits', never below a millionth of the model's floor), that ``floor``
    ``(G, B)``, and the accuracy ``(B,)`` the model's step is set for (``model_step``)."""
    layout, B = start.layout, len(start.theta)
    groups = ("rates",) * layout.rates + ("attitude",) * layout.attitude
    given = [sigma if g == "rates" else sigma_attitude for g in groups]
    floors = {"rates": rate_floor(start.data_rms), "attitude": np.full(B, MODEL_FLOOR)}
    floor = np.stack([floors[g] for g in groups])
    sigmas = np.stack([start.noise[k] if s is None else np.broadcast_to(np.asarray(s, float), (B,))
                       for k, s in enumerate(given)])  # fmt: skip
    accuracy = rates_equivalent(sigmas, groups, t[-1] - t[0])
    return np.maximum(sigmas, 1e-6 * floor), floor, accuracy


def with_weights(model, data, weights):
    """``data`` with the groups' ``weights`` ``(G, B, n_t, 3)`` (zero on the padding)."""
    weights = [padded_samples(w, model.n_t, fill=0.0) for w in weights]
    return data._replace(
        weights=weights[0] if model.rates else None, q_weights=weights[-1] if model.attitude else None
    )


def model_and_data(start, t, omega, step, weights, torque_model=None, pad=True):
    """The start's ``TensorProblem`` on RK4 blocks of at most ``step`` s (its samples padded to a
    bucket for a small fit where ``pad``, ``padded_layout``) and its ``TensorData``, weighted by
    ``weights`` ``(G, B, n_t, 3)``: ``(model, data)``."""
    B, n_t = start.seen.shape[:2]
    every, grid, index = padded_layout(t, float(step), pad=pad and B * n_t <= MAX_PADDED_SAMPLES)
    model = dataclasses.replace(start.layout, n_t=len(index), every=every)
    q_obs = start.q_obs
    data = TensorData(padded_samples(omega, model.n_t), None, grid, start.spline, start.torque_spline,
                      None if q_obs is None else q_obs[:, 0], padded_samples(q_obs, model.n_t),
                      torque_model=torque_model, index=index, dipole=start.dipole)  # fmt: skip
    return model, with_weights(model, data, weights)


def fit_tensor(t, omega, *, sigma, rotor_momentum, gyro_bias, max_iterations, max_relative_error,
               torque=None, disturbance=False, huber=None, scale_factors=False, q_obs=None,
               sigma_attitude=None, torque_model=None, dipole=None):  # fmt: skip
    """The tensor fit of ``fit(history, TensorModel(...))``: a dict of ``InertiaFit``'s fields,
    on validated ``t`` ``(n_t,)``, rates ``(B, n_t, 3)`` and/or attitudes ``q_obs`` ``(B, n_t,
    4)`` (one may be ``None``), and rotor and torque samples ``(t_k, y_k)`` or ``None``;
    ``disturbance`` fits a constant body torque too, ``scale_factors`` the gyro's, and
    ``huber`` (``None`` or Huber's threshold) uses Huber's loss (iteratively reweighted),
    reporting the outliers;
    ``torque_model`` (a ``TorqueSum`` shared by the bodies, with attitudes) is a torque of the
    attitude (gravity gradient on its orbit): the start evaluates it on the attitudes' local fits;
    ``dipole`` (a ``MagneticDipole``, with attitudes) fits a residual dipole in its field.

    Each group of measurements (rates, attitudes) is weighted by its noise: the given one, or
    first the local fits' and then the residuals' own. Attitudes alone give the rates of the
    start as ``rates_of_attitudes`` of their local fits."""
    rates, attitude = omega is not None, q_obs is not None
    groups = ("rates",) * rates + ("attitude",) * attitude
    B, n_t = (omega if rates else q_obs).shape[:2]
    start = tensor_start(t, omega, rotor_momentum=rotor_momentum, gyro_bias=gyro_bias, torque=torque,
                         disturbance=disturbance, huber=huber, scale_factors=scale_factors, q_obs=q_obs,
                         torque_model=torque_model, dipole=dipole)  # fmt: skip
    layout, theta, scale, seen, noise, rate_noise, period, robust, q_obs, spline, torque_spline = start[:11]
    scale_observable, data_rms = start.scale_observable, start.data_rms

    span = t[-1] - t[0]
    given = [sigma if g == "rates" else sigma_attitude for g in groups]
    sigmas, floor, accuracy = first_noise(start, t, sigma, sigma_attitude)
    first_sigmas = sigmas  # the first fits' weights (never infinite)

    def rate_equivalent(x):
        return rates_equivalent(x, groups, span)

    windows = windows_of(n_t, span / (n_t - 1), period)
    iterations, step = 0, np.inf

    def weighted(data, weights):
        return with_weights(model, data, weights)

    solver = LevenbergMarquardt(max_iterations)

    def refit(model, theta, data, windows):
        theta, more, converged = solve(
            solver, model, theta, scale, data, windows, np.ones(B), whole_first=True, compact=True,
            damping=TENSOR_DAMPING,
        )  # fmt: skip
        r = _misfits(model, theta, data, n_t)
        return theta, more, converged, r

    def residual_rms(r):
        inlier = (robust > INLIER_WEIGHT) if huber else np.ones(r.shape, bool)
        return np.sqrt(np.sum(np.where(inlier, r, 0) ** 2, axis=(2, 3)) / np.sum(inlier, axis=(2, 3)))

    # The model's step is set by the noise. Residuals far below the noise estimate (data
    # without noise, where the local fits see only their own misfit) refine it once, from the
    # fit's own residuals.
    for refine in (False, True):
        step, previous = min(model_step(seen, span, accuracy), span), step
        if refine and step >= previous:
            break
        model, data = model_and_data(start, t, omega, step, robust / sigmas[..., None, None], torque_model)
        theta, more, converged, r = refit(model, theta, data, windows)
        iterations = iterations + more
        for _ in range(ROBUST_PASSES if huber else 0):  # iteratively reweighted least squares
            spread = np.maximum(np.stack([robust_sigma(x) for x in r]), 1e-6 * floor)
            robust = np.stack([huber_weights(x, s, huber) for x, s in zip(r, spread, strict=True)])
            data = weighted(data, robust / spread[..., None, None])
            theta, more, converged, r = refit(model, theta, data, windows[-1:])
            iterations = iterations + more
        rms = residual_rms(r)
        if all(s is not None for s in given) or (rate_equivalent(rms) >= 0.1 * accuracy).any():
            break
        accuracy, windows = rate_equivalent(rms), windows[-1:]
    m = 3 * n_t * len(groups)
    dof = max(m - theta.shape[1], 1) / m

    def noise_of(rms):
        """The groups' noise: the given one, or the residuals' (with Huber's loss, the inliers')."""
        return np.stack([np.maximum(rms[k] / np.sqrt(dof), floor[k]) if s is None
                         else np.broadcast_to(np.asarray(s, float), (B,))
                         for k, s in enumerate(given)])  # fmt: skip

    # Perhaps a local minimum: residuals significantly above the noise the data show by
    # themselves (4 standard deviations of a rms over 3 n_t residuals). Multiple shooting tries
    # again, weighted as the first fits, and the better fit is kept.
    significant = local_minimum_margin(n_t)
    suspect = (rms > (1 + significant) * np.maximum(noise, floor)).any(axis=0)
    recovered, n_segments = np.zeros(B, bool), 0
    if suspect.any():
        at = np.flatnonzero(suspect)
        some = weighted(data, robust / first_sigmas[..., None, None]).take(at)
        retry, more, retry_converged, n_segments = recover(
            model, theta[at], scale[at], some, 1 / first_sigmas[:, at], windows[0][at].max(), solver, n_t,
        )  # fmt: skip
        iterations = iterations + np.bincount(at, more, B).astype(int)
        r_retry = _misfits(model, retry, some, n_t)
        weights = np.stack([w for w in (some.weights, some.q_weights) if w is not None])[:, :, :n_t]
        before, after = (np.sum((x * weights) ** 2, axis=(0, 2, 3)) for x in (r[:, at], r_retry))
        better = after < before
        theta, converged = np.array(theta), np.array(converged)
        theta[at[better]], converged[at[better]] = retry[better], retry_converged[better]
        r[:, at[better]] = r_retry[:, better]
        recovered[at] = after < (1 - significant) ** 2 * before
        rms = residual_rms(r)
    sigmas = noise_of(rms)
    if len(groups) == 2 and None in given:  # again, each group weighted by its own noise
        if huber:
            robust = np.stack([huber_weights(x, s, huber) for x, s in zip(r, sigmas, strict=True)])
        theta, more, converged, r = refit(
            model, theta, weighted(data, robust / sigmas[..., None, None]), windows[-1:]
        )
        iterations = iterations + more
        rms = residual_rms(r)
        sigmas = noise_of(rms)
    if huber:
        robust = np.stack([huber_weights(x, s, huber) for x, s in zip(r, sigmas, strict=True)])
    data = weighted(data, robust / sigmas[..., None, None])
    fit = dict(iterations=iterations, scale_observable=scale_observable, recovered=recovered)
    fit |= dict(residual_rms=rms[0], sigma=sigmas[0]) if rates else dict(residual_rms=None, sigma=None)
    fit |= dict(attitude_rms=rms[-1], sigma_attitude=sigmas[-1]) if attitude else {}
    if huber:
        fit["outliers"] = (np.abs(r) > OUTLIER * sigmas[..., None, None]).any(axis=(0, -1))
    noise = np.maximum(noise, floor)
    units = {"rates": "rad/s", "attitude": "rad"}
    tried = f"also after multiple shooting over {n_segments} segments, " if n_segments else ""
    after = f"a local minimum, {tried}or a torque or an input that the model lacks"
    unexplained = [
        next((unexplained_message(rms[k, b], noise[k, b], units[g], group="" if g == "rates" else "attitude ",
                                  after=after)
              for k, g in enumerate(groups) if not explains(rms[k, b], noise[k, b])), "")
        for b in range(B)
    ]  # fmt: skip
    rate_noise = np.maximum(rate_noise, rate_floor(data_rms))
    verdict = dict(seen=seen, rate_noise=rate_noise, unexplained=unexplained, period=period, t=t,
                   max_relative_error=max_relative_error)  # fmt: skip
    fit |= _uncertainty(model, theta, scale, data, converged, **verdict)
    if attitude:
        fit["q0"] = np.asarray(quaternion_multiply(small_rotation(jnp.asarray(fit.pop("delta"))), data.q_ref))
    else:
        fit.pop("delta")
    return fit


def _misfits(model, theta, data, n_t):
    """``TensorProblem.misfits`` of the first ``n_t`` samples (the padding cut off) as one numpy
    array ``(G, B, n_t, 3)``: the residuals at unit weights, from the fit's compiled
    ``residuals`` (not a program of their own)."""
    unit = {name: None if w is None else np.ones(w.shape) for name, w in
            (("weights", data.weights), ("q_weights", data.q_weights))}  # fmt: skip
    r = residuals(model, theta, data._replace(**unit))
    return np.moveaxis(np.array(r).reshape(len(theta), -1, model.n_t, 3), 1, 0)[:, :, :n_t]


@jit(static_argnums=0)
def _linearised(model, theta):
    """The reported quantities (``_derived``), the principal frame and their Jacobian
    ``(B, D + 3, P)`` in the parameters (the principal axes' angles last)."""

    def derived_and_axes(th):
        """The quantities and the axes' small rotation from themselves (zero; its derivative
        is the frame's), with the primal quantities as the auxiliary output: one trace."""
        nat, q = _derived(model, th)
        return jnp.concatenate([nat, attitude_error(q, jax.lax.stop_gradient(q))]), (nat, q)

    jacobian, (natural, q_axes) = jax.vmap(jax.jacfwd(derived_and_axes, has_aux=True))(theta)
    return natural, q_axes, jacobian


def _derived(model, theta):
    """What a tensor fit reports, from one body's parameters ``(P,)``: ``(natural, q_axes)``
    with ``natural = (Iy/Ix, Iz/Ix, xx..yz, omega0, bias, moments)`` and the principal frame.

    The moments are the eigenvalues, in ``principal_axes``' labelling: their derivative stays
    finite where two are equal (an axisymmetric body), while the frame's does not."""
    J, omega0, vectors = model.parts(theta[None], components=True)
    principal, q_axes = principal_axes(unchecked(InertiaTensor, matrix=J[0] / jnp.trace(J[0])))  # the shape's
    rank = jnp.argsort(jnp.argsort(principal.moments))
    moments = jnp.linalg.eigvalsh(J[0])[rank]
    parts = dict(ratios=moments[1:] / moments[0], components=tensor_components(J[0]), omega0=omega0[0],
                 moments=moments, **{name: vectors[name][0] for name in model.extras})  # fmt: skip
    return derived_layout(model).without("axes").join(parts), q_axes


def derived_layout(model):
    """What a tensor fit reports (``_derived``), then the principal axes' angles: the ratios, the
    tensor's components, ``omega0``, the fitted 3-vectors, the principal moments, the angles."""
    return Layout.of(
        ratios=2, components=6, omega0=3, **{name: 3 for name in model.extras}, moments=3, axes=3
    )


def _uncertainty(model, theta, scale, data, converged, *, seen, rate_noise, unexplained, period, t,
                 max_relative_error):  # fmt: skip
    """The fit's estimates with their covariance (linear propagation), and the verdict on the
    rates ``seen`` (measured, or of the attitudes) with their noise; ``unexplained`` says, per
    body, how the fit does not explain the data (``""`` when it does). The information is taken
    in the tensor's own components (``components_to_tensor``), regular on a flat body too."""
    layout, derived, tensor_part = model.layout, derived_layout(model), tensor_columns(model.layout)
    tensor = np.asarray(theta_to_tensor(theta[:, tensor_part]))
    data = data._replace(components=np.array(True))
    theta = np.array(theta)
    theta[:, tensor_part] = theta_to_components(theta[:, tensor_part])
    scale = scale.copy()
    scale[:, layout.columns("log_diagonal", "off_diagonal")] = 1.0  # the unit-trace shape's components
    F = gauss_newton_information(model, theta, data)
    natural, q_axes, G = (np.asarray(x) for x in _linearised(model, theta))
    C = covariance_from_information(F, scale)  # in the parameters' scales: rank by their units
    full = propagated_covariance(G, C, scale)
    errors = np.sqrt(np.abs(np.diagonal(full, axis1=1, axis2=2)))
    estimates, standard_errors = derived.without("axes").split(natural), derived.split(errors)
    ratios, ratio_errors = estimates["ratios"], standard_errors["ratios"]
    moments, moment_errors = estimates["moments"], standard_errors["moments"]
    axis_errors = standard_errors["axes"]
    identifiable = np.isfinite(ratio_errors) & (ratio_errors < max_relative_error * np.abs(ratios))
    axes_known = np.isfinite(axis_errors) & (axis_errors < max_relative_error)
    # the scale, log tr(J), when observable: its standard error is the trace's relative one
    if "log_trace" in layout:
        log_trace = layout.columns("log_trace").start
        scale_error = np.sqrt(C[:, log_trace, log_trace])
    else:
        scale_error = np.zeros(len(theta))
    scale_known = np.isfinite(scale_error) & (scale_error < max_relative_error)
    degenerate = ~identifiable.all(axis=1) | ~axes_known.all(axis=1) | ~scale_known
    explains = np.array([not text for text in unexplained])
    messages = tuple(
        _verdict(
            seen[b],
            rate_noise[b],
            ratios[b],
            ratio_errors[b],
            identifiable[b],
            moments[b],
            moment_errors[b],
            axis_errors[b],
            axes_known[b],
            period[b],
            t,
            unexplained=unexplained[b],
            scale_error=scale_error[b] if not scale_known[b] else None,
        )  # fmt: skip
        for b in range(len(theta))
    )
    reported = derived.without("moments", "axes")
    vector_names = {name: tuple(f"{name}_{axis}" for axis in "xyz") for name in model.extras}
    names = reported.labels(ratios=RATIO_NAMES, components=TENSOR_NAMES, omega0=RATE_NAMES, **vector_names)
    P = reported.size
    components = derived.columns("components")

    return dict(
        ratios=ratios,
        omega0=estimates["omega0"],
        covariance=full[:, :P, :P],
        standard_errors=errors[:, :P],
        parameters=names,
        converged=converged & (explains | degenerate),
        identifiable=identifiable,
        degenerate=degenerate,
        message=messages,
        tensor=tensor,
        tensor_covariance=full[:, components, components],
        principal_moments=moments,
        principal_moment_errors=moment_errors,
        principal_axes=q_axes,
        principal_axis_errors=axis_errors,
        gyro_bias=estimates.get("bias"),
        gyro_bias_errors=standard_errors.get("bias"),
        gyro_scale_factors=estimates.get("scale"),
        gyro_scale_factor_errors=standard_errors.get("scale"),
        disturbance_torque=estimates.get("torque"),
        disturbance_torque_errors=standard_errors.get("torque"),
        residual_dipole=estimates.get("dipole"),
        residual_dipole_errors=standard_errors.get("dipole"),
        delta=estimates.get("delta"),
    )


AXISYMMETRY = 1e-6  # two principal moments closer than this (relative), or than 3 of their errors


def propagated_covariance(G, C, scale):
    """``G C G^T`` ``(B, D, D)``: the covariance ``C`` ``(B, P, P)`` of parameters of scales
    ``scale`` carried to derived quantities by their Jacobian ``G`` ``(B, D, P)``. A parameter
    the data do not fix (infinite variance) makes every quantity that depends on it
    (``|G| scale`` above 1e-9 of the quantity's largest) unknown: infinite variance, NaN
    covariances; the others keep theirs (the ratios do not depend on a lost scale)."""
    lost = ~np.isfinite(np.diagonal(C, axis1=1, axis2=2))
    weight = np.abs(G) * scale[:, None, :]
    depends = (weight > 1e-9 * weight.max(axis=2, keepdims=True)) & lost[:, None, :]
    unknown = depends.any(axis=2)
    full = np.einsum("bip,bpq,bjq->bij", G, np.where(np.isfinite(C), C, 0.0), G)
    full[unknown[:, :, None] | unknown[:, None, :]] = np.nan
    diagonal = np.diagonal(full, axis1=1, axis2=2).copy()
    diagonal[unknown] = np.inf
    index = np.arange(full.shape[1])
    full[:, index, index] = diagonal
    return full


def _verdict(*args, unexplained, scale_error):
    """Why one tensor fit is degenerate (``_degeneracy``) and/or does not explain the data
    (``unexplained``), ``""`` when neither."""
    reason = _degeneracy(*args, scale_error)
    return "; ".join(text for text in (unexplained, reason) if text)


def _degeneracy(omega, noise, ratios, ratio_errors, identifiable, moments, moment_errors, axis_errors,
                axes_known, period, t, scale_error=None):  # fmt: skip
    """Why one tensor fit is degenerate (``""`` when it is not); ``scale_error`` is the relative
    error of the trace when the data do not fix it."""
    constant = np.abs(omega - omega.mean(axis=0)).max() <= 5 * noise
    relative = ratio_errors / np.abs(ratios)
    if not identifiable.all() and constant:
        return explain_degeneracy(omega, noise, identifiable, relative, period, t)
    i, j = sorted(itertools.combinations(range(3), 2), key=lambda p: abs(moments[p[0]] - moments[p[1]]))[0]
    gap = abs(moments[i] - moments[j])
    gap_error = np.hypot(moment_errors[i], moment_errors[j])
    if not (identifiable.all() and axes_known.all()) and (
        gap <= AXISYMMETRY * moments.max() or (np.isfinite(gap_error) and gap <= 3 * gap_error)
    ):
        k = 3 - i - j
        return (
            f"an axisymmetric body: principal moments {moments[i]:.6g} and {moments[j]:.6g} agree (to "
            f"{gap:.2g}), so the principal frame is not determined about the axis of the third, "
            f"{moments[k]:.6g}"
        )
    if not identifiable.all():
        return explain_degeneracy(omega, noise, identifiable, relative, period, t)
    if not axes_known.all():
        lost = " and ".join("xyz"[i] for i in np.flatnonzero(~axes_known))
        worst = np.nanmax(np.where(axes_known, 0, axis_errors))
        return f"the principal frame is not determined about its {lost} axis (standard error {worst:.2g} rad)"
    if scale_error is not None:
        return (
            f"the wheel momentum and the known torques are too weak to fix the tensor's scale (relative "
            f"standard error {scale_error:.2g} of its trace)"
        )
    return ""
