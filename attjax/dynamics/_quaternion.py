"""Quaternion + angular velocity representation (seed eqs. 1 and 11-13)."""

from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from ..base._checks import first_bad, where_text
from ..base._pytree import pytree_dataclass
from ..typing import Quaternion, Vector3
from ._rotations import quaternion_to_matrix
from ._state import Representation, State, attitude_matrix, register, unchecked, validate_fields
from ._vector_field import EulerTerms, as_dynamics, evaluate_rhs

QUATERNION_NORM_TOLERANCE = 1e-6


@pytree_dataclass
class QuaternionState(State):
    """The body rates and attitude quaternion of a rigid body or an ensemble.

    Arguments:
        omega: ``(*batch, 3)``, the body angular velocity ``(p, q, r)``, rad/s.
        q: ``(*batch, 4)``, a scalar-last unit quaternion ``(q1, q2, q3, q4)`` with
            ``q4 = cos(Phi/2)``; ``A(q)`` maps inertial to body components.

    Raises:
        ValueError: for values that are not finite or real, fields of the wrong size, or a
            concrete quaternion with ``| |q| - 1 | > 1e-6``.

    >>> QuaternionState(omega=[0.0246, 0.01, 0.0], q=[0.0, 0.0, 0.0, 1.0]).batch_shape
    ()
    >>> QuaternionState(omega=[0.0, 0.0, 1.0], q=[0.0, 0.0, 0.0, 2.0])
    Traceback (most recent call last):
    ...
    ValueError: QuaternionState.q must be a unit quaternion (| |q| - 1 | <= 1e-06), got |q| = 2.0
    """

    omega: Vector3
    q: Quaternion
    component_sizes: ClassVar = {"omega": 3, "q": 4}

    def validate(self):
        validate_quaternion_state(self)


def validate_quaternion_state(state):
    values = validate_fields(state)
    if values is None:
        return
    check_unit_quaternions("QuaternionState.q", values[1])


def check_unit_quaternions(name, q):
    """Raise ``ValueError`` naming the first quaternion (last axis) of ``q`` that is not unit."""
    norm = np.linalg.norm(q, axis=-1)
    bad = np.abs(norm - 1) > QUATERNION_NORM_TOLERANCE
    if bad.any():
        i = first_bad(bad)
        raise ValueError(
            f"{name} must be a unit quaternion (| |q| - 1 | <= "
            f"{QUATERNION_NORM_TOLERANCE}), got |q| = {norm[i]}{where_text(i)}"
        )


def _derivative(t, state, terms):
    p, q, r = state.omega
    q1, q2, q3, q4 = state.q

    def body_state():
        return unchecked(QuaternionState, omega=jnp.stack(state.omega, -1), q=jnp.stack(state.q, -1))

    return unchecked(
        QuaternionState,
        omega=terms.omega_dot(t, state.omega, lambda: state.q, body_state),
        q=(
            0.5 * (p * q4 - q * q3 + r * q2),
            0.5 * (q * q4 - r * q1 + p * q3),
            0.5 * (r * q4 - p * q2 + q * q1),
            -0.5 * (p * q1 + q * q2 + r * q3),
        ),
    )


register(
    QuaternionState,
    Representation(
        prepare=EulerTerms,
        derivative=_derivative,
        check=lambda state, dt: validate_quaternion_state(state),
    ),
)


def quaternion_rhs(state, inertia, *, t=0.0, torque=None, rotor_momentum=None):
    """The time derivative ``(omega', q')`` of a ``QuaternionState`` (Euler's equations and seed eq. 13).

    Arguments:
        state: a ``QuaternionState``, batch broadcasting against ``inertia``.
        inertia: an ``Inertia``, an ``InertiaTensor`` or a whole ``Dynamics``.
        t: the time the torque and the rotor momentum see, s.
        torque: as in ``propagate``.
        rotor_momentum: as in ``propagate``.

    Returns:
        A ``QuaternionState`` of the derivatives (its ``q`` is not a unit quaternion).

    >>> import jax.numpy as jnp
    >>> from attjax import Inertia
    >>> s = QuaternionState(jnp.array([0.0, 0.0, 1.0]), jnp.array([0.0, 0.0, 0.6, 0.8]))
    >>> quaternion_rhs(s, Inertia(1.0, 2.0, 2.5)).q.tolist()
    [0.0, 0.0, 0.4, -0.3]
    """
    return evaluate_rhs(state, as_dynamics(inertia, torque, rotor_momentum), t)


@attitude_matrix.register
def _(state: QuaternionState, inertia=None):
    return quaternion_to_matrix(state.q)
