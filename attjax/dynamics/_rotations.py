"""Attitude conversions: quaternion <-> attitude matrix <-> ZXZ Euler angles.

Conventions (see the docs' conventions page): the attitude matrix ``A`` maps inertial components to
body components, ``v_B = A v_I``; the quaternion is scalar-last,
``q = (sin(Phi/2) n, cos(Phi/2))``, with
``A(q) = (q4^2 - |v|^2) I + 2 v v^T - 2 q4 [v x]``; ZXZ angles ``(phi, theta, psi)``
give ``A = R3(psi) R1(theta) R3(phi)``. All functions act on the last axes and
broadcast over leading (batch) axes.
"""

import jax.numpy as jnp

from ..typing import Matrix3, Matrix3Out, Quaternion, QuaternionOut, Vector3, Vector3Out


def _stack_matrix(rows):
    return jnp.stack([jnp.stack(r, axis=-1) for r in rows], axis=-2)


def quaternion_to_matrix(q: Quaternion) -> Matrix3Out:
    """The attitude matrix ``A(q) = (q4^2 - |v|^2) I + 2 v v^T - 2 q4 [v x]`` of a quaternion.

    Arguments:
        q: unit quaternions ``(..., 4)``, scalar last (``v = q[..., :3]``).

    Returns:
        ``(..., 3, 3)``, inertial to body: ``v_B = A v_I``.

    >>> import jax.numpy as jnp
    >>> quaternion_to_matrix(jnp.array([0.0, 0.0, 0.0, 1.0])).tolist()
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    """
    q1, q2, q3, q4 = (q[..., i] for i in range(4))
    d = q4 * q4 - (q1 * q1 + q2 * q2 + q3 * q3)
    return _stack_matrix(
        [
            [d + 2 * q1 * q1, 2 * (q1 * q2 + q4 * q3), 2 * (q1 * q3 - q4 * q2)],
            [2 * (q2 * q1 - q4 * q3), d + 2 * q2 * q2, 2 * (q2 * q3 + q4 * q1)],
            [2 * (q3 * q1 + q4 * q2), 2 * (q3 * q2 - q4 * q1), d + 2 * q3 * q3],
        ]
    )


def matrix_to_quaternion(A: Matrix3) -> QuaternionOut:
    """The unit quaternion (scalar last, ``q4 >= 0``) of an attitude matrix.

    Shepperd's method: of the four algebraically equal formulas, the one with the largest pivot
    is used, so the result is accurate for every rotation.

    Arguments:
        A: attitude matrices ``(..., 3, 3)``, inertial to body.

    Returns:
        ``(..., 4)``, the one of ``q`` and ``-q`` with ``q4 >= 0``.

    >>> import jax.numpy as jnp
    >>> matrix_to_quaternion(jnp.eye(3)).tolist()
    [0.0, 0.0, 0.0, 1.0]
    """
    entries = [[A[..., i, j] for j in range(3)] for i in range(3)]  # each indexed once (traced once)
    a = lambda i, j: entries[i - 1][j - 1]  # noqa: E731
    tr = a(1, 1) + a(2, 2) + a(3, 3)
    candidates = jnp.stack(
        [
            jnp.stack([1 + 2 * a(1, 1) - tr, a(1, 2) + a(2, 1), a(1, 3) + a(3, 1), a(2, 3) - a(3, 2)], -1),
            jnp.stack([a(1, 2) + a(2, 1), 1 + 2 * a(2, 2) - tr, a(2, 3) + a(3, 2), a(3, 1) - a(1, 3)], -1),
            jnp.stack([a(1, 3) + a(3, 1), a(2, 3) + a(3, 2), 1 + 2 * a(3, 3) - tr, a(1, 2) - a(2, 1)], -1),
            jnp.stack([a(2, 3) - a(3, 2), a(3, 1) - a(1, 3), a(1, 2) - a(2, 1), 1 + tr], -1),
        ],
        axis=-2,
    )  # row i is proportional to q with pivot 4 q_i q
    pivots = jnp.stack([1 + 2 * a(1, 1) - tr, 1 + 2 * a(2, 2) - tr, 1 + 2 * a(3, 3) - tr, 1 + tr], -1)
    best = jnp.argmax(pivots, axis=-1)
    q = jnp.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q = q / jnp.linalg.norm(q, axis=-1, keepdims=True)
    return jnp.where(q[..., 3:] < 0, -q, q)


def zxz_to_matrix(angles: Vector3) -> Matrix3Out:
    """The attitude matrix ``A = R3(psi) R1(theta) R3(phi)`` of ZXZ angles.

    Arguments:
        angles: ``(..., 3)``, ``(phi, theta, psi)`` in rad.

    Returns:
        ``(..., 3, 3)``, inertial to body.

    >>> import jax.numpy as jnp
    >>> [round(x, 12) for x in zxz_to_matrix(jnp.array([0.0, 0.0, jnp.pi / 2]))[0].tolist()]
    [0.0, 1.0, 0.0]
    """
    phi, theta, psi = (angles[..., i] for i in range(3))
    cf, sf, ct, st, cp, sp = (
        jnp.cos(phi),
        jnp.sin(phi),
        jnp.cos(theta),
        jnp.sin(theta),
        jnp.cos(psi),
        jnp.sin(psi),
    )
    return _stack_matrix(
        [
            [cp * cf - sp * ct * sf, cp * sf + sp * ct * cf, sp * st],
            [-sp * cf - cp * ct * sf, -sp * sf + cp * ct * cf, cp * st],
            [st * sf, -st * cf, ct],
        ]
    )


def matrix_to_zxz(A: Matrix3) -> Vector3Out:
    """The ZXZ angles ``(phi, theta, psi)`` of an attitude matrix, ``A = R3(psi) R1(theta) R3(phi)``.

    ``theta`` lies in ``[0, pi]``, ``phi`` and ``psi`` in ``(-pi, pi]``. At the singularity
    ``sin(theta) = 0`` only ``phi + psi`` (``theta = 0``) or ``psi - phi`` (``theta = pi``) is
    defined; ``phi`` is then taken from the (ill-conditioned) formula and ``psi`` from the
    well-conditioned sum or difference, so ``zxz_to_matrix`` of the result reproduces ``A`` to
    rounding at, near and away from the singularity.

    Arguments:
        A: attitude matrices ``(..., 3, 3)``, inertial to body.

    Returns:
        ``(..., 3)``, rad.

    >>> import jax.numpy as jnp
    >>> [round(x, 12) for x in matrix_to_zxz(zxz_to_matrix(jnp.array([0.3, 1.2, -2.0]))).tolist()]
    [0.3, 1.2, -2.0]
    """
    a = lambda i, j: A[..., i - 1, j - 1]  # noqa: E731
    sin_theta = 0.5 * (jnp.hypot(a(1, 3), a(2, 3)) + jnp.hypot(a(3, 1), a(3, 2)))
    theta = jnp.arctan2(sin_theta, a(3, 3))
    phi = jnp.arctan2(a(3, 1), -a(3, 2))
    total = jnp.arctan2(a(1, 2) - a(2, 1), a(1, 1) + a(2, 2))  # phi + psi
    difference = jnp.arctan2(-(a(1, 2) + a(2, 1)), a(1, 1) - a(2, 2))  # psi - phi
    psi = jnp.where(a(3, 3) >= 0, total - phi, difference + phi)
    psi = jnp.arctan2(jnp.sin(psi), jnp.cos(psi))  # wrap to (-pi, pi]
    return jnp.stack([phi, theta, psi], axis=-1)


def components(x):
    """The components of ``x`` along its last axis, as a tuple of arrays."""
    x = jnp.asarray(x)
    return tuple(x[..., i] for i in range(x.shape[-1]))


def quaternion_multiply(a: Quaternion, b: Quaternion) -> QuaternionOut:
    """The quaternion product, such that ``A(a * b) = A(a) @ A(b)`` (scalar last).

    Arguments:
        a: quaternions ``(..., 4)``.
        b: quaternions ``(..., 4)``, broadcasting against ``a``.

    Returns:
        ``(..., 4)``.

    >>> import jax.numpy as jnp
    >>> quaternion_multiply(jnp.array([0.0, 0, 0, 1]), jnp.array([0.6, 0, 0, 0.8])).tolist()
    [0.6, 0.0, 0.0, 0.8]
    """
    return jnp.stack(multiply_components(components(a), components(b)), -1)


def multiply_components(a, b):
    """:func:`quaternion_multiply` on quaternions given as 4-tuples of arrays (component-first:
    no stacked last axis, which keeps XLA's loop fusion over large batches intact)."""
    a1, a2, a3, a4 = a
    b1, b2, b3, b4 = b
    return (
        a4 * b1 + b4 * a1 - (a2 * b3 - a3 * b2),
        a4 * b2 + b4 * a2 - (a3 * b1 - a1 * b3),
        a4 * b3 + b4 * a3 - (a1 * b2 - a2 * b1),
        a4 * b4 - (a1 * b1 + a2 * b2 + a3 * b3),
    )


def axis_angle_quaternion(axis, angle):
    """Quaternion of a frame rotation by ``angle`` about the unit ``axis``: ``(sin(a/2) n, cos(a/2))``."""
    half = 0.5 * jnp.asarray(angle)[..., None]
    return jnp.concatenate([jnp.sin(half) * axis, jnp.cos(half)], axis=-1)


def quaternion_to_zxz(q: Quaternion) -> Vector3Out:
    """The ZXZ angles ``(phi, theta, psi)`` of a unit quaternion, through its attitude matrix.

    Arguments:
        q: unit quaternions ``(..., 4)``, scalar last.

    Returns:
        ``(..., 3)``, rad, as ``matrix_to_zxz``.

    >>> import numpy as np, jax.numpy as jnp
    >>> [round(x, 12) for x in quaternion_to_zxz(jnp.array([np.sin(0.25), 0, 0, np.cos(0.25)])).tolist()]
    [0.0, 0.5, 0.0]
    """
    return matrix_to_zxz(quaternion_to_matrix(q))


def rotation_chain(*rotations):
    """Quaternion of ``A = R_1 R_2 ... R_n`` for frame rotations given as ``(axis, angle)``
    with axis ``"x"`` or ``"z"`` (``R1`` and ``R3`` of the conventions).

    >>> import jax.numpy as jnp
    >>> bool(jnp.allclose(quaternion_to_matrix(rotation_chain(("z", 0.3), ("z", -0.3))), jnp.eye(3)))
    True
    """
    dtype = jnp.result_type(*(angle for _, angle in rotations), float)
    axes = {"x": jnp.array([1.0, 0.0, 0.0], dtype), "z": jnp.array([0.0, 0.0, 1.0], dtype)}
    q = axis_angle_quaternion(axes[rotations[-1][0]], rotations[-1][1])
    for axis, angle in reversed(rotations[:-1]):
        q = quaternion_multiply(axis_angle_quaternion(axes[axis], angle), q)
    return q


def zxz_to_quaternion(angles: Vector3) -> QuaternionOut:
    """The unit quaternion of ZXZ angles, ``q3(psi) * q1(theta) * q3(phi)``, with ``q4 >= 0``.

    Arguments:
        angles: ``(..., 3)``, ``(phi, theta, psi)`` in rad.

    Returns:
        ``(..., 4)``, scalar last.

    >>> import jax.numpy as jnp
    >>> [round(x, 6) for x in zxz_to_quaternion(jnp.array([0.0, 0.5, 0.0])).tolist()]
    [0.247404, 0.0, 0.0, 0.968912]
    """
    phi, theta, psi = (angles[..., i] for i in range(3))
    q = rotation_chain(("z", psi), ("x", theta), ("z", phi))
    return jnp.where(q[..., 3:] < 0, -q, q)


def cross_components(a, b):
    """``a x b`` of 3-vectors given as component tuples (arrays of any common shape)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def rotate_components(q, v):
    """``A(q) v`` (inertial to body) on component tuples, for a unit ``q``:
    ``v - q4 w + e x w`` with ``w = 2 e x v`` (27 operations instead of the matrix's 43)."""
    e, q4 = q[:3], q[3]
    w = cross_components(e, tuple(2 * x for x in v))
    ew = cross_components(e, w)
    return tuple(x - q4 * a + b for x, a, b in zip(v, w, ew, strict=True))


def small_rotation(delta):
    """Unit quaternion ``(delta/2, 1) / |.|``: a rotation by about ``|delta|`` rad (the inverse of
    ``attitude_error`` to first order)."""
    q = jnp.concatenate([0.5 * delta, jnp.ones_like(delta[..., :1])], -1)
    return q / jnp.linalg.norm(q, axis=-1, keepdims=True)


def attitude_error(q_model, q_obs):
    """The rotation from the attitude ``q_obs`` to ``q_model``, as a small-angle vector in the
    body frame: twice the vector part of ``q_model q_obs^*``, signed so that its scalar part is
    non-negative (the same rotation for ``q`` and ``-q``): ``2 sin(angle / 2)`` along the
    axis, the rotation vector (rad) to third order in the angle. A fit's attitude residuals
    are these.

    Arguments:
        q_model: ``(..., 4)`` unit quaternions, scalar last (inertial to body).
        q_obs: ``(..., 4)`` unit quaternions, broadcastable against ``q_model``.

    Returns:
        ``(..., 3)``, rad.

    >>> import numpy as np, jax.numpy as jnp
    >>> half = 0.5 * 1e-3  # a turn of 1 mrad about body z
    >>> q = jnp.array([0.0, 0.0, np.sin(half), np.cos(half)])
    >>> [round(float(x), 9) for x in attitude_error(q, jnp.array([0.0, 0.0, 0.0, 1.0]))]
    [0.0, 0.0, 0.001]
    """
    conj = q_obs * jnp.array([-1.0, -1.0, -1.0, 1.0], q_obs.dtype)
    e = quaternion_multiply(q_model, conj)
    return 2 * e[..., :3] * jnp.where(e[..., 3:] < 0, -1, 1)
