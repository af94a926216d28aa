"""ZXZ Euler angles + angular velocity representation (seed eqs. 1-2, eq. 2 corrected).

The kinematics divide by ``sin(theta)``: the representation is singular when the body
z-axis lies along the inertial Z-axis. ``propagate`` therefore *flags* it. With ``w`` the
larger of ``|phi'|`` at the start of a step and ``|delta phi| / dt`` over it, a step is
singular when ``w`` is both fast for the step, ``dt * w > MAX_STEP_ANGLE``, and amplified
by the singularity, ``w > SINGULAR_AMPLIFICATION * |omega|`` (possible only where
``|sin(theta)| < 1/2``), or when the angles are not finite. (RK4's local error on ZXZ angles
grows like ``(dt |phi'|)^5`` against ``(dt |omega|)^5`` for quaternions: an amplification
of 2 is 32 times the error.) Away from the singularity a coarse step is the user's choice
and is not flagged. An initial state that is already singular raises ``ValueError``; a body that
becomes singular during propagation gets NaN from the first saved sample after the
singular step onwards, and an ``EulerSingularityWarning`` names it. Use a
``QuaternionState`` for such motions.
"""

import warnings
from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from ..base._checks import first_bad, where_text
from ..base._pytree import pytree_dataclass
from ..typing import Vector3
from ._quaternion import QuaternionState
from ._rotations import components, matrix_to_zxz, quaternion_to_matrix, zxz_to_matrix, zxz_to_quaternion
from ._state import (
    Representation,
    State,
    attitude_matrix,
    register,
    to_andoyer,
    to_euler,
    to_quaternion,
    unchecked,
    validate_fields,
)
from ._vector_field import EulerTerms, as_dynamics, evaluate_rhs

MAX_STEP_ANGLE = 0.05
"""A ZXZ step is singular when ``dt * w`` exceeds this (rad; measured: at 0.05 the error before the
flag is RK4's usual one) and the rates are amplified beyond ``SINGULAR_AMPLIFICATION``."""
SINGULAR_AMPLIFICATION = 2.0
"""``|phi'| / |omega|`` beyond which the angles' rates are the singularity's doing (only possible
where ``|sin(theta)| < 1/2``)."""


class EulerSingularityWarning(RuntimeWarning):
    """A ZXZ propagation passed too close to ``sin(theta) = 0``; see ``EulerState``.

    The affected bodies' saved states are NaN from the first sample after the singular step;
    the warning names their number, the first one and the time.

    >>> import warnings, numpy as np, jax.numpy as jnp, attjax as aj
    >>> s = aj.EulerState(jnp.array([0.1, 0.001, 0.0]), jnp.array([0.0, np.pi / 2, 0.0]))  # theta -> pi
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = aj.propagate(s, aj.Inertia(1.0, 1.0, 1.0), dt=0.5, n_steps=100)
    >>> [w.category.__name__ for w in caught]
    ['EulerSingularityWarning']
    """


@pytree_dataclass
class EulerState(State):
    """The body rates and ZXZ Euler angles of a rigid body or an ensemble.

    The representation is singular at ``sin(theta) = 0``; ``propagate`` flags it (see the
    module notes and ``EulerSingularityWarning``).

    Arguments:
        omega: ``(*batch, 3)``, the body angular velocity ``(p, q, r)``, rad/s.
        angles: ``(*batch, 3)``, ``(phi, theta, psi)`` in rad (precession, nutation, spin), with
            ``A = R3(psi) R1(theta) R3(phi)``. Propagated angles are continuous (not wrapped).

    Raises:
        ValueError: for values that are not finite or real, or fields of the wrong size.

    >>> EulerState(omega=[0.0, 0.01, 0.02], angles=[0.1, 0.7, 0.0]).batch_shape
    ()
    """

    omega: Vector3
    angles: Vector3
    component_sizes: ClassVar = {"omega": 3, "angles": 3}


def _precession_rate(omega, angles, xp=jnp):
    p, q, _ = omega
    _, theta, psi = angles
    return (p * xp.sin(psi) + q * xp.cos(psi)) / xp.sin(theta)


def _singular_step(omega, angles, dt, phi_after=None, xp=jnp):
    """True where the step is singular (see the module notes); works on jnp and numpy arrays."""
    rate = xp.abs(_precession_rate(omega, angles, xp))
    if phi_after is not None:
        rate = xp.maximum(rate, xp.abs(phi_after - angles[0]) / dt)
    speed = xp.sqrt(omega[0] ** 2 + omega[1] ** 2 + omega[2] ** 2)
    return ~((rate * dt <= MAX_STEP_ANGLE) | (rate <= SINGULAR_AMPLIFICATION * speed))


def _derivative(t, state, terms):
    p, q, r = state.omega
    _, theta, psi = state.angles
    phi_dot = _precession_rate(state.omega, state.angles)

    def quaternion():
        return components(zxz_to_quaternion(jnp.stack(state.angles, -1)))

    def body_state():
        return unchecked(QuaternionState, omega=jnp.stack(state.omega, -1), q=jnp.stack(quaternion(), -1))

    return unchecked(
        EulerState,
        omega=terms.omega_dot(t, state.omega, quaternion, body_state),
        angles=(phi_dot, p * jnp.cos(psi) - q * jnp.sin(psi), r - phi_dot * jnp.cos(theta)),
    )


def _singular(before, after, dt):
    return _singular_step(before.omega, before.angles, dt, phi_after=after.angles[0])


def _check(state, dt):
    validate_fields(state)
    omega, angles = (np.asarray(x, dtype=float) for x in (state.omega, state.angles))
    batch = np.broadcast_shapes(omega.shape[:-1], angles.shape[:-1])
    omega, angles = (np.moveaxis(np.broadcast_to(x, (*batch, 3)), -1, 0) for x in (omega, angles))
    with np.errstate(divide="ignore", invalid="ignore"):
        bad = _singular_step(omega, angles, dt, xp=np)
        step = np.abs(_precession_rate(omega, angles, xp=np)) * dt
    if bad.any():
        i = first_bad(bad)
        raise ValueError(
            f"EulerState is at the ZXZ singularity: theta={angles[1][i]} (sin(theta)="
            f"{np.sin(angles[1][i]):.3g}) turns phi by dt*|phi'|={step[i]:.3g} rad per step{where_text(i)}; "
            "propagate a QuaternionState instead"
        )


def euler_rhs(state, inertia, *, t=0.0, torque=None, rotor_momentum=None):
    """The time derivative ``(omega', angles')`` of an ``EulerState`` (seed eqs. 1-2, corrected).

    Arguments:
        state: an ``EulerState``, batch broadcasting against ``inertia``.
        inertia: an ``Inertia``, an ``InertiaTensor`` or a whole ``Dynamics``.
        t: the time the torque and the rotor momentum see, s.
        torque: as in ``propagate``.
        rotor_momentum: as in ``propagate``.

    Returns:
        An ``EulerState`` of the derivatives.

    >>> from attjax import Inertia
    >>> d = euler_rhs(EulerState([0.0, 0.0, 0.3], [0.0, 1.0, 0.0]), Inertia(1.0, 1.0, 1.5))
    >>> [round(x, 12) for x in d.angles.tolist()]
    [0.0, 0.0, 0.3]
    """
    return evaluate_rhs(state, as_dynamics(inertia, torque, rotor_momentum), t)


def warn_singular(flags, times):
    """Warn about bodies flagged singular during propagation (concrete flags only)."""
    flags = np.asarray(flags)
    if flags.any():
        i = first_bad(flags.any(axis=-1))
        first = float(times[np.argmax(flags[i])])
        warnings.warn(
            f"{int(flags.any(axis=-1).sum())} of {flags[..., 0].size} bodies passed the ZXZ "
            f"singularity sin(theta) ~ 0 (Euler-angle rates above {MAX_STEP_ANGLE} rad per step and "
            f"{SINGULAR_AMPLIFICATION:g} times |omega|); their states are NaN "
            f"from the first flagged sample on (first body{where_text(i)}, at t = {first}). "
            "Propagate a QuaternionState instead.",
            EulerSingularityWarning,
            stacklevel=3,
        )


register(
    EulerState,
    Representation(
        prepare=EulerTerms,
        derivative=_derivative,
        check=lambda state, dt: _check(state, dt) if np.ndim(dt) == 0 else None,
        singular=_singular,
        warn=warn_singular,
    ),
)


@to_euler.register
def _(state: QuaternionState, inertia=None):
    return EulerState(state.omega, matrix_to_zxz(quaternion_to_matrix(state.q)))


@to_euler.register
def _(state: EulerState, inertia=None):
    return state


@to_quaternion.register
def _(state: EulerState, inertia=None):
    return QuaternionState(state.omega, zxz_to_quaternion(state.angles))


@to_quaternion.register
def _(state: QuaternionState, inertia=None):
    return state


@to_andoyer.register
def _(state: EulerState, inertia):
    return to_andoyer(to_quaternion(state), inertia)


@attitude_matrix.register
def _(state: EulerState, inertia=None):
    return zxz_to_matrix(state.angles)
