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

Torques. A conservative torque (one with a ``potential``, as ``GravityGradient``) adds its
potential ``V(t, attitude)`` to the Hamiltonian, ``F = F0 + V``, and Hamilton's equations
``(G, L, H)' = -dF/d(g, l, h)``, ``(g, l, h)' = dF/d(G, L, H)`` take ``dV`` from ``jax.grad``:
the seed's route to perturbation theory. Any other torque ``tau`` enters through the
momentum: the variables are functions ``y(G_B, A)`` of the body momentum and the attitude,
``G_B' = G_B x omega + tau`` while ``A`` does not see ``tau``, so
``y' = F0's flow + (dy/dG_B) tau``, the last term a ``jax.jvp`` of the conversion. Both are
singular where the variables are (``sin J = 0`` or ``sin I = 0``). A rotor momentum is
refused: the gyrostat's Andoyer variables need its total momentum.

Inertia tensors. With an ``InertiaTensor`` the variables describe the principal frame
(``principal_axes``): conversions and torques rotate in and out of the body frame inside
the library, and ``attitude_matrix(state, tensor)`` gives the body's attitude.
"""

from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from ..base._checks import first_bad, where_text
from ..base._pytree import pytree_dataclass
from ..typing import BatchScalar
from ._inertia import Inertia, validate_inertia
from ._quaternion import QuaternionState
from ._rotations import components, quaternion_to_matrix, rotation_chain
from ._state import (
    Representation,
    State,
    attitude_matrix,
    body_rates,
    register,
    to_andoyer,
    to_euler,
    to_quaternion,
    unchecked,
    validate_fields,
)
from ._tensor import InertiaTerms, principal_axes, to_body, to_principal
from ._vector_field import TorqueTerms, as_dynamics, evaluate_rhs

FIELDS = ("G", "L", "H", "g", "l", "h")


@pytree_dataclass
class AndoyerState(State):
    """Andoyer canonical variables ``(G, L, H, g, l, h)`` of a rigid body or an ensemble.

    ``G = |G|``, ``L = G cos J`` (its component on the principal z-axis), ``H = G cos I`` (on
    the inertial Z-axis), and ``A = R3(l) R1(J) R3(g) R1(I) R3(h)``; the variables describe
    the principal frame (``to_andoyer`` and ``attitude_matrix`` rotate to and from the body
    frame of an ``InertiaTensor``). Propagated angles are continuous, not wrapped.

    Arguments:
        G: ``(*batch,)``, the momentum's magnitude, ``G > 0`` (inertia times rad/s).
        L: ``(*batch,)``, ``|L| <= G``.
        H: ``(*batch,)``, ``|H| <= G``.
        g: ``(*batch,)``, rad.
        l: ``(*batch,)``, rad.
        h: ``(*batch,)``, rad.

    Raises:
        ValueError: for concrete values that are not finite, ``G <= 0``, ``|L| > G`` or ``|H| > G``.

    >>> s = AndoyerState(G=0.01, L=0.004, H=0.002, g=0.1, l=0.2, h=0.3)
    >>> s.batch_shape
    ()
    >>> AndoyerState(G=0.01, L=0.02, H=0.0, g=0.0, l=0.0, h=0.0)
    Traceback (most recent call last):
    ...
    ValueError: AndoyerState needs |L| <= G, got L=0.02, G=0.01
    """

    G: BatchScalar
    L: BatchScalar
    H: BatchScalar
    g: BatchScalar
    l: BatchScalar
    h: BatchScalar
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


def _free_derivative(state, inverse_moments):
    """Seed eq. 18 (``h' = 0``): the torque-free flow, given ``(1/Ix, 1/Iy, 1/Iz)``."""
    a, b, c = inverse_moments
    G, L, l = state.G, state.L, state.l
    cos2l, sin2l = jnp.cos(2 * l), jnp.sin(2 * l)
    mean = a + b + (b - a) * cos2l  # 2 (sin^2 l / Ix + cos^2 l / Iy)
    zero = jnp.zeros_like(G)
    return (zero, 0.5 * (b - a) * (G - L) * (G + L) * sin2l, zero, 0.5 * G * mean, L * (c - 0.5 * mean), zero)


class AndoyerTerms:
    """The Andoyer right-hand side for one run (see ``EulerTerms``): the principal frame, its
    inverse moments, and the torques split into potentials and the rest."""

    def __init__(self, dynamics, axes, batch, n):
        if dynamics.rotor_momentum is not None:
            raise ValueError(
                "AndoyerState does not take a rotor_momentum (a gyrostat's Andoyer variables need its "
                "total momentum); propagate a QuaternionState or an EulerState instead"
            )
        self.dynamics, self.axes, self.n = dynamics, axes, n
        self.principal, self.frame = _principal(dynamics.inertia)
        self.inverse = (1 / self.principal.Ix, 1 / self.principal.Iy, 1 / self.principal.Iz)
        # each torque enters as a potential (when it has one) or a force
        inertia = InertiaTerms(dynamics.inertia)
        self.potentials = TorqueTerms.of(dynamics, axes, n, inertia, lambda term: hasattr(term, "potential"))
        self.forces = TorqueTerms.of(dynamics, axes, n, inertia, lambda term: not hasattr(term, "potential"))

    def body_state(self, state):
        """The body-frame ``QuaternionState`` (stacked fields) of Andoyer variables."""
        return _body_state(state, self.principal, self.frame)

    def potential(self, t, state):
        """The total potential of the conservative torques, ``(n,)``."""
        body = self.body_state(state)
        return self.potentials.potential(t, lambda: components(body.q), lambda: body)

    def force(self, t, state):
        """The total non-conservative torque in body components, ``(n, 3)``."""
        body = self.body_state(state)
        tau = self.forces.torque(t, components(body.omega), lambda: components(body.q), lambda: body)
        return jnp.stack(tau, -1)


def _principal(inertia):
    """``(principal moments, body-to-principal quaternion or None)``."""
    if isinstance(inertia, Inertia):
        return inertia, None
    return principal_axes(inertia)


def _body_state(state, principal, frame):
    omega, q = _rates_of(state, principal), _quaternion_of(state)
    if frame is not None:
        omega, q = to_body(frame, omega, q)
    return unchecked(QuaternionState, omega=omega, q=q)


def _derivative(t, state, terms):
    rates = list(_free_derivative(state, terms.inverse))
    if terms.potentials:

        def potential(*fields):
            return jnp.sum(
                terms.potential(t, unchecked(AndoyerState, **dict(zip(FIELDS, fields, strict=True))))
            )

        fields = tuple(getattr(state, f) for f in FIELDS)
        dV = jax.grad(potential, argnums=tuple(range(6)))(*fields)
        # (G, L, H)' = -dV/d(g, l, h) and (g, l, h)' = dV/d(G, L, H)
        for k in range(3):
            rates[k] = rates[k] - dV[k + 3]
            rates[k + 3] = rates[k + 3] + dV[k]
    if terms.forces:
        tau = terms.force(t, state)
        momentum = terms.principal.moments * _rates_of(state, terms.principal)
        attitude = quaternion_to_matrix(_quaternion_of(state))
        if terms.frame is not None:
            tau, _ = to_principal(terms.frame, tau, None)
        _, change = jax.jvp(lambda m: _andoyer_of(m, attitude), (momentum,), (tau,))
        rates = [a + b for a, b in zip(rates, change, strict=True)]
    return unchecked(AndoyerState, **dict(zip(FIELDS, rates, strict=True)))


def _check(state, dt):
    validate_andoyer_state(state)


# driven_unroll 1: the potential's gradient makes the step large (measured: 7 s to compile
# one gravity-gradient run unrolled twice, 4 s once)
register(
    AndoyerState, Representation(prepare=AndoyerTerms, derivative=_derivative, check=_check, driven_unroll=1)
)


def andoyer_rhs(state, inertia, *, t=0.0, torque=None):
    """The time derivative of an ``AndoyerState`` (seed eq. 18, with ``h' = 0``, plus the torques'
    terms; see the module notes).

    ``g' = (G/2)[1/Ix + 1/Iy + (1/Iy - 1/Ix) cos 2l]``,
    ``l' = L {1/Iz - [1/Ix + 1/Iy + (1/Iy - 1/Ix) cos 2l]/2}``,
    ``L' = (1/Iy - 1/Ix)(G^2 - L^2) sin(2l)/2``, ``G' = H' = h' = 0`` torque-free.

    Arguments:
        state: an ``AndoyerState``, batch broadcasting against ``inertia``.
        inertia: an ``Inertia``, an ``InertiaTensor`` or a whole ``Dynamics``.
        t: the time the torque sees, s.
        torque: as in ``propagate``; a conservative one (with a ``potential``) enters the
            Hamiltonian, any other the momentum.

    Returns:
        An ``AndoyerState`` of the derivatives.

    >>> from attjax import Inertia
    >>> d = andoyer_rhs(AndoyerState(1.0, 0.5, 0.2, 0.0, 0.0, 0.0), Inertia(1.0, 1.0, 0.5))
    >>> float(d.g), float(d.l), float(d.L)
    (1.0, 0.5, 0.0)
    """
    return evaluate_rhs(state, as_dynamics(inertia, torque), t)


def andoyer_hamiltonian(state, inertia):
    """The Hamiltonian ``F = (G^2 - L^2)(sin^2 l / Ix + cos^2 l / Iy)/2 + L^2/(2 Iz)`` (seed eq. 15).

    It equals the kinetic energy; with an ``InertiaTensor`` its principal moments are used.

    Arguments:
        state: an ``AndoyerState``, batch ``(*batch,)``.
        inertia: an ``Inertia`` or ``InertiaTensor``, broadcasting against the batch.

    Returns:
        ``(*batch,)``.

    >>> from attjax import Inertia
    >>> state = AndoyerState(1.0, 1.0, 0.5, 0.0, 0.0, 0.0)
    >>> round(float(andoyer_hamiltonian(state, Inertia(1.0, 1.0, 0.5))), 12)
    1.0
    """
    inertia = _principal(inertia)[0]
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
    """Principal-frame rates of Andoyer variables, given the principal moments."""
    _, _, sin_J = _angles_J_I(state)
    G_perp = state.G * sin_J
    rates = (
        G_perp * jnp.sin(state.l) / inertia.Ix,
        G_perp * jnp.cos(state.l) / inertia.Iy,
        state.L / inertia.Iz,
    )
    return jnp.stack(jnp.broadcast_arrays(*rates), axis=-1)


def _need_inertia(inertia):
    if inertia is None:
        raise ValueError(
            "converting an AndoyerState to rates needs the inertia: to_quaternion(state, inertia)"
        )
    validate_inertia(inertia)
    return _principal(inertia)


@to_quaternion.register
def _(state: AndoyerState, inertia=None):
    body = _body_state(state, *_need_inertia(inertia))
    return QuaternionState(body.omega, body.q)


@to_euler.register
def _(state: AndoyerState, inertia=None):
    return to_euler(to_quaternion(state, inertia))


def _andoyer_of(G_body, A):
    """The Andoyer fields ``(G, L, H, g, l, h)`` of a body momentum ``(..., 3)`` and attitude
    ``(..., 3, 3)`` (principal frame; see the module notes for the singular cases)."""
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
    return G, L, H, g, l, h


def andoyer_from_quaternion(state, inertia):
    """Andoyer variables of a ``QuaternionState`` (see the module notes for the singular cases)."""
    validate_inertia(inertia)
    principal, frame = _principal(inertia)
    omega, q = jnp.asarray(state.omega), jnp.asarray(state.q)
    if frame is not None:
        omega, q = to_principal(frame, omega, q)
    return AndoyerState(*_andoyer_of(principal.moments * omega, quaternion_to_matrix(q)))


@to_andoyer.register
def _(state: QuaternionState, inertia):
    return andoyer_from_quaternion(state, inertia)


@to_andoyer.register
def _(state: AndoyerState, inertia=None):
    return state


@attitude_matrix.register
def _(state: AndoyerState, inertia=None):
    q = _quaternion_of(state)
    if inertia is not None:
        frame = _principal(inertia)[1]
        if frame is not None:
            _, q = to_body(frame, None, q)
    return quaternion_to_matrix(q)


@body_rates.register
def _(state: AndoyerState, inertia):
    return _body_state(state, *_principal(inertia)).omega
