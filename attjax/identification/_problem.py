"""``least_squares_problem``: the weighted least-squares problem that ``fit`` solves, public, for
a solver of one's own (scipy, optimistix, a custom Levenberg-Marquardt) or for a study of the
cost itself."""

import dataclasses

import jax.numpy as jnp
import numpy as np

from ..base._compile import jit
from ..dynamics._rotations import quaternion_multiply, small_rotation
from ._fit import check_principal_history, default_model
from ._fit_result import DELTA_NAMES, RATE_NAMES
from ._history import History
from ._identify import _natural, model_and_clock, principal_data, principal_start, tensor_arguments
from ._least_squares import jacobian, model_step, residuals
from ._models import PrincipalModel, TensorModel
from ._telemetry import first_noise, model_and_data, tensor_start

_VECTOR_FIELDS = {"bias": "gyro_bias", "scale": "gyro_scale_factors", "torque": "disturbance_torque",
                  "dipole": "residual_dipole"}  # fmt: skip


@jit(static_argnames=("model",))
def _jacobian(model, theta, data):
    return jacobian(lambda th: model.residuals(th, data), theta)[1]


@jit(static_argnames=("model",))
def _tensor_parts(model, theta):
    return model.parts(theta, components=False)


@dataclasses.dataclass(frozen=True, eq=False)
class LeastSquaresProblem:
    """The weighted least-squares problem of a fit, one per spacecraft, batched.

    ``theta`` ``(B, P)`` holds the parameters of ``B`` spacecraft in the fit's own unconstrained
    coordinates (every value is a physical body: see ``parameters``); ``residuals(theta)``
    ``(B, m)`` are the misfits over their noise, so that the fit minimises ``sum(r**2)`` per body;
    ``jacobian(theta)`` ``(B, m, P)`` is their derivative (forward mode, one pass per
    parameter). Both are compiled once per shape. ``estimates(theta)`` reads the physical
    quantities back. Build one with ``least_squares_problem``.

    Attributes:
        start: ``(B, P)``, the fit's data-driven start (no guess needed).
        scale: ``(B, P)``, the parameters' typical sizes, for a solver's scaling.
        parameters: the names of the ``P`` columns.
        model: the compiled forward model (static configuration).
        data: its data (samples, weights, RK4 blocks).

    Its ``take(rows)`` is the problem of the spacecraft ``rows`` alone, on the same compiled
    programs per shape.

    >>> import jax.numpy as jnp, numpy as np, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0, 0, 1]))
    >>> t = np.arange(500.0)
    >>> omega = aj.exact(s0, aj.Inertia(1.0, 0.95, 0.26), t).omega
    >>> problem = aj.least_squares_problem(aj.History(t, omega=omega, sigma=1e-5))
    >>> problem.parameters
    ('u_1', 'u_2', 'omega0_x', 'omega0_y', 'omega0_z')
    >>> problem.residuals(problem.start).shape, problem.jacobian(problem.start).shape
    ((1, 1500), (1, 1500, 5))
    """

    start: np.ndarray
    scale: np.ndarray
    parameters: tuple
    model: object
    data: object

    def residuals(self, theta):
        """The whitened residuals ``(B, m)`` at ``theta`` ``(B, P)``."""
        return residuals(self.model, jnp.asarray(theta), self.data)

    def jacobian(self, theta):
        """The residuals' Jacobian ``(B, m, P)`` at ``theta`` ``(B, P)``."""
        return _jacobian(self.model, jnp.asarray(theta), self.data)

    def estimates(self, theta):
        """The physical quantities of ``theta`` ``(B, P)``, as arrays with a leading batch axis.

        Returns:
            For a principal model: ``ratios`` ``(B, 2)``, ``omega0`` ``(B, 3)`` and ``q0``
            ``(B, 4)`` (the reference attitude rotated by the fitted ``delta``, or the
            identity). For a tensor model: ``tensor`` ``(B, 3, 3)`` (at unit trace unless its
            scale is fitted), ``omega0``, and whichever of ``gyro_bias``,
            ``gyro_scale_factors``, ``disturbance_torque``, ``residual_dipole`` and ``q0`` the
            model fits.
        """
        theta = jnp.asarray(theta)
        if self.model.principal:
            ratios, omega0, q0 = _natural(theta, jnp.asarray(self.data.q_ref), self.model.attitude)
            return dict(ratios=ratios, omega0=omega0, q0=q0)
        J, omega0, vectors = _tensor_parts(self.model, theta)
        out = dict(tensor=J, omega0=omega0)
        out |= {field: vectors[name] for name, field in _VECTOR_FIELDS.items() if name in self.model.extras}
        if "delta" in self.model.extras:
            out["q0"] = quaternion_multiply(small_rotation(vectors["delta"]), self.data.q_ref)
        return out

    def take(self, rows):
        """The problem of the spacecraft ``rows`` (an index array) alone."""
        rows = np.atleast_1d(np.asarray(rows))
        taken = dict(start=self.start[rows], scale=self.scale[rows], data=self.data.take(rows))
        return dataclasses.replace(self, **taken)


def least_squares_problem(history, model=None):
    """The weighted least-squares problem that ``fit`` solves for ``model``, with its start.

    The problem is the fit's forward model and data at its first weights: each group of
    measurements (rates, attitudes) over its noise, the given one or the start's local fits'
    estimate, on RK4 blocks fine enough for that noise. ``fit`` itself then reweighs by the
    residuals' noise, refines the step, leaves local minima by multiple shooting and applies
    Huber's loss by reweighting; the problem's loss is the plain squared one.

    Arguments:
        history: a ``History``.
        model: a ``PrincipalModel`` or ``TensorModel``; ``default_model(history)`` by default.

    Returns:
        A ``LeastSquaresProblem``.

    Raises:
        TypeError: for a history or model of another type.
        ValueError: for a model the history cannot feed (as ``fit``), or a principal model
            with attitudes but no ``sigma_attitude`` (the problem weighs them by it).

    >>> import numpy as np, attjax as aj
    >>> from scipy.optimize import least_squares
    >>> s0 = aj.QuaternionState(np.array([0.0246, 0.01, 0.003]), np.array([0.0, 0, 0, 1]))
    >>> t = np.arange(500.0)
    >>> omega = aj.exact(s0, aj.Inertia(1.0, 0.95, 0.26), t).omega
    >>> problem = aj.least_squares_problem(aj.History(t, omega=omega, sigma=1e-5))
    >>> solution = least_squares(lambda x: np.asarray(problem.residuals(x[None]))[0], problem.start[0],
    ...                          jac=lambda x: np.asarray(problem.jacobian(x[None]))[0], method="lm")
    >>> [round(float(r), 6) for r in problem.estimates(solution.x[None])["ratios"][0]]
    [0.95, 0.26]
    """
    if not isinstance(history, History):
        raise TypeError(f"least_squares_problem takes a History, got {type(history).__name__}")
    model = default_model(history) if model is None else model
    if isinstance(model, TensorModel):
        return _tensor_problem(history, model)
    if isinstance(model, PrincipalModel):
        return _principal_problem(history, model)
    raise TypeError(f"model must be a PrincipalModel or a TensorModel, got {model!r}")


def _tensor_problem(history, model):
    kwargs, _ = tensor_arguments(history, model, pad_bodies=False)
    t, omega = kwargs.pop("t"), kwargs.pop("omega")
    sigma, sigma_attitude = kwargs.pop("sigma"), kwargs.pop("sigma_attitude")
    start = tensor_start(t, omega, **kwargs)
    sigmas, _, accuracy = first_noise(start, t, sigma, sigma_attitude)
    span = t[-1] - t[0]
    step = min(model_step(start.seen, span, accuracy), span)
    weights = np.ones(start.robust.shape) / sigmas[..., None, None]
    forward, data = model_and_data(start, t, omega, step, weights, kwargs["torque_model"], pad=False)
    layout = forward.layout
    vector_names = {name: tuple(f"{name}_{axis}" for axis in "xyz") for name in forward.extras}
    names = layout.labels(log_trace=("log_trace",), log_diagonal=("log_L11", "log_L22"),
                          off_diagonal=("L10", "L20", "L21"), omega0=RATE_NAMES, **vector_names)  # fmt: skip
    return LeastSquaresProblem(start.theta, start.scale, names, forward, data)


def _principal_problem(history, model):
    check_principal_history(history)
    sigma, sigma_attitude, attitude = history.sigma, history.sigma_attitude, history.has_attitudes
    if attitude and sigma_attitude is None:
        raise ValueError(
            "a principal problem with attitudes weighs them by the History's sigma_attitude: give it"
        )
    start = principal_start(history, model)
    B = len(start.theta)
    forward, clock = model_and_clock(history.t, start.substeps, model.propagator)
    forward = dataclasses.replace(forward, attitude=attitude)
    rate_sigma = start.noise if sigma is None else np.broadcast_to(np.asarray(sigma, float), (B,))
    attitude_sigma = np.broadcast_to(np.asarray(1.0 if not attitude else sigma_attitude, float), (B,))
    weights = (jnp.asarray(1 / rate_sigma), jnp.asarray(1 / attitude_sigma))
    samples = (jnp.asarray(x) for x in (start.q_ref, start.omega, start.q))
    data = principal_data(*samples, weights, clock, attitude)
    layout = start.layout
    # u = (log(s_x / s_z), log(s_y / s_z)) of the mass's second moments (see the fit's notes)
    names = layout.labels(u=("u_1", "u_2"), omega0=RATE_NAMES, delta=DELTA_NAMES)
    return LeastSquaresProblem(start.theta, start.scale, names, forward, data)
