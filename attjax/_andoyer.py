"""Andoyer canonical variables (seed eqs. 14-18, eq. 18 corrected: ``h' = 0``).

``G = |G|``, the angular momentum magnitude; ``L = G cos J``, its projection on the body
z-axis; ``H = G cos I``, its projection on the inertial Z-axis; ``g, l, h`` the angles of
the chain ``A = R3(l) R1(J) R3(g) R1(I) R3(h)``, whose middle frame is the invariable
plane (z along the momentum). Then ``Ix p = G sin J sin l``, ``Iy q = G sin J cos l``,
``Iz r = L`` and ``G_I = (G sin I sin h, -G sin I cos h, G cos I)``.

Singular configurations: at ``sin J = 0`` (spin about body z) only ``g + l`` is defined,
at ``sin I = 0`` (momentum along inertial Z) only ``g + h`` (``g - h`` when ``I = pi``).
The conversion takes ``l = 0`` (respectively ``h = 0``) there and lets ``g`` absorb the
undefined angle: ``g`` is read from the attitude after ``l, J, I, h`` are removed, so the
attitude matrix and the rates are reproduced to rounding at, near and away from the
singularities, and nothing is ever NaN. The equations of motion themselves are regular
there (no division by ``sin J``).
"""

from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from ._checks import first_bad, where_text
from ._inertia import validate_inertia
from ._pytree import pytree_dataclass
from ._quaternion import QuaternionState
from ._rotations import quaternion_to_matrix, rotation_chain
from ._state import (
    Representation,
    State,
    attitude_matrix,
    body_rates,
    evaluate_rhs,
    register,
    to_andoyer,
    to_euler,
    to_quaternion,
    unchecked,
    validate_fields,
)

FIELDS = ("G", "L", "H", "g", "l", "h")


@pytree_dataclass
class AndoyerState(State):
    """Andoyer variables ``(G, L, H, g, l, h)`` of a rigid body (or an ensemble).

    Each field has shape ``(*batch,)``. ``G > 0`` in angular momentum units (moment of
    inertia times rad/s), ``|L| <= G``, ``|H| <= G``; ``g, l, h`` in rad (propagated angles
    are continuous, not wrapped).

    >>> s = AndoyerState(G=0.01, L=0.004, H=0.002, g=0.1, l=0.2, h=0.3)
    >>> s.batch_shape
    ()
    >>> AndoyerState(G=0.01, L=0.02, H=0.0, g=0.0, l=0.0, h=0.0)
    Traceback (most recent call last):
    ...
    ValueError: AndoyerState needs |L| <= G, got L=0.02, G=0.01
    """

    G: object
    L: object
    H: object
    g: object
    l: object
    h: object
    component_sizes: ClassVar = dict.fromkeys(FIELDS)

    def validate(self):
        validate_andoyer_state(self)


def validate_andoyer_state(state):
    values = validate_fields(state)
    if values is None:
        return
    G, L, H = np.broadcast_arrays(*values[:3])
    bad = ~(G > 0)
    if bad.any():
        i = first_bad(bad)
        raise ValueError(f"AndoyerState.G must be positive, got G={G[i]}{where_text(i)}")
    slack = 4 * np.finfo(np.result_type(G, np.float32)).eps  # rounding of G = |G_B|
    for name, x in (("L", L), ("H", H)):
        bad = np.abs(x) > G * (1 + slack)
        if bad.any():
            i = first_bad(bad)
            raise ValueError(f"AndoyerState needs |{name}| <= G, got {name}={x[i]}, G={G[i]}{where_text(i)}")


def _inverse_moments(inertia):
    return (1 / inertia.Ix, 1 / inertia.Iy, 1 / inertia.Iz)


def _derivative(state, inverse_moments):
    a, b, c = inverse_moments
    G, L, l = state.G, state.L, state.l
    cos2l, sin2l = jnp.cos(2 * l), jnp.sin(2 * l)
    mean = a + b + (b - a) * cos2l  # 2 (sin^2 l / Ix + cos^2 l / Iy)
    zero = jnp.zeros_like(G)
    return unchecked(
        AndoyerState,
        G=zero,
        L=0.5 * (b - a) * (G - L) * (G + L) * sin2l,
        H=zero,
        g=0.5 * G * mean,
        l=L * (c - 0.5 * mean),
        h=zero,
    )


def _check(state, dt):
    validate_andoyer_state(state)


register(AndoyerState, Representation(coefficients=_inverse_moments, derivative=_derivative, check=_check))


def andoyer_rhs(state, inertia):
    """Time derivative of an ``AndoyerState`` (seed eq. 18, with ``h' = 0``).

    ``g' = (G/2)[1/Ix + 1/Iy + (1/Iy - 1/Ix) cos 2l]``,
    ``l' = L {1/Iz - [1/Ix + 1/Iy + (1/Iy - 1/Ix) cos 2l]/2}``,
    ``L' = (1/Iy - 1/Ix)(G^2 - L^2) sin(2l)/2``, ``G' = H' = h' = 0``.

    >>> from attjax import Inertia
    >>> d = andoyer_rhs(AndoyerState(1.0, 0.5, 0.2, 0.0, 0.0, 0.0), Inertia(1.0, 1.0, 0.5))
    >>> float(d.g), float(d.l), float(d.L)
    (1.0, 0.5, 0.0)
    """
    return evaluate_rhs(state, inertia)


def andoyer_hamiltonian(state, inertia):
    """``F = (G^2 - L^2)(sin^2 l / Ix + cos^2 l / Iy)/2 + L^2/(2 Iz)`` (seed eq. 15): the kinetic energy."""
    G, L, l = state.G, state.L, state.l
    return 0.5 * (G - L) * (G + L) * (jnp.sin(l) ** 2 / inertia.Ix + jnp.cos(l) ** 2 / inertia.Iy) + 0.5 * (
        L**2 / inertia.Iz
    )


def _angles_J_I(state):
    G, L, H = state.G, state.L, state.H
    sin_J = jnp.sqrt(jnp.maximum((G - L) * (G + L), 0)) / G
    sin_I = jnp.sqrt(jnp.maximum((G - H) * (G + H), 0)) / G
    return jnp.arctan2(sin_J, L / G), jnp.arctan2(sin_I, H / G), sin_J


def _quaternion_of(state):
    J, I, _ = _angles_J_I(state)
    return rotation_chain(("z", state.l), ("x", J), ("z", state.g), ("x", I), ("z", state.h))


def _rates_of(state, inertia):
    _, _, sin_J = _angles_J_I(state)
    G_perp = state.G * sin_J
    rates = (
        G_perp * jnp.sin(state.l) / inertia.Ix,
        G_perp * jnp.cos(state.l) / inertia.Iy,
        state.L / inertia.Iz,
    )
    return jnp.stack(jnp.broadcast_arrays(*rates), axis=-1)


@to_quaternion.register
def _(state: AndoyerState, inertia=None):
    if inertia is None:
        raise ValueError(
            "converting an AndoyerState to rates needs the inertia: to_quaternion(state, inertia)"
        )
    validate_inertia(inertia)
    return QuaternionState(_rates_of(state, inertia), _quaternion_of(state))


@to_euler.register
def _(state: AndoyerState, inertia=None):
    return to_euler(to_quaternion(state, inertia))


def andoyer_from_quaternion(state, inertia):
    """Andoyer variables of a ``QuaternionState`` (see the module notes for the singular cases)."""
    validate_inertia(inertia)
    omega = jnp.asarray(state.omega)
    G_body = inertia.moments * omega
    A = quaternion_to_matrix(jnp.asarray(state.q))
    G_inertial = jnp.einsum("...ji,...j->...i", A, G_body)  # A^T G_B
    G = jnp.linalg.norm(G_body, axis=-1)
    L, H = G_body[..., 2], G_inertial[..., 2]
    J = jnp.arctan2(jnp.hypot(G_body[..., 0], G_body[..., 1]), L)
    I = jnp.arctan2(jnp.hypot(G_inertial[..., 0], G_inertial[..., 1]), H)
    l = jnp.arctan2(G_body[..., 0], G_body[..., 1])  # 0 at sin J = 0
    h = jnp.arctan2(G_inertial[..., 0], -G_inertial[..., 1])  # finite at sin I = 0
    before = quaternion_to_matrix(rotation_chain(("x", -J), ("z", -l)))  # R1(J)^T R3(l)^T
    after = quaternion_to_matrix(rotation_chain(("z", -h), ("x", -I)))  # R3(h)^T R1(I)^T
    residual = before @ A @ after  # = R3(g)
    g = jnp.arctan2(residual[..., 0, 1], residual[..., 0, 0])
    return AndoyerState(G, L, H, g, l, h)


@to_andoyer.register
def _(state: QuaternionState, inertia):
    return andoyer_from_quaternion(state, inertia)


@to_andoyer.register
def _(state: AndoyerState, inertia=None):
    return state


@attitude_matrix.register
def _(state: AndoyerState):
    return quaternion_to_matrix(_quaternion_of(state))


@body_rates.register
def _(state: AndoyerState, inertia):
    return _rates_of(state, inertia)
