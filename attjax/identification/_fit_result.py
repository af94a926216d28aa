"""What an inertia fit returns (``InertiaFit``), and why a fit is degenerate, in words."""

import dataclasses

import numpy as np

from ..dynamics._inertia import Inertia
from ..dynamics._invariants import polhode_period
from ..typing import FitFlags, FitMatrices, FitVectors, PerFit, SampleFlags

RATIO_NAMES = ("Iy/Ix", "Iz/Ix")
AXES = "xyz"
RATE_NAMES = ("omega0_x", "omega0_y", "omega0_z")  # not p0, q0, r0: q0 is the initial quaternion


@dataclasses.dataclass(frozen=True, eq=False)
class InertiaFit:
    """Result of ``fit``; leading axes are the batch of histories (none for one).

    ``ratios`` ``(..., 2)``: ``(Iy/Ix, Iz/Ix)``; ``omega0`` ``(..., 3)``; ``q0`` ``(..., 4)`` or
    ``None``. ``covariance`` ``(..., P, P)`` over ``parameters`` (the ratios, the rates
    ``omega0_x, omega0_y, omega0_z`` and, with attitudes, the rotation ``delta`` of ``q0``),
    ``standard_errors`` its diagonal's square root; an unidentifiable parameter has infinite
    variance. ``sigma`` is the noise level that scales it (the one given, or the residuals'
    own). ``residual_rms`` (rates, rad/s) and ``attitude_rms`` (rad), ``iterations``,
    ``converged``, ``identifiable``
    ``(..., 2)`` per ratio, ``degenerate`` and ``message`` (why, when degenerate).
    ``recovered``: whether the first fit stopped in a local minimum (residuals significantly
    above the data's noise) and multiple shooting found the answer.

    A tensor fit (``fit(history, TensorModel(...))``) also gives the ``tensor`` ``(..., 3, 3)`` in
    the gyro frame (at unit trace unless ``scale_observable``) and ``tensor_covariance``
    ``(..., 6, 6)`` over ``(xx, yy, zz, xy, xz, yz)``; the ``principal_moments`` ``(..., 3)`` and
    ``principal_axes`` (the quaternion from the gyro frame to the principal frame, as
    ``principal_axes`` gives it) with their standard errors (``principal_axis_errors``: the
    angles, rad, about the principal axes); the ``gyro_bias`` ``(..., 3)`` with its errors, and
    with ``disturbance_torque=True`` the constant ``disturbance_torque`` ``(..., 3)`` (N m, body
    frame; at the unit-trace tensor's scale unless ``scale_observable``) with its errors, and
    with ``gyro_scale_factors=True`` the ``gyro_scale_factors`` ``(..., 3)`` with theirs. With
    ``loss="huber"``, ``outliers`` ``(..., n_t)`` marks the samples whose residual (on any
    axis) exceeds 4.5 standard deviations of the noise.
    Its ``ratios`` are those of the principal moments, ``omega0`` the true rates at ``t[0]``,
    and ``parameters`` are ``(Iy/Ix, Iz/Ix, xx, ..., yz, omega0_x, omega0_y, omega0_z[, bias_x, ...])``, all
    derived from the fitted ones by linear propagation (so ``covariance`` is singular).
    """

    ratios: FitVectors
    omega0: FitVectors
    q0: FitVectors | None
    covariance: FitMatrices
    standard_errors: FitVectors
    parameters: tuple
    sigma: PerFit | None
    sigma_attitude: PerFit | None
    residual_rms: PerFit | None
    attitude_rms: PerFit | None
    iterations: PerFit
    converged: PerFit
    identifiable: FitFlags
    degenerate: PerFit
    message: object
    tensor: FitMatrices | None = None
    tensor_covariance: FitMatrices | None = None
    principal_moments: FitVectors | None = None
    principal_moment_errors: FitVectors | None = None
    principal_axes: FitVectors | None = None
    principal_axis_errors: FitVectors | None = None
    scale_observable: PerFit | bool | None = None
    gyro_bias: FitVectors | None = None
    gyro_bias_errors: FitVectors | None = None
    disturbance_torque: FitVectors | None = None
    disturbance_torque_errors: FitVectors | None = None
    outliers: SampleFlags | None = None
    gyro_scale_factors: FitVectors | None = None
    gyro_scale_factor_errors: FitVectors | None = None
    recovered: PerFit | None = None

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


def fitted_period(ratios, omega0, fallback):
    """The exact period of the fitted body's rates (``fallback`` where it is not defined)."""
    with np.errstate(all="ignore"):
        try:
            period = polhode_period(Inertia(1.0, *ratios), omega0)
        except (ValueError, ZeroDivisionError, FloatingPointError):
            return fallback
    return period if np.isfinite(period) and period > 0 else fallback


def explain_degeneracy(omega, sigma, identifiable, relative_errors, period, t):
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
    worst = np.max(np.where(identifiable, 0, np.where(np.isnan(relative_errors), np.inf, relative_errors)))
    verb = "are" if " and " in lost else "is"
    if constant or not np.isfinite(period) or span < 2 * period:
        cover = f"{span / period:.2g} of the fitted period" if np.isfinite(period) else "no oscillation"
        cover += "; the rates do not change beyond the noise" if constant else ""
        return (
            f"too short a history: {len(t)} samples over {span:g} s ({cover}), so {lost} {verb} not "
            f"determined (relative standard error {worst:.2g})"
        )
    return f"{lost} not identifiable from these data (relative standard error {worst:.2g})"
