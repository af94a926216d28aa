"""Invariants of torque-free motion, for any state type and either inertia type.

Inertia broadcasts against the state's batch shape (numpy rules). A trajectory from
``propagate`` has its time axis last among the batch axes: pass
``inertia.expand_dims(-1)`` when the inertia is batched. With a rotor momentum ``h`` (a
gyrostat), the conserved momentum is the total one, ``J omega + h``.
"""

import jax.numpy as jnp
import numpy as np

from ..typing import BatchScalarOut, Vector3, Vector3Out
from ._rotations import quaternion_to_matrix
from ._state import attitude_matrix, body_rates
from ._tensor import principal_axes


def kinetic_energy(state, inertia) -> BatchScalarOut:
    """The kinetic energy ``T = omega . J omega / 2`` of a state.

    Arguments:
        state: any state (``QuaternionState``, ``EulerState``, ``AndoyerState``), batch ``(*batch,)``.
        inertia: an ``Inertia`` or ``InertiaTensor`` broadcasting against the batch (for a
            trajectory, ``inertia.expand_dims(-1)``).

    Returns:
        ``(*batch,)``, in the units of the inertia times rad^2/s^2 (J with kg m^2).

    >>> import jax.numpy as jnp, attjax as aj
    >>> s = aj.QuaternionState(jnp.array([0.1, 0.0, 0.2]), jnp.array([0.0, 0, 0, 1]))
    >>> round(float(kinetic_energy(s, aj.Inertia(1.0, 2.0, 2.5))), 12)
    0.055
    """
    omega = body_rates(state, inertia)
    return 0.5 * jnp.sum(omega * inertia.angular_momentum(omega), axis=-1)


def angular_momentum_body(state, inertia, rotor_momentum: Vector3 | None = None) -> Vector3Out:
    """The angular momentum in body components, ``J omega``, or a gyrostat's total ``J omega + h``.

    Arguments:
        state: any state, batch ``(*batch,)``.
        inertia: an ``Inertia`` or ``InertiaTensor`` broadcasting against the batch.
        rotor_momentum: the wheels' momentum ``h``, a constant ``(..., 3)`` in body axes, or None.

    Returns:
        ``(*batch, 3)``.

    >>> import jax.numpy as jnp, attjax as aj
    >>> s = aj.QuaternionState(jnp.array([0.1, 0.0, 0.2]), jnp.array([0.0, 0, 0, 1]))
    >>> angular_momentum_body(s, aj.Inertia(1.0, 2.0, 2.5), rotor_momentum=[0.0, 0.0, 0.5]).tolist()
    [0.1, 0.0, 1.0]
    """
    G = inertia.angular_momentum(body_rates(state, inertia))
    return G if rotor_momentum is None else G + jnp.asarray(rotor_momentum)


def angular_momentum_inertial(state, inertia, rotor_momentum: Vector3 | None = None) -> Vector3Out:
    """The angular momentum in inertial components, ``A^T (J omega + h)``: conserved torque-free.

    Arguments:
        state: any state, batch ``(*batch,)``.
        inertia: an ``Inertia`` or ``InertiaTensor`` broadcasting against the batch.
        rotor_momentum: the wheels' momentum ``h``, a constant ``(..., 3)`` in body axes, or None.

    Returns:
        ``(*batch, 3)``.

    >>> import jax.numpy as jnp, attjax as aj
    >>> s = aj.QuaternionState(jnp.array([0.0, 0.0, 0.2]), jnp.array([1.0, 0, 0, 0]))  # turned by pi about x
    >>> angular_momentum_inertial(s, aj.Inertia(1.0, 2.0, 2.5)).tolist()
    [0.0, 0.0, -0.5]
    """
    G_body = angular_momentum_body(state, inertia, rotor_momentum)
    return jnp.einsum("...ji,...j->...i", attitude_matrix(state, inertia), G_body)


def quaternion_norm(state) -> BatchScalarOut:
    """The norm ``|q|`` of a quaternion state's attitude: 1 for an exact attitude.

    Arguments:
        state: a ``QuaternionState``, batch ``(*batch,)``.

    Returns:
        ``(*batch,)``.

    >>> import jax.numpy as jnp, attjax as aj
    >>> float(quaternion_norm(aj.QuaternionState(jnp.zeros(3), jnp.array([0.0, 0.6, 0, 0.8]))))
    1.0
    """
    return jnp.linalg.norm(state.q, axis=-1)


def separatrix_margin(inertia, omega: Vector3) -> BatchScalarOut:
    """The analytic regime of the polhode, ``|G|^2 / (2 T I_mid) - 1``.

    Positive: rotation about the major axis; negative: about the minor axis; zero: on the
    separatrix (a spin about the intermediate axis included). ``I_mid`` is the median moment;
    with an ``InertiaTensor`` the same quantity is computed in its principal frame.

    Arguments:
        inertia: an ``Inertia`` or ``InertiaTensor`` broadcasting against ``omega``.
        omega: body rates ``(*batch, 3)``, or a ``(p, q, r)`` tuple of arrays.

    Returns:
        ``(*batch,)``, dimensionless.

    >>> import jax.numpy as jnp, attjax as aj
    >>> float(separatrix_margin(aj.Inertia(1.0, 0.95, 0.26), jnp.array([1.0, 0.0, 0.0]))) > 0
    True
    """
    if not hasattr(inertia, "Ix"):  # an InertiaTensor
        omega = jnp.stack(omega, -1) if isinstance(omega, tuple) else jnp.asarray(omega)
        inertia, frame = principal_axes(inertia)
        omega = jnp.einsum("...ij,...j->...i", quaternion_to_matrix(frame), omega)
    p, q, r = omega if isinstance(omega, tuple) else jnp.moveaxis(jnp.asarray(omega), -1, 0)
    Ix, Iy, Iz = inertia.Ix, inertia.Iy, inertia.Iz
    mid = jnp.maximum(jnp.minimum(Ix, Iy), jnp.minimum(jnp.maximum(Ix, Iy), Iz))  # the median, exactly
    twoT = Ix * p * p + Iy * q * q + Iz * r * r
    return (Ix * (Ix - mid) * p * p + Iy * (Iy - mid) * q * q + Iz * (Iz - mid) * r * r) / (twoT * mid)


def polhode_period(inertia, omega0):
    """The exact period of the torque-free rates ``omega(t)`` of an asymmetric body:
    ``4 K(k^2) / |lambda|``, with the relabelling of the exact solution (axis 3 carries
    ``dn``) and ``K`` by the arithmetic-geometric mean. Not defined at the separatrix.

    Arguments:
        inertia: an ``Inertia`` of one body (concrete).
        omega0: ``(3,)`` its body rates, rad/s.

    Returns:
        The period, s (a float).

    >>> from attjax import Inertia
    >>> round(polhode_period(Inertia(1.0, 0.9, 0.3), [0.01, 0.02, 0.001]), 6)
    844.992773
    """
    moments = np.array([inertia.Ix, inertia.Iy, inertia.Iz], float)
    m = moments * np.asarray(omega0, float)
    G2, twoE = m @ m, m @ np.asarray(omega0, float)
    order = np.argsort(moments)
    if G2 <= twoE * moments[order[1]]:  # circulation about the minor axis
        order = order[::-1]
    J, ms = moments[order], m[order]
    D = [sum(ms[i] ** 2 * (J[i] - J[j]) / J[i] for i in range(3) if i != j) for j in range(3)]
    k2 = (J[1] - J[0]) * (-D[2]) / ((J[2] - J[1]) * D[0])
    lam = np.sqrt((J[2] - J[1]) * D[0] / (J[0] * J[1] * J[2]))
    a, b = 1.0, np.sqrt(1 - k2)
    for _ in range(40):
        a, b = 0.5 * (a + b), np.sqrt(a * b)
    return float(4 * (np.pi / (2 * a)) / lam)
