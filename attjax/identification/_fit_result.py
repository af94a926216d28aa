"""What an inertia fit returns (``InertiaFit``), and why a fit is degenerate, in words."""

import dataclasses

import numpy as np

from ..dynamics._inertia import Inertia
from ..dynamics._invariants import polhode_period
from ..typing import FitFlags, FitMatrices, FitVectors, PerFit, SampleFlags

RATIO_NAMES = ("Iy/Ix", "Iz/Ix")
AXES = "xyz"
RATE_NAMES = ("omega0_x", "omega0_y", "omega0_z")  # not p0, q0, r0: q0 is the initial quaternion
DELTA_NAMES = ("delta_x", "delta_y", "delta_z")  # the rotation of q0 from the first attitude


@dataclasses.dataclass(frozen=True, eq=False)
class InertiaFit:
    """The result of ``fit``; leading axes are the batch of histories (none for one).

    Every field is a numpy array (``message`` a string, or an array of them). An
    unidentifiable parameter has infinite variance.

    Attributes:
        ratios: ``(..., 2)``, ``(Iy/Ix, Iz/Ix)`` (of the principal moments, for a tensor).
        omega0: ``(..., 3)``, the true rates at ``t[0]``, rad/s.
        q0: ``(..., 4)``, the attitude at ``t[0]`` when attitudes were fitted, else None.
        covariance: ``(..., P, P)`` over ``parameters``, in units of the noise ``sigma``.
        standard_errors: ``(..., P)``, the square roots of its diagonal.
        parameters: the names of the ``P`` parameters: the ratios, ``omega0_x, omega0_y,
            omega0_z``, with attitudes the rotation ``delta`` of ``q0``; for a tensor also
            ``xx, ..., yz`` and the bias and other vectors, all derived from the fitted ones by
            linear propagation (so that ``covariance`` is singular).
        sigma, sigma_attitude: the noise levels that scale it (given, or the residuals' own).
        residual_rms, attitude_rms: the rates' (rad/s) and the attitudes' (rad) residuals.
        iterations: the solver's iterations.
        converged: whether the fit explains the data (residuals within twice the noise the
            data show by themselves) and the solver converged.
        identifiable: ``(..., 2)``, per ratio: a finite standard error below
            ``max_relative_error`` of it.
        degenerate, message: whether the data leave the inertia undetermined, and why.
        recovered: whether the first fit stopped in a local minimum and multiple shooting
            found the answer.
        tensor, tensor_covariance: a tensor fit's ``(..., 3, 3)`` tensor in the gyro frame (at
            unit trace unless ``scale_observable``), and ``(..., 6, 6)`` over
            ``(xx, yy, zz, xy, xz, yz)``.
        principal_moments, principal_moment_errors: ``(..., 3)``.
        principal_axes, principal_axis_errors: the quaternion from the gyro frame to the
            principal frame (as ``principal_axes`` gives it), and the angles about the
            principal axes, rad.
        scale_observable: whether a wheel or a known torque fixed the tensor's scale.
        gyro_bias, gyro_bias_errors: ``(..., 3)``, rad/s.
        disturbance_torque, disturbance_torque_errors: ``(..., 3)``, N m, body frame (at the
            unit-trace tensor's scale unless ``scale_observable``), with ``disturbance=True``.
        gyro_scale_factors, gyro_scale_factor_errors: ``(..., 3)``, with ``scale_factors=True``.
        residual_dipole, residual_dipole_errors: ``(..., 3)``, A m^2, body frame (per unit
            trace of the tensor, A m^2 per kg m^2, unless ``scale_observable``), with a
            ``dipole_field``.
        outliers: ``(..., n_t)``, with Huber's loss: the samples whose residual (on any axis)
            exceeds 4.5 standard deviations of the noise.

    Its properties ``ratio_errors``, ``ratio_covariance`` and ``inertia`` (an ``Inertia`` with
    ``Ix = 1``) read the ratios' part.

    >>> import jax.numpy as jnp, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0, 0, 1]))
    >>> t = jnp.arange(1000.0)
    >>> result = aj.fit(aj.History(t, omega=aj.exact(s0, aj.Inertia(1.0, 0.95, 0.26), t).omega))
    >>> result.parameters[:2], result.covariance.shape
    (('Iy/Ix', 'Iz/Ix'), (5, 5))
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
    residual_dipole: FitVectors | None = None
    residual_dipole_errors: FitVectors | None = None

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
