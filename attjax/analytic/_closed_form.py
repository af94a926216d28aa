"""Closed forms for axisymmetric bodies (``Ix = Iy``), at arbitrary times.

Every function takes times ``t`` of any shape and returns ``(*batch, *t.shape, ...)``:
each body of the batch (the broadcast of the state's and the inertia's batch shapes)
at each time, with ``t`` measured from the initial state.
"""

import jax.numpy as jnp
import numpy as np

from ..base._checks import broadcast_batch, concrete, first_bad, where_text
from ..dynamics._andoyer import FIELDS as ANDOYER_FIELDS
from ..dynamics._andoyer import AndoyerState
from ..dynamics._euler_angles import EulerState
from ..dynamics._inertia import validate_inertia
from ..dynamics._quaternion import QuaternionState
from ..dynamics._rotations import axis_angle_quaternion, quaternion_multiply, quaternion_to_matrix
from ..dynamics._state import broadcast_fields, insert_time_axes, unchecked
from ..typing import Times, Vector3, Vector3Out

AXISYMMETRY_TOLERANCE = 1e-12  # relative |Ix - Iy| / Ix accepted as axisymmetric


def _check_axisymmetric(inertia):
    validate_inertia(inertia)
    values = concrete(inertia.Ix, inertia.Iy)
    if values is not None:
        Ix, Iy = np.broadcast_arrays(*values)
        bad = np.abs(Ix - Iy) > AXISYMMETRY_TOLERANCE * np.abs(Ix)
        if bad.any():
            i = first_bad(bad)
            raise ValueError(
                f"the axisymmetric closed form needs Ix == Iy, got Ix={Ix[i]}, Iy={Iy[i]}"
                f"{where_text(i)}; use propagate (RK4) for asymmetric bodies"
            )


def _prepare(omega0, inertia, t):
    omega0 = jnp.asarray(omega0)
    t = jnp.asarray(t, jnp.result_type(omega0, inertia.Ix, float))
    omega0 = omega0.astype(t.dtype)
    Ix, Iz = (insert_time_axes(I, t, 0) for I in (inertia.Ix, inertia.Iz))
    p0, q0, r0 = (insert_time_axes(omega0[..., i], t, 0) for i in range(3))
    k = (Ix - Iz) * r0 / Ix  # seed eq. 3
    return t, Ix, Iz, p0, q0, r0, k


def axisymmetric_omega(omega0: Vector3, inertia, t: Times) -> Vector3Out:
    """The body rates of an axisymmetric body (``Ix = Iy``) at any times (seed eqs. 4-5).

    ``p = wp cos(k t + w0)``, ``q = -wp sin(k t + w0)``, ``r = r0`` with ``k = (Ix - Iz) r0 / Ix``
    and ``w0 = atan2(-q0, p0)`` (the seed's ``atan`` is wrong in half the quadrants).

    Arguments:
        omega0: initial body rates ``(*batch, 3)``, rad/s.
        inertia: an ``Inertia`` with ``Ix = Iy``, broadcasting against the batch.
        t: times of any shape, s from the initial state.

    Returns:
        ``(*batch, *t.shape, 3)``, rad/s.

    >>> from attjax import Inertia
    >>> w = axisymmetric_omega([0.0246, 0.01, 0.0], Inertia(0.39499, 0.39499, 0.10307), [0.0, 100.0])
    >>> w.shape
    (2, 3)
    """
    _check_axisymmetric(inertia)
    t, _, _, p0, q0, r0, k = _prepare(omega0, inertia, t)
    wp = jnp.hypot(p0, q0)
    w0 = jnp.arctan2(-q0, p0)
    return jnp.stack(
        [wp * jnp.cos(k * t + w0), -wp * jnp.sin(k * t + w0), jnp.broadcast_to(r0, (k * t).shape)],
        axis=-1,
    )


def axisymmetric_euler(state0, inertia, t: Times):
    """The ZXZ angles and rates of an axisymmetric body at any times (seed eqs. 9-10).

    The seed's solution holds in the frame whose inertial Z-axis lies along the angular
    momentum: ``phi = (G/Ix) t + phi0``, ``psi = k t + psi0``, ``theta = theta0``.
    ``axisymmetric_quaternion`` handles any frame.

    Arguments:
        state0: an ``EulerState`` in that frame (``Ix p = G sin(theta) sin(psi)``,
            ``Iy q = G sin(theta) cos(psi)``, ``Iz r = G cos(theta)``, to 1e-9 relative).
        inertia: an ``Inertia`` with ``Ix = Iy``.
        t: times of any shape, s.

    Returns:
        An ``EulerState`` with fields ``(*batch, *t.shape, 3)``.

    Raises:
        ValueError: for an initial state whose momentum is not along the inertial Z-axis.

    >>> import numpy as np, attjax as aj
    >>> inertia, theta = aj.Inertia(1.0, 1.0, 0.5), 0.4
    >>> G = 0.02
    >>> s0 = aj.EulerState([0.0, G * np.sin(theta), 2 * G * np.cos(theta)], [0.0, theta, 0.0])
    >>> axisymmetric_euler(s0, inertia, [0.0, 10.0]).angles.shape
    (2, 3)
    """
    _check_axisymmetric(inertia)
    if not isinstance(state0, EulerState):
        raise TypeError(f"expected an EulerState, got {type(state0).__name__}")
    _check_momentum_frame(state0, inertia)
    omega0, angles0 = _broadcast_state(state0, inertia)
    t, Ix, Iz, p0, q0, r0, k = _prepare(omega0, inertia, t)
    phi0, theta0, psi0 = (insert_time_axes(angles0[..., i], t, 0) for i in range(3))
    G = jnp.sqrt((Ix * p0) ** 2 + (Ix * q0) ** 2 + (Iz * r0) ** 2)
    shape = (k * t * phi0).shape
    angles = jnp.stack([G / Ix * t + phi0, jnp.broadcast_to(theta0, shape), k * t + psi0], axis=-1)
    return unchecked(EulerState, omega=axisymmetric_omega(omega0, inertia, t), angles=angles)


def _broadcast_state(state, inertia):
    """The state's fields broadcast to the batch shape shared with ``inertia``."""
    return broadcast_fields(
        state, broadcast_batch({"state0": state.batch_shape, "inertia": inertia.batch_shape})
    )


def _check_momentum_frame(state, inertia):
    values = concrete(state.omega, state.angles, inertia.Ix, inertia.Iy, inertia.Iz)
    if values is None:
        return
    omega, angles, Ix, Iy, Iz = values
    G_body = np.stack(np.broadcast_arrays(Ix * omega[..., 0], Iy * omega[..., 1], Iz * omega[..., 2]), -1)
    G = np.linalg.norm(G_body, axis=-1)
    _, theta, psi = np.moveaxis(angles, -1, 0)
    expected = np.stack([np.sin(theta) * np.sin(psi), np.sin(theta) * np.cos(psi), np.cos(theta)], -1)
    misfit = np.linalg.norm(G_body - G[..., None] * expected, axis=-1) / G
    bad = ~(misfit <= 1e-9)
    if bad.any():
        i = first_bad(bad)
        raise ValueError(
            "axisymmetric_euler needs the inertial Z-axis along the angular momentum; the "
            f"initial state's momentum is off by {misfit[i]:.3g} (relative){where_text(i)}"
        )


def axisymmetric_quaternion(state0, inertia, t: Times):
    """The quaternion and rates of an axisymmetric body at any times, exact in any inertial frame.

    Instead of the seed's semi-analytic route (rotation angle and axis from the rates), attjax
    composes the two uniform rotations exactly: ``A(t) = R3(k t) A0 R_g(G t / Ix)``, the spin
    about the body symmetry axis at rate ``k`` and the precession about the fixed angular
    momentum direction ``g`` (inertial) at rate ``G/Ix``. As quaternions,
    ``q(t) = q_z(k t) * q0 * q_g(G t / Ix)``, continuous in ``t`` and hence equal (sign
    included) to the solution of the quaternion kinematics.

    Arguments:
        state0: a ``QuaternionState``, batch ``(*batch,)``.
        inertia: an ``Inertia`` with ``Ix = Iy``.
        t: times of any shape, s.

    Returns:
        A ``QuaternionState`` with fields ``(*batch, *t.shape, ...)``.

    >>> import jax.numpy as jnp, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.0]), jnp.array([0.0, 0, 0, 1]))
    >>> axisymmetric_quaternion(s0, aj.Inertia(0.39499, 0.39499, 0.10307), jnp.arange(3.0)).q.shape
    (3, 4)
    """
    _check_axisymmetric(inertia)
    if not isinstance(state0, QuaternionState):
        raise TypeError(f"expected a QuaternionState, got {type(state0).__name__}")
    omega0, quat0 = _broadcast_state(state0, inertia)
    omega = axisymmetric_omega(omega0, inertia, t)
    t, Ix, Iz, p0, q0, r0, k = _prepare(omega0, inertia, t)
    quat0 = insert_time_axes(quat0.astype(t.dtype), t, 1)
    G_body = jnp.stack(jnp.broadcast_arrays(Ix * p0, Ix * q0, Iz * r0), -1)
    G_inertial = jnp.einsum("...ji,...j->...i", quaternion_to_matrix(quat0), G_body)  # A0^T G_B
    G = jnp.linalg.norm(G_inertial, axis=-1)
    ez = jnp.array([0.0, 0.0, 1.0], t.dtype)
    has_momentum = (G > 0)[..., None]  # double where: finite gradients at G = 0
    g = jnp.where(has_momentum, G_inertial / jnp.where(has_momentum, G[..., None], 1), ez)
    spin = axis_angle_quaternion(ez, k * t)
    precession = axis_angle_quaternion(g, G / Ix * t)
    q = quaternion_multiply(spin, quaternion_multiply(quat0, precession))
    return unchecked(QuaternionState, omega=omega, q=q)


def axisymmetric_andoyer(state0, inertia, t: Times):
    """The Andoyer variables of an axisymmetric body at any times (seed eqs. 16-17).

    ``G, L, H, h`` are constant; ``g = n_g t + g0`` and ``l = n_l t + l0`` with ``n_g = G/Ix``
    and ``n_l = L (1/Iz - 1/Ix)``.

    Arguments:
        state0: an ``AndoyerState``, batch ``(*batch,)``.
        inertia: an ``Inertia`` with ``Ix = Iy``.
        t: times of any shape, s.

    Returns:
        An ``AndoyerState`` with fields ``(*batch, *t.shape)``.

    >>> import attjax as aj
    >>> s0 = aj.AndoyerState(G=0.01, L=0.004, H=0.002, g=0.1, l=0.2, h=0.3)
    >>> round(float(axisymmetric_andoyer(s0, aj.Inertia(1.0, 1.0, 0.5), 10.0).g), 12)
    0.2
    """
    _check_axisymmetric(inertia)
    if not isinstance(state0, AndoyerState):
        raise TypeError(f"expected an AndoyerState, got {type(state0).__name__}")
    batch = broadcast_batch({"state0": state0.batch_shape, "inertia": inertia.batch_shape})
    t = jnp.asarray(t, jnp.result_type(state0.G, inertia.Ix, float))
    fields = {
        f: insert_time_axes(x, t)
        for f, x in zip(ANDOYER_FIELDS, broadcast_fields(state0, batch), strict=True)
    }
    Ix, Iz = (insert_time_axes(jnp.broadcast_to(I, batch), t) for I in (inertia.Ix, inertia.Iz))
    shape = (*batch, *t.shape)
    out = {f: jnp.broadcast_to(fields[f], shape) for f in ("G", "L", "H", "h")}
    out["g"] = fields["G"] / Ix * t + fields["g"]
    out["l"] = fields["L"] * (1 / Iz - 1 / Ix) * t + fields["l"]
    return unchecked(AndoyerState, **out)
