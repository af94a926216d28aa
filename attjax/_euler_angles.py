"""ZXZ Euler angles + angular velocity representation (seed eqs. 1-2, eq. 2 corrected).

The kinematics divide by ``sin(theta)``: the representation is singular when the body
z-axis lies along the inertial Z-axis. ``propagate`` therefore *flags* it: a step is
singular when ``dt * |phi'|`` exceeds ``MAX_STEP_ANGLE`` (the angle rates diverge as
``sin(theta) -> 0``, and RK4 no longer resolves the motion), or when the rates are not
finite. An initial state that is already singular raises ``ValueError``; a body that
becomes singular during propagation gets NaN from the first saved sample after the
singular step onwards, and an ``EulerSingularityWarning`` names it. Use a
``QuaternionState`` for such motions.
"""

import warnings
from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from ._checks import first_bad, where_text
from ._inertia import euler_coefficients, euler_equations
from ._pytree import pytree_dataclass
from ._quaternion import QuaternionState
from ._rotations import matrix_to_zxz, quaternion_to_matrix, zxz_to_matrix, zxz_to_quaternion
from ._state import (
    Representation,
    State,
    attitude_matrix,
    body_rates,
    evaluate_rhs,
    register,
    unchecked,
    validate_fields,
)

MAX_STEP_ANGLE = 0.05  # rad per step; measured: at 0.05 the error before the flag is RK4's usual one


class EulerSingularityWarning(RuntimeWarning):
    """A ZXZ propagation passed too close to ``sin(theta) = 0``; see ``EulerState``."""


@pytree_dataclass
class EulerState(State):
    """Body rates and ZXZ Euler angles of a rigid body (or an ensemble).

    ``omega``: shape ``(*batch, 3)``, body angular velocity ``(p, q, r)`` in rad/s.
    ``angles``: shape ``(*batch, 3)``, ``(phi, theta, psi)`` in rad (precession,
    nutation, spin), with ``A = R3(psi) R1(theta) R3(phi)``. Propagated angles are
    continuous (not wrapped to ``(-pi, pi]``).

    The representation is singular at ``sin(theta) = 0``; see the module notes for how
    ``propagate`` flags it.

    >>> EulerState(omega=[0.0, 0.01, 0.02], angles=[0.1, 0.7, 0.0]).batch_shape
    ()
    """

    omega: object
    angles: object
    component_sizes: ClassVar = {"omega": 3, "angles": 3}


def _precession_rate(omega, angles):
    p, q, _ = omega
    _, theta, psi = angles
    return (p * jnp.sin(psi) + q * jnp.cos(psi)) / jnp.sin(theta)


def _derivative(state, coefficients):
    p, q, r = state.omega
    _, theta, psi = state.angles
    phi_dot = _precession_rate(state.omega, state.angles)
    return unchecked(
        EulerState,
        omega=euler_equations(state.omega, coefficients),
        angles=(phi_dot, p * jnp.cos(psi) - q * jnp.sin(psi), r - phi_dot * jnp.cos(theta)),
    )


def _singular(state, coefficients, dt):
    return ~(jnp.abs(_precession_rate(state.omega, state.angles)) * dt <= MAX_STEP_ANGLE)


def _check(state, dt):
    validate_fields(state)
    omega, angles = (np.moveaxis(np.asarray(x, dtype=float), -1, 0) for x in (state.omega, state.angles))
    with np.errstate(divide="ignore", invalid="ignore"):
        step = np.abs((omega[0] * np.sin(angles[2]) + omega[1] * np.cos(angles[2])) / np.sin(angles[1])) * dt
    bad = ~(step <= MAX_STEP_ANGLE)
    if bad.any():
        i = first_bad(bad)
        raise ValueError(
            f"EulerState is at the ZXZ singularity: theta={angles[1][i]} (sin(theta)="
            f"{np.sin(angles[1][i]):.3g}) turns phi by dt*|phi'|={step[i]:.3g} rad per step, more "
            f"than {MAX_STEP_ANGLE}{where_text(i)}; propagate a QuaternionState instead"
        )


register(
    EulerState,
    Representation(
        coefficients=euler_coefficients,
        derivative=_derivative,
        check=lambda state, dt: _check(state, dt) if np.ndim(dt) == 0 else None,
        singular=_singular,
    ),
)


def euler_rhs(state, inertia):
    """Time derivative ``(omega', angles')`` of an ``EulerState`` (seed eqs. 1-2, corrected).

    Pure and written per body; leading batch axes broadcast with ``inertia``.

    >>> from attjax import Inertia
    >>> d = euler_rhs(EulerState([0.0, 0.0, 0.3], [0.0, 1.0, 0.0]), Inertia(1.0, 1.0, 1.5))
    >>> [round(x, 12) for x in d.angles.tolist()]
    [0.0, 0.0, 0.3]
    """
    return evaluate_rhs(state, inertia)


def warn_singular(flags, times):
    """Warn about bodies flagged singular during propagation (concrete flags only)."""
    flags = np.asarray(flags)
    if flags.any():
        i = first_bad(flags.any(axis=-1))
        first = float(times[np.argmax(flags[i])])
        warnings.warn(
            f"{int(flags.any(axis=-1).sum())} of {flags[..., 0].size} bodies passed the ZXZ "
            f"singularity sin(theta) ~ 0 (dt*|phi'| > {MAX_STEP_ANGLE} rad); their states are NaN "
            f"from the first flagged sample on (first body{where_text(i)}, at t = {first}). "
            "Propagate a QuaternionState instead.",
            EulerSingularityWarning,
            stacklevel=3,
        )


def to_euler(state):
    """``EulerState`` of a ``QuaternionState`` (same rates, ZXZ angles of the same attitude)."""
    return EulerState(state.omega, matrix_to_zxz(quaternion_to_matrix(state.q)))


def to_quaternion(state):
    """``QuaternionState`` of an ``EulerState`` (same rates, quaternion with ``q4 >= 0``)."""
    return QuaternionState(state.omega, zxz_to_quaternion(state.angles))


@attitude_matrix.register
def _(state: EulerState):
    return zxz_to_matrix(state.angles)


@body_rates.register
def _(state: EulerState, inertia=None):
    return state.omega
