"""What a fit estimates (``PrincipalModel``, ``TensorModel``, with ``Huber``'s loss) and how
(``LevenbergMarquardt``, ``Adam``): frozen option objects, validated when built."""

import dataclasses

import numpy as np

from ..base._checks import check_finite
from ..base._pytree import batch_shape_of
from ..dynamics._magnetic import MagneticDipole
from ..dynamics._torques import as_torque
from ..solvers._integrate import positive_int

HUBER = 1.345  # Huber's threshold, in noise standard deviations: 95% efficiency on Gaussian noise


@dataclasses.dataclass(frozen=True)
class Huber:
    """Huber's loss: squared within ``threshold`` noise standard deviations, linear beyond
    (iteratively reweighted least squares, the noise from the inliers). The fit then reports
    its ``outliers``, the samples beyond 4.5 standard deviations.

    Arguments:
        threshold: in noise standard deviations; the default has 95% efficiency on Gaussian noise.

    >>> import attjax as aj
    >>> aj.Huber().threshold
    1.345
    """

    threshold: float = HUBER

    def __post_init__(self):
        value = float(self.threshold)
        if not np.isfinite(value) or value <= 0:
            raise ValueError(
                f"Huber's threshold must be a positive number of standard deviations, got {value}"
            )
        object.__setattr__(self, "threshold", value)


@dataclasses.dataclass(frozen=True)
class PrincipalModel:
    """The principal-axes model: the ratios ``(Iy/Ix, Iz/Ix)``, the initial rates and, with
    attitudes, the initial attitude, of torque-free bodies whose gyro frame is their principal
    frame. Only the ratios are identifiable: scaling the inertia changes nothing observable.

    Arguments:
        ratios_guess: ``(Iy/Ix, Iz/Ix)`` to start from (or one per spacecraft); by default the
            start is found from the data (Euler's equations on locally fitted, differentiated
            rates), and needs no guess.
        propagator: ``"rk4"`` (RK4 steps between the samples) or ``"exact"`` (the exact,
            elliptic solution at the sample times).
        substeps: RK4 steps per median sample spacing; by default enough for the model's error
            to stay under 1% of the noise.

    Raises:
        ValueError: for a guess that is not a physical body, an unknown propagator or a
            ``substeps`` that is not a positive integer.

    >>> import attjax as aj
    >>> aj.PrincipalModel(propagator="exact").propagator
    'exact'
    """

    ratios_guess: tuple | np.ndarray | None = None
    propagator: str = "rk4"
    substeps: int | None = None

    def __post_init__(self):
        if self.propagator not in ("rk4", "exact"):
            raise ValueError(f"propagator must be 'rk4' or 'exact', got {self.propagator!r}")
        if self.substeps is not None:
            object.__setattr__(self, "substeps", positive_int("substeps", self.substeps))
        if self.ratios_guess is not None:
            guess = np.asarray(self.ratios_guess, float)
            if guess.shape[-1:] != (2,) or guess.ndim > 2:
                raise ValueError(f"ratios_guess must be (Iy/Ix, Iz/Ix) or (n, 2), got shape {guess.shape}")
            check_finite("ratios_guess", guess)
            y, z = guess[..., 0], guess[..., 1]
            bad = ~((guess > 0).all(-1) & (y <= 1 + z) & (z <= 1 + y) & (1 <= y + z))
            if bad.any():
                where = "" if guess.ndim == 1 else f" (spacecraft {int(np.argmax(bad))})"
                raise ValueError(f"ratios_guess {guess[bad][0].tolist()} is not a physical body{where}")
            object.__setattr__(self, "ratios_guess", guess)


@dataclasses.dataclass(frozen=True)
class TensorModel:
    """The whole inertia tensor in the gyro (body) frame, the initial rates and, with attitudes,
    the initial attitude; with neither wheel momentum nor a known torque in the history (nor a
    torque model that is not zero at ``J = 0``), the tensor's scale is unobservable and it is
    fitted at unit trace.

    Arguments:
        gyro_bias: estimate a constant gyro bias; by default, when the history has rates.
        scale_factors: estimate the gyro's scale factors ``s`` (measured rates
            ``(1 + s) omega + bias``, per axis).
        disturbance: estimate an unknown constant body torque too.
        loss: ``None`` (least squares) or ``Huber(...)``.
        torque_model: a torque of the attitude acting on every body of the history, e.g.
            ``GravityGradient(CircularOrbit(...))`` on the history's absolute times (needs
            attitudes). Gravity gradient scales with the tensor, so by itself it leaves the
            scale unobservable.
        dipole_field: estimate a residual magnetic dipole ``m`` fixed in the body too, with the
            torque ``m x B_body`` in this field model (``IGRF``, ``DipoleField``, or a
            ``field(t, r)`` of your own) along ``orbit``, on the history's times in seconds
            from the field's epoch (needs attitudes: the torque turns with them). The torque
            is linear in ``m`` as Euler's equations are in the tensor, so without a wheel or a
            known torque only ``m / tr(J)`` is seen: the fit reports the dipole at the
            unit-trace tensor's scale, A m^2 per kg m^2 (``scale_observable`` False).
        orbit: the orbit along which ``dipole_field`` is sampled (its ``position(t)``).

    Raises:
        ValueError: for a loss that is not ``None`` or ``Huber``, or a torque model or an orbit
            with a batch of its own (one model serves all bodies of a fit).
        TypeError: for a ``dipole_field`` that is not a field model, or one without ``orbit``
            (or an ``orbit`` without a ``dipole_field``).

    >>> import attjax as aj
    >>> aj.TensorModel(disturbance=True, loss=aj.Huber()).loss.threshold
    1.345
    >>> orbit = aj.KeplerOrbit(6.9e6, 0.001, 1.7, 0.3, 0.2, 0.0)
    >>> model = aj.TensorModel(dipole_field=aj.DipoleField("2025-01-01"), orbit=orbit)
    >>> type(model.residual_dipole).__name__
    'MagneticDipole'
    """

    gyro_bias: bool | None = None
    scale_factors: bool = False
    disturbance: bool = False
    loss: Huber | None = None
    torque_model: object = None
    dipole_field: object = None
    orbit: object = None

    def __post_init__(self):
        if self.loss is not None and not isinstance(self.loss, Huber):
            raise ValueError(f"loss must be None (least squares) or Huber(...), got {self.loss!r}")
        if self.torque_model is not None:
            total = as_torque(self.torque_model)
            if total.batch_shape != ():
                raise ValueError(
                    f"torque_model must be one model for all bodies of the fit, got batch shape "
                    f"{total.batch_shape}: fit bodies on different orbits in separate calls"
                )
            object.__setattr__(self, "torque_model", total)
        if (self.dipole_field is None) != (self.orbit is None):
            given, missing = (
                ("orbit", "dipole_field") if self.dipole_field is None else ("dipole_field", "orbit")
            )
            raise TypeError(
                f"TensorModel's {given} needs its {missing}: a residual dipole is fitted with "
                "TensorModel(dipole_field=field, orbit=orbit)"
            )
        if self.dipole_field is not None:
            batch = batch_shape_of(self.residual_dipole)
            if batch != ():
                raise ValueError(
                    f"TensorModel's orbit must be one orbit for all bodies of the fit, got batch shape "
                    f"{batch}: fit bodies on different orbits in separate calls"
                )

    @property
    def residual_dipole(self):
        """The fitted dipole's torque, a ``MagneticDipole`` in ``dipole_field`` along ``orbit`` at
        the fit's start (a zero moment), or ``None`` when no dipole is fitted."""
        if self.dipole_field is None:
            return None
        return MagneticDipole(self.dipole_field, self.orbit, np.zeros(3))


@dataclasses.dataclass(frozen=True)
class LevenbergMarquardt:
    """Levenberg-Marquardt with Marquardt's scaling, batched over the spacecraft, its Jacobian
    by forward-mode differentiation through the model, over a horizon that grows from a
    quarter of the rates' oscillation period to the whole history.

    Arguments:
        max_iterations: per horizon and per body.

    >>> import attjax as aj
    >>> aj.LevenbergMarquardt(max_iterations=50).max_iterations
    50
    """

    max_iterations: int = 100

    def __post_init__(self):
        object.__setattr__(self, "max_iterations", positive_int("max_iterations", self.max_iterations))


@dataclasses.dataclass(frozen=True)
class Adam:
    """optax's Adam on the same cost, with a cosine-decayed learning rate (the principal model only).

    Arguments:
        steps: per horizon.
        learning_rate: the initial learning rate, in units of the parameters' scales.

    >>> import attjax as aj
    >>> aj.Adam(steps=400).learning_rate
    0.001
    """

    steps: int = 3000
    learning_rate: float = 1e-3

    def __post_init__(self):
        object.__setattr__(self, "steps", positive_int("steps", self.steps))
        rate = float(self.learning_rate)
        if not np.isfinite(rate) or rate <= 0:
            raise ValueError(f"learning_rate must be positive, got {rate}")
        object.__setattr__(self, "learning_rate", rate)
