"""``fit``: the inertia of spacecraft from their measured spin ``History``, by a model and a
solver given as objects; and ``fit_inertia``, its flag-driven predecessor, deprecated."""

import warnings

from ..typing import Samples3, Samples4, SampleTimes
from ._fit_result import InertiaFit
from ._history import History
from ._identify import fit_principal, fit_tensor_model
from ._models import Adam, Huber, LevenbergMarquardt, PrincipalModel, TensorModel

_MODELS = (PrincipalModel, TensorModel)
_SOLVERS = (LevenbergMarquardt, Adam)


def default_model(history):
    """The model ``fit`` uses when given none.

    Arguments:
        history: a ``History``.

    Returns:
        ``TensorModel()`` for a history with wheel momentum, a known torque or attitudes alone
        (which the principal model cannot explain), else ``PrincipalModel()``.

    >>> import numpy as np, attjax as aj
    >>> t = np.arange(10.0)
    >>> type(default_model(aj.History(t, q=np.tile([0.0, 0, 0, 1], (10, 1))))).__name__
    'TensorModel'
    >>> type(default_model(aj.History(t, omega=np.ones((10, 3))))).__name__
    'PrincipalModel'
    """
    inputs = history.rotor_momentum is not None or history.torque is not None
    return TensorModel() if inputs or not history.has_rates else PrincipalModel()


def fit(history: History, model=None, solver=None, *, max_relative_error: float = 0.1) -> InertiaFit:
    """Fit the inertia of one or several spacecraft to their measured spin ``history``.

    Every spacecraft of the history is its own problem; they are fitted together, batched.
    The start needs no initial guess. The covariance is the inverse Fisher information
    (Gauss-Newton) at the optimum, in units of the given or estimated noise. The fit computes
    in the default float precision (float64 with ``jax_enable_x64``).

    Arguments:
        history: a ``History`` (rates and/or attitudes, known inputs, noise).
        model: ``PrincipalModel(...)`` (the ratios ``Iy/Ix``, ``Iz/Ix`` of a body whose gyro
            frame is principal) or ``TensorModel(...)`` (the whole tensor in the gyro frame,
            with a gyro bias, scale factors, a disturbance torque, Huber's loss, a torque
            model). By default ``default_model(history)``.
        solver: ``LevenbergMarquardt(...)`` (the default) or, for the principal model, ``Adam(...)``.
        max_relative_error: a ratio is ``identifiable`` when its standard error is finite and
            below this fraction of it (and, for a tensor, a principal axis when its angle error
            is below this many radians); otherwise the fit is ``degenerate`` and its
            ``message`` says why.

    Returns:
        An ``InertiaFit``: the estimates, their standard errors and covariance, the noise, the
        residuals, whether each fit converged, is identifiable or degenerate, and why.

    Raises:
        TypeError: for a history, model or solver of another type.
        ValueError: for a model the history cannot feed (the principal model with attitudes
            alone or with known inputs; a torque model without attitudes; a gyro bias or scale
            factors without rates), too few samples for the tensor fit's start, or Adam for
            the tensor model.

    >>> import jax.numpy as jnp, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0, 0, 1]))
    >>> t = jnp.arange(1000.0)
    >>> data = aj.exact(s0, aj.Inertia(1.0, 0.95, 0.26), t)
    >>> result = aj.fit(aj.History(t, omega=data.omega))
    >>> [round(float(x), 9) for x in result.ratios], bool(result.converged), bool(result.degenerate)
    ([0.95, 0.26], True, False)
    """
    if not isinstance(history, History):
        raise TypeError(
            f"fit takes a History (attjax.History(t, omega=..., q=...)), got {type(history).__name__}"
        )
    model = default_model(history) if model is None else model
    solver = LevenbergMarquardt() if solver is None else solver
    if not isinstance(model, _MODELS):
        raise TypeError(f"model must be a PrincipalModel or a TensorModel, got {model!r}")
    if not isinstance(solver, _SOLVERS):
        raise TypeError(f"solver must be LevenbergMarquardt or Adam, got {solver!r}")
    if isinstance(model, TensorModel):
        return fit_tensor_model(history, model, solver, max_relative_error)
    check_principal_history(history)
    return fit_principal(history, model, solver, max_relative_error)


def check_principal_history(history):
    """``ValueError`` for a history the principal model cannot explain."""
    if not history.has_rates:
        raise ValueError(
            "the principal model needs measured rates (omega); fits from attitudes alone take TensorModel()"
        )
    for name in ("rotor_momentum", "torque"):
        if getattr(history, name) is not None:
            raise ValueError(
                f"the history's {name} needs TensorModel(): the principal model is a free, rotor-free body"
            )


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
    """Deprecated: ``fit(History(t, omega_obs, q_obs, ...), model=..., solver=...)``, the same fit
    bit for bit.

    Arguments:
        t, omega_obs, q_obs, sigma, sigma_attitude, rotor_momentum, torque: become the
            ``History``.
        tensor: ``True`` chose ``TensorModel(gyro_bias, gyro_scale_factors, disturbance_torque,
            Huber() if loss == "huber", torque_model)``, else ``PrincipalModel(ratios_guess,
            model, substeps)``.
        method: ``"lm"`` chose ``LevenbergMarquardt(max_iterations)``, ``"adam"``
            ``Adam(adam_steps, learning_rate)``.
        max_relative_error: as in ``fit``.

    Returns:
        ``fit``'s ``InertiaFit``, with a ``DeprecationWarning``.

    Raises:
        ValueError: for an option of one pipeline given to the other, as before.

    >>> import warnings, jax.numpy as jnp, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0, 0, 1]))
    >>> t = jnp.arange(1000.0)
    >>> omega = aj.exact(s0, aj.Inertia(1.0, 0.95, 0.26), t).omega
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     old = aj.fit_inertia(t, omega)
    >>> caught[0].category.__name__, bool((old.ratios == aj.fit(aj.History(t, omega=omega)).ratios).all())
    ('DeprecationWarning', True)
    """
    warnings.warn(
        "fit_inertia is deprecated: use attjax.fit(attjax.History(t, omega, q, ...), "
        "model=PrincipalModel(...) or TensorModel(...), solver=LevenbergMarquardt(...))",
        DeprecationWarning,
        stacklevel=2,
    )
    if loss not in ("squared", "huber"):
        raise ValueError(f"loss must be 'squared' or 'huber', got {loss!r}")
    if method not in ("lm", "adam"):
        raise ValueError(f"method must be 'lm' or 'adam', got {method!r}")
    if model not in ("rk4", "exact"):
        raise ValueError(f"model must be 'rk4' or 'exact', got {model!r}")
    tensor_only = {"rotor_momentum": rotor_momentum, "gyro_bias": gyro_bias, "torque": torque,
                   "disturbance_torque": disturbance_torque or None,
                   "loss='huber'": None if loss == "squared" else loss,
                   "gyro_scale_factors": gyro_scale_factors or None,
                   "torque_model": torque_model}  # fmt: skip
    principal_only = {"substeps": substeps, "ratios_guess": ratios_guess,
                      "method='adam'": None if method == "lm" else method,
                      "model='exact'": None if model == "rk4" else model}  # fmt: skip
    if tensor:
        given = [name for name, value in principal_only.items() if value is not None]
        if given:
            raise ValueError(f"the tensor fit does not take {', '.join(given)} (an RK4 model, LM)")
        chosen = TensorModel(gyro_bias, bool(gyro_scale_factors), bool(disturbance_torque),
                             Huber() if loss == "huber" else None, torque_model)  # fmt: skip
    else:
        given = [name for name, value in tensor_only.items() if value is not None]
        if given:
            raise ValueError(f"{given[0]} needs the tensor fit (tensor=True)")
        if omega_obs is None:
            raise ValueError("omega_obs is missing: fits from attitudes alone take tensor=True and q_obs")
        chosen = PrincipalModel(ratios_guess, model, substeps)
    solver = LevenbergMarquardt(max_iterations) if method == "lm" else Adam(adam_steps, learning_rate)
    history = History(t, omega_obs, q_obs, rotor_momentum, torque, sigma, sigma_attitude)
    return fit(history, chosen, solver, max_relative_error=max_relative_error)
