"""``History``: what a fit is given, measured samples of one or several spacecraft, validated once.

The CSV reader (``read_history``) and the AEM segments (``AemSegment.history``) return one.
"""

import dataclasses

import numpy as np

from ..base._checks import check_finite, check_increasing, first_bad
from ..dynamics._quaternion import check_unit_quaternions
from ..typing import Samples3, Samples4, SampleTimes

MIN_SAMPLES = 3
_SAMPLES = {"rotor_momentum": ("t_h", "h", "momenta"), "torque": ("t_tau", "tau", "torques")}


@dataclasses.dataclass(frozen=True)
class History:
    """Measured samples of a spin history: rates and/or attitudes at increasing times, with the
    known inputs (wheel momentum, torque) and the measurement noise, validated once.

    Arguments:
        t: sample times ``(n_t,)``, s, increasing at any spacing (gaps included).
        omega: body rates ``(n_t, 3)``, rad/s (a gyro), or ``(n, n_t, 3)`` for ``n``
            spacecraft sampled at the same times; ``None`` for attitudes alone.
        q: attitude quaternions of the same samples (scalar last, inertial to body: a star
            tracker), ``(n_t, 4)`` or ``(n, n_t, 4)``; or ``None``.
        rotor_momentum: the wheels' momentum in body axes as samples ``(t_h, h)`` of their own
            times ``(n_h,)`` and momenta ``(n_h, 3)`` (or ``(n, n_h, 3)``), N m s; interpolated
            by a not-a-knot cubic spline. Or ``None``.
        torque: a known body torque, samples ``(t_tau, tau)`` the same way, N m. Or ``None``.
        sigma: the gyro's noise, rad/s, a scalar or one per spacecraft; ``None``: estimated
            from the residuals.
        sigma_attitude: the attitude noise, rad, the same way.

    Raises:
        ValueError: naming the value, for times that are not 1-D, finite and increasing, fewer
            than 3 samples, rates or attitudes of another shape than the times', non-finite
            values, quaternions that are not unit, noises that are not positive, and input
            samples of the wrong shape or times.

    >>> import numpy as np, attjax as aj
    >>> t = np.arange(10.0)
    >>> h = aj.History(t, omega=np.zeros((10, 3)) + [0.1, 0.0, 0.0], sigma=1e-5)
    >>> h.n_bodies, h.n_samples, h.single
    (1, 10, True)
    """

    t: SampleTimes
    omega: Samples3 | None = None
    q: Samples4 | None = None
    rotor_momentum: tuple | None = None
    torque: tuple | None = None
    sigma: float | np.ndarray | None = None
    sigma_attitude: float | np.ndarray | None = None

    def __post_init__(self):
        t = np.asarray(self.t, float)
        if t.ndim != 1:
            raise ValueError(f"t must be a 1-D array of times, got shape {t.shape}")
        if len(t) < MIN_SAMPLES:
            raise ValueError(f"t has {len(t)} samples; a fit needs at least {MIN_SAMPLES}")
        check_finite("t", t)
        check_increasing("t", "t", t)
        if self.omega is None and self.q is None:
            raise ValueError("a History needs rates (omega), attitudes (q) or both")
        omega = q = None
        if self.omega is not None:
            omega = np.asarray(self.omega, float)
            if omega.ndim not in (2, 3) or omega.shape[-2:] != (len(t), 3):
                raise ValueError(
                    f"omega must have shape ({len(t)}, 3) or (n, {len(t)}, 3), got {omega.shape}"
                )
            check_finite("omega", omega)
        if self.q is not None:
            q = np.asarray(self.q, float)
            shape = omega.shape[:-1] + (4,) if omega is not None else None
            if shape is None and (q.ndim not in (2, 3) or q.shape[-2:] != (len(t), 4)):
                raise ValueError(f"q must have shape ({len(t)}, 4) or (n, {len(t)}, 4), got {q.shape}")
            if shape is not None and q.shape != shape:
                raise ValueError(f"q must have shape {shape}, like omega's, got {q.shape}")
            check_finite("q", q)
            check_unit_quaternions("q", q)
        n_bodies = _n_bodies(omega if omega is not None else q)
        noises = {}
        for name in ("sigma", "sigma_attitude"):
            value = getattr(self, name)
            if value is not None:
                value = np.asarray(value, float)
                check_finite(name, value)
                if (value <= 0).any():
                    raise ValueError(f"{name} must be positive, got {value[first_bad(value <= 0)]}")
                if value.ndim > 1 or (value.ndim == 1 and len(value) != n_bodies):
                    raise ValueError(
                        f"{name} must be a scalar or one per spacecraft ({n_bodies},), got {value.shape}"
                    )
            noises[name] = value
        if noises["sigma"] is not None and omega is None:
            raise ValueError(
                "sigma is the gyro's noise and needs measured rates (omega); this history has attitudes only"
            )
        if noises["sigma_attitude"] is not None and q is None:
            raise ValueError("sigma_attitude needs measured attitudes (q)")
        inputs = {name: _input_samples(name, getattr(self, name), n_bodies) for name in _SAMPLES}
        fields = dict(t=t, omega=omega, q=q, **noises, **inputs)
        for name, value in fields.items():
            object.__setattr__(self, name, value)

    @property
    def single(self):
        """Whether the history is one spacecraft's, given without a leading axis."""
        return (self.omega if self.omega is not None else self.q).ndim == 2

    @property
    def n_bodies(self):
        """The number of spacecraft."""
        return _n_bodies(self.omega if self.omega is not None else self.q)

    @property
    def n_samples(self):
        """The number of samples ``n_t``."""
        return len(self.t)

    @property
    def has_rates(self):
        return self.omega is not None

    @property
    def has_attitudes(self):
        return self.q is not None


def _n_bodies(samples):
    """The spacecraft of samples ``(n_t, k)`` (one) or ``(n, n_t, k)``."""
    return 1 if samples.ndim == 2 else len(samples)


def _input_samples(name, samples, n_bodies):
    """Validated samples of a known input ``(t_k (n_k,), y (n_k, 3) or (B, n_k, 3))``, or ``None``."""
    if samples is None:
        return None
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
