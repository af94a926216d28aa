"""The exact torque-free solution for any inertia (Euler-Poinsot motion in Jacobi functions).

Recipe (the signs follow Principia's ``euler_solver`` and Orekit's ``TorqueFree``, and
were verified here against a fine RK4 and scipy DOP853 in both regimes, with unsorted
inertia, negative components and near the separatrix; see tests/test_exact.py):

1. Relabel the axes so that one formula serves both regimes: with ``I_mid`` the middle
   moment, order ``J1 < J2 < J3`` when ``G^2 > 2E I_mid`` (circulation about the major
   axis), else ``J1 > J2 > J3``; ``P`` is the permutation (middle row negated if needed
   to make it a proper rotation) and ``ms = P m0`` the relabelled body momentum.
2. ``Dj = G^2 - 2E Jj`` without cancellation: ``Dj = sum_{i != j} ms_i^2 (J_i - J_j) / J_i``.
3. ``a = sqrt(J1 (-D3) / (J3 - J1))``, ``b = sqrt(J2 (-D3) / (J3 - J2))``,
   ``c = s3 sqrt(J3 D1 / (J3 - J1))`` with ``s3 = sign(ms_3)``;
   ``k^2 = (J2 - J1)(-D3) / ((J3 - J2) D1)``, ``k'^2 = (J3 - J1) D2 / ((J3 - J2) D1)`` (computed
   directly); ``lambda = s3 sign(J3 - J2) sqrt((J3 - J2) D1 / (J1 J2 J3))``;
   ``u0 = F(atan2(ms_2 / b, ms_1 / a) | k^2)``, ``tau = lambda t + u0``.
4. ``ms(t) = (a cn tau, b sn tau, c dn tau)``, ``omega(t) = P^T (ms(t) / J)``.
5. Attitude from the relabelled body to the invariable frame (Z along the momentum), as
   attjax ZXZ angles: ``theta = atan2(sqrt(m1^2 + m2^2), m3)``,
   ``psi = atan2(sqrt(J1/|J3-J1|) cn tau, sqrt(J2/|J3-J2|) sn tau)`` (regular at pure spin),
   ``phi = G t / J3 + [G (J3 - J1) / (lambda J1 J3)] [Pi(-n; am tau) - Pi(-n; am u0)]`` with
   ``n = J3 (J2 - J1) / (J1 (J3 - J2)) >= 0`` and ``am`` continuous.
6. ``A(t) = P^T Z(t) Z(0)^T P A0`` with ``Z = zxz_to_matrix(phi, theta, psi)``.

Special cases: axisymmetric bodies need none (``k^2 = n = 0``; the relabelling always puts
the equal pair first; spinning in the equal-moment plane gives ``D1 = lambda = 0``, where the
precession term takes its limit ``t / (1 + n sn^2 u0)``); a spherical body, and any body
spinning about a single principal axis (including the intermediate one, an equilibrium on
the separatrix at ``tau = infinity``), rotates uniformly about ``omega0``; ``a = b = 0``
takes ``u0 = 0`` with a double ``where``, so gradients stay finite.
"""

import jax
import jax.numpy as jnp

from ._checks import broadcast_batch
from ._inertia import validate_inertia
from ._numerics import safe_div, safe_sqrt
from ._quaternion import QuaternionState, validate_quaternion_state
from ._rotations import (
    axis_angle_quaternion,
    matrix_to_quaternion,
    quaternion_multiply,
    quaternion_to_matrix,
    zxz_to_matrix,
)
from ._state import broadcast_fields, insert_time_axes, unchecked
from .elliptic import ellipj, ellipk, ellippi, legendre_f_pi

SPHERICAL_TOLERANCE = 1e-12  # relative spread of the moments treated as a sphere


def _relabel(moments, m0):
    """Permutation ``P`` (proper), relabelled moments ``J`` and momentum ``ms``."""
    order = jnp.argsort(moments, axis=-1)
    sorted_moments = jnp.take_along_axis(moments, order, -1)
    sorted_m = jnp.take_along_axis(m0, order, -1)
    # G^2 - 2E I_mid without cancellation (D2 of the sorted labels)
    d_mid = sum(
        sorted_m[..., i] ** 2 * (sorted_moments[..., i] - sorted_moments[..., 1]) / sorted_moments[..., i]
        for i in (0, 2)
    )
    low_gap = sorted_moments[..., 1] - sorted_moments[..., 0]
    high_gap = sorted_moments[..., 2] - sorted_moments[..., 1]
    # at d_mid == 0 (an axisymmetric body spinning in its equal-moment plane, or the
    # separatrix) take the ordering that keeps J2 != J3
    major = (d_mid > 0) | ((d_mid == 0) & (low_gap <= high_gap))
    order = jnp.where(major[..., None], order, order[..., ::-1])
    P = jnp.eye(3, dtype=moments.dtype)[order]  # (P v)_i = v[order[i]]
    flip = jnp.linalg.det(P) < 0
    P = P.at[..., 1, :].multiply(jnp.where(flip, -1.0, 1.0)[..., None])
    J = jnp.take_along_axis(moments, order, -1)
    ms = jnp.einsum("...ij,...j->...i", P, m0)
    return P, J, ms


def exact(state0, inertia, t):
    """Exact torque-free motion of any rigid body at times ``t`` (no stepping, O(1) per time).

    ``state0`` is a ``QuaternionState`` (batch shape broadcasting with ``inertia``); ``t``
    any shape, in seconds from the initial state. Returns a ``QuaternionState`` with fields
    of shape ``(*batch, *t.shape, ...)``. Its quaternion is the canonical one (``q4 >= 0``);
    a propagated quaternion is continuous in time and may be its negative, so compare
    attitudes through ``attitude_matrix``. Differentiable in ``inertia`` and ``state0``.

    >>> import jax.numpy as jnp
    >>> from attjax import Inertia, QuaternionState
    >>> s0 = QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0.0, 0.0, 1.0]))
    >>> exact(s0, Inertia(0.39499, 0.95 * 0.39499, 0.10307), jnp.linspace(0.0, 1e4, 5)).q.shape
    (5, 4)
    """
    if not isinstance(state0, QuaternionState):
        raise TypeError(f"exact expects a QuaternionState, got {type(state0).__name__}")
    validate_inertia(inertia)
    validate_quaternion_state(state0)
    batch = broadcast_batch({"state0": state0.batch_shape, "inertia": inertia.batch_shape})
    dtype = jnp.result_type(state0.omega, state0.q, inertia.Ix, inertia.Iy, inertia.Iz, float)
    t = jnp.asarray(t, dtype)
    omega0, q0 = (insert_time_axes(x, t, 1) for x in broadcast_fields(state0, batch, dtype))
    moments = insert_time_axes(jnp.broadcast_to(inertia.moments.astype(dtype), (*batch, 3)), t, 1)
    omega, q = _exact(omega0, q0, moments, t)
    return unchecked(QuaternionState, omega=omega, q=q)


@jax.jit
def _exact(omega0, q0, moments, t):
    m0 = moments * omega0
    P, J, ms = _relabel(moments, m0)
    J1, J2, J3 = J[..., 0], J[..., 1], J[..., 2]
    m1, m2, m3 = ms[..., 0], ms[..., 1], ms[..., 2]
    D1 = m2**2 * (J2 - J1) / J2 + m3**2 * (J3 - J1) / J3
    D2 = m1**2 * (J1 - J2) / J1 + m3**2 * (J3 - J2) / J3
    D3 = m1**2 * (J1 - J3) / J1 + m2**2 * (J2 - J3) / J2
    G = jnp.sqrt(jnp.sum(ms * ms, -1))
    spherical = jnp.abs(J3 - J1) <= SPHERICAL_TOLERANCE * jnp.abs(J3)
    J31 = jnp.where(spherical, 1.0, J3 - J1)  # placeholders keep the spherical branch finite
    J32 = jnp.where(spherical, 1.0, J3 - J2)
    s3 = jnp.where(m3 < 0, -1.0, 1.0)
    a = safe_sqrt(J1 * -D3 / J31)
    b = safe_sqrt(J2 * -D3 / J32)
    c = s3 * safe_sqrt(J3 * D1 / J31)
    # D1 = 0 only for an axisymmetric body spinning in its equal-moment plane (J1 = J2):
    # then k^2 = 0, k'^2 = 1, lambda = 0 and omega is constant. (D1 < 0 in the minor regime.)
    flat = D1 == 0
    D1s = jnp.where(flat, 1.0, D1)
    k2 = jnp.clip((J2 - J1) * -D3 / (J32 * D1s), 0.0, 1.0)
    kp2 = jnp.where(flat, 1.0, jnp.clip(J31 * D2 / (J32 * D1s), 0.0, 1.0))
    lam = s3 * jnp.sign(J32) * safe_sqrt(J32 * D1 / (J1 * J2 * J3))
    spin = (a == 0) | (b == 0)  # pure spin about the major or minor axis
    phi0 = jnp.where(spin, 0.0, jnp.arctan2(safe_div(m2, b), safe_div(m1, a)))
    n = J3 * (J2 - J1) / (J1 * J32)
    K, Pi_complete = ellipk(k2, kp2), ellippi(-n, k2, kp2)  # once per body
    u0, Pi_0 = legendre_f_pi(phi0, -n, k2, kp2, K, Pi_complete)
    tau = lam * t + u0
    sn, cn, dn, am = ellipj(tau, k2, kp2, K)
    ms_t = jnp.stack([a * cn, b * sn, c * dn], -1)
    omega_relabelled = ms_t / J
    # attitude of the relabelled body in the invariable frame
    theta = jnp.arctan2(jnp.hypot(ms_t[..., 0], ms_t[..., 1]), ms_t[..., 2])
    psi = jnp.arctan2(jnp.sqrt(J1 / jnp.abs(J31)) * cn, jnp.sqrt(J2 / jnp.abs(J32)) * sn)
    _, Pi_t = legendre_f_pi(am, -n, k2, kp2, K, Pi_complete)
    # (Pi_t - Pi_0) / lambda, whose limit at lambda = 0 is t dPi/du(u0) = t / (1 + n sn(u0)^2)
    sn0 = jnp.sin(phi0)
    per_rate = jnp.where(lam == 0, t / (1 + n * sn0 * sn0), safe_div(Pi_t - Pi_0, lam))
    phi = G * t / J3 + G * J31 / (J1 * J3) * per_rate
    theta0 = jnp.arctan2(jnp.hypot(m1, m2), m3)
    psi0 = jnp.arctan2(
        jnp.sqrt(J1 / jnp.abs(J31)) * jnp.cos(phi0), jnp.sqrt(J2 / jnp.abs(J32)) * jnp.sin(phi0)
    )
    Z_t = zxz_to_matrix(jnp.stack([phi, theta, psi], -1))
    Z_0 = zxz_to_matrix(jnp.stack([jnp.zeros_like(theta0), theta0, psi0], -1))
    PT = jnp.swapaxes(P, -1, -2)
    A = PT @ Z_t @ jnp.swapaxes(Z_0, -1, -2) @ P @ quaternion_to_matrix(q0)
    omega = jnp.einsum("...ji,...j->...i", P, omega_relabelled)
    q = matrix_to_quaternion(A)
    # A sphere, and any body spinning about one principal axis (the intermediate one too:
    # that equilibrium sits on the separatrix, at tau = infinity), rotates uniformly about
    # the fixed omega0: q(t) = q_w(|w| t) * q0.
    uniform = spherical | (jnp.sum(omega0 != 0, axis=-1) <= 1)
    rate = jnp.linalg.norm(omega0, axis=-1)
    axis = omega0 / jnp.where(rate > 0, rate, 1.0)[..., None]
    q_uniform = quaternion_multiply(axis_angle_quaternion(axis, rate * t), q0)
    q_uniform = jnp.where(q_uniform[..., 3:] < 0, -q_uniform, q_uniform)
    omega = jnp.where(uniform[..., None], omega0, omega)
    q = jnp.where(uniform[..., None], q_uniform, q)
    return omega, q
