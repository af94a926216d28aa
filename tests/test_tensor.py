"""Full inertia tensors: validation, principal axes, body-frame propagation against the
principal-frame solution in all three representations, exact, invariants, gradients."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import attjax as aj
from conftest import as_state

MOMENTS = np.array([0.9, 1.0, 0.5])  # distinct: the principal frame is unique
OMEGA_P = np.array([0.01, 0.02, -0.015])  # principal-frame rates, rad/s
Q_P = np.array([0.1, 0.2, -0.3, 0.9]) / np.linalg.norm([0.1, 0.2, -0.3, 0.9])


def rotation(rotvec):
    """The frame rotation ``R`` (``v_P = R v_B``) of a rotation vector, by Rodrigues' formula."""
    angle = np.linalg.norm(rotvec)
    k = np.asarray(rotvec) / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


R = rotation([0.3, -0.2, 0.5])
TENSOR = aj.InertiaTensor(R.T @ np.diag(MOMENTS) @ R)


def principal_attitude(momentum_along_z):
    """``A_P`` of ``Q_P``, or of the same state in inertial axes whose Z is along the momentum
    (then the ZXZ nutation stays between 86 and 130 deg: away from its singularity)."""
    A_P = np.asarray(aj.quaternion_to_matrix(Q_P))
    if not momentum_along_z:
        return A_P
    g = A_P.T @ (MOMENTS * OMEGA_P)
    g /= np.linalg.norm(g)
    v = np.cross(g, [0.0, 0.0, 1.0])
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    C = np.eye(3) + K + K @ K / (1 + g[2])  # C g = Z
    return A_P @ C.T


def principal_state(momentum_along_z=False):
    return as_state(OMEGA_P, aj.matrix_to_quaternion(principal_attitude(momentum_along_z)))


def body_state(momentum_along_z=False):
    """The principal-frame state seen in the body frame: ``omega_B = R^T omega_P``, ``A_B = R^T A_P``."""
    return as_state(R.T @ OMEGA_P, aj.matrix_to_quaternion(R.T @ principal_attitude(momentum_along_z)))


@pytest.mark.bad_input
@pytest.mark.parametrize(
    "matrix, message",
    [
        (
            [[1.0, 0.1, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            r"not symmetric: J\[0, 1\] = 0.1 but J\[1, 0\] = 0.0",
        ),
        (np.diag([1.0, -1.0, 1.0]), r"not positive definite: principal moments \[-1.  1.  1.\]"),
        (np.diag([1.0, 0.0, 1.0]), r"not positive definite"),
        (
            np.diag([1.0, 1.0, 3.0]),
            r"triangle inequality of its principal moments \[1. 1. 3.\]: 1.0 \+ 1.0 < 3.0",
        ),
        (
            np.stack([np.eye(3), np.diag([1.0, 1.0, np.nan])]),
            r"InertiaTensor.matrix must be finite, got nan at index \(1, 2, 2\)",
        ),
        (np.stack([np.eye(3), np.diag([1.0, 1.0, 3.0])]), r"1.0 \+ 1.0 < 3.0 at index \(1,\)"),
        (np.eye(2), r"must have shape \(..., 3, 3\), got shape \(2, 2\)"),
        (np.eye(3) * (1 + 1j), r"InertiaTensor.matrix must be real"),
    ],
)
def test_non_physical_tensors_are_refused(matrix, message):
    with pytest.raises(ValueError, match=message):
        aj.InertiaTensor(matrix)


def test_asymmetry_within_tolerance_is_accepted():
    J = np.diag([1.0, 2.0, 2.5])
    J[0, 1], J[1, 0] = 0.1, 0.1 * (1 + 1e-13)
    aj.InertiaTensor(J)


def test_principal_axes_of_a_diagonal_tensor_keep_the_body_axes():
    I, q = aj.principal_axes(aj.InertiaTensor(np.diag([2.0, 1.0, 3.0])))
    np.testing.assert_array_equal(I.moments, [2.0, 1.0, 3.0])
    np.testing.assert_allclose(q, [0, 0, 0, 1], atol=1e-15)
    I, q = aj.principal_axes(aj.Inertia(2.0, 1.0, 3.0))
    np.testing.assert_array_equal(q, [0, 0, 0, 1])


def test_principal_axes_reconstruct_the_tensor_and_keep_the_labels(rng):
    for _ in range(5):
        R_small = rotation(rng.normal(scale=0.2, size=3))  # small products of inertia
        J = R_small.T @ np.diag(MOMENTS) @ R_small
        I, q = aj.principal_axes(aj.InertiaTensor(J))
        A = np.asarray(aj.quaternion_to_matrix(q))
        np.testing.assert_allclose(A.T @ np.diag(I.moments) @ A, J, atol=1e-15)
        np.testing.assert_allclose(np.linalg.det(A), 1.0, atol=1e-14)
        np.testing.assert_allclose(I.moments, MOMENTS, atol=1e-15)  # labels kept: x stays x
        np.testing.assert_allclose(A, R_small, atol=1e-14)
    # a batch equals its members
    Js = np.stack([R.T @ np.diag(MOMENTS) @ R, np.diag([1.0, 2.0, 2.5])])
    I, q = aj.principal_axes(aj.InertiaTensor(Js))
    assert I.moments.shape == (2, 3) and q.shape == (2, 4)
    I1, q1 = aj.principal_axes(aj.InertiaTensor(Js[0]))
    np.testing.assert_allclose(q[0], q1, atol=1e-15)


def test_principal_axes_of_a_large_rotation_are_a_proper_rotation(rng):
    for _ in range(5):
        Q = rotation(rng.normal(size=3))
        J = Q.T @ np.diag(MOMENTS) @ Q
        I, q = aj.principal_axes(aj.InertiaTensor(J))
        A = np.asarray(aj.quaternion_to_matrix(q))
        np.testing.assert_allclose(A.T @ np.diag(I.moments) @ A, J, atol=1e-14)
        assert np.trace(A) >= np.trace(Q) - 1e-12  # the labelling nearest the identity


def rotate_to_body(traj_P):
    omega = np.einsum("ij,...j->...i", R.T, traj_P.omega)
    A = np.einsum("ij,...jk->...ik", R.T, aj.attitude_matrix(traj_P))
    return omega, A


def test_tensor_in_the_body_frame_equals_the_rotated_principal_solution():
    kw = dict(dt=0.5, n_steps=2000, saveat=aj.SaveAt(every=500))
    principal = aj.propagate(principal_state(True), aj.Inertia(*MOMENTS), **kw).ys
    body = aj.propagate(body_state(True), TENSOR, **kw).ys
    omega, A = rotate_to_body(principal)
    # RK4 is affine-covariant: the same steps in rotated coordinates, to rounding
    np.testing.assert_allclose(body.omega, omega, rtol=0, atol=1e-15)
    np.testing.assert_allclose(aj.attitude_matrix(body), A, rtol=0, atol=1e-12)
    # ZXZ angles are other coordinates (RK4 is not covariant under that change): the two
    # integrations differ by RK4's error, 3.6e-10 in A at this step (measured against exact)
    euler = aj.propagate(aj.to_euler(body_state(True)), TENSOR, **kw).ys
    np.testing.assert_allclose(euler.omega, omega, rtol=0, atol=1e-12)
    np.testing.assert_allclose(aj.attitude_matrix(euler), A, rtol=0, atol=1e-9)


def test_andoyer_with_a_tensor_lives_in_the_principal_frame():
    s = body_state()
    a = aj.to_andoyer(s, TENSOR)
    a_P = aj.to_andoyer(principal_state(), aj.Inertia(*MOMENTS))
    for f in ("G", "L", "H", "g", "l", "h"):
        np.testing.assert_allclose(getattr(a, f), getattr(a_P, f), atol=1e-14)
    back = aj.to_quaternion(a, TENSOR)
    np.testing.assert_allclose(back.omega, s.omega, atol=1e-16)
    np.testing.assert_allclose(aj.attitude_matrix(back), aj.attitude_matrix(s), atol=1e-14)
    np.testing.assert_allclose(aj.attitude_matrix(a, TENSOR), aj.attitude_matrix(s), atol=1e-14)
    np.testing.assert_allclose(aj.body_rates(a, TENSOR), s.omega, atol=1e-16)
    # propagated as Andoyer variables, converted back to the body frame
    traj = aj.propagate(a, TENSOR, dt=0.5, n_steps=2000, saveat=aj.SaveAt(every=500)).ys
    principal = aj.propagate(
        principal_state(), aj.Inertia(*MOMENTS), dt=0.5, n_steps=2000, saveat=aj.SaveAt(every=500)
    ).ys
    omega, A = rotate_to_body(principal)
    traj_B = aj.to_quaternion(traj, TENSOR)
    # two integrators of the same motion: RK4 at dt = 0.5 s over 1000 s, 1e-10 apart
    np.testing.assert_allclose(traj_B.omega, omega, atol=1e-12)
    np.testing.assert_allclose(aj.attitude_matrix(traj_B), A, atol=1e-9)


def test_exact_with_a_tensor_matches_rk4():
    solution = aj.propagate(body_state(), TENSOR, dt=0.05, n_steps=20_000, saveat=aj.SaveAt(every=4000))
    t, traj = solution.ts, solution.ys
    # one batched call: the body with its tensor, and the same motion in its principal frame
    states = aj.QuaternionState(np.stack([body_state().omega, OMEGA_P]), np.stack([body_state().q, Q_P]))
    ex = aj.exact(states, aj.InertiaTensor(np.stack([TENSOR.matrix, np.diag(MOMENTS)])), t)
    assert ex.q.shape == (2, len(t), 4)
    # RK4 at dt = 0.05 s over 1000 s: order 4 from 3.6e-10 (A) and 3e-13 (omega) at dt = 0.5
    np.testing.assert_allclose(ex.omega[0], traj.omega, rtol=0, atol=1e-14)
    np.testing.assert_allclose(aj.attitude_matrix(ex)[0], aj.attitude_matrix(traj), rtol=0, atol=1e-11)
    omega, A = rotate_to_body(state_of(ex.omega[1], ex.q[1]))
    np.testing.assert_allclose(ex.omega[0], omega, rtol=0, atol=1e-15)
    np.testing.assert_allclose(aj.attitude_matrix(ex)[0], A, rtol=0, atol=1e-13)


def state_of(omega, q):
    return aj.QuaternionState(np.asarray(omega), np.asarray(q))


def test_invariants_with_a_tensor():
    s = body_state()
    J = np.asarray(TENSOR.matrix)
    np.testing.assert_allclose(aj.kinetic_energy(s, TENSOR), 0.5 * s.omega @ J @ s.omega, rtol=1e-15)
    np.testing.assert_allclose(aj.angular_momentum_body(s, TENSOR), J @ s.omega, rtol=1e-15)
    G_I = aj.angular_momentum_inertial(s, TENSOR)
    G_I_P = aj.angular_momentum_inertial(principal_state(), aj.Inertia(*MOMENTS))
    np.testing.assert_allclose(G_I, G_I_P, atol=1e-16)
    np.testing.assert_allclose(
        aj.separatrix_margin(TENSOR, s.omega), aj.separatrix_margin(aj.Inertia(*MOMENTS), OMEGA_P), rtol=1e-13
    )
    # energy and momentum conserved by the RK4 run to its order (as for principal moments)
    traj = aj.propagate(s, TENSOR, dt=1.0, n_steps=2000, saveat=aj.SaveAt(every=100)).ys
    T = aj.kinetic_energy(traj, TENSOR)
    G = aj.angular_momentum_inertial(traj, TENSOR)
    assert np.abs(T / T[0] - 1).max() < 1e-9
    assert np.abs(G - G[0]).max() / np.linalg.norm(G[0]) < 1e-8


def _final(matrix, state):
    traj = aj.propagate(state, aj.InertiaTensor(matrix), dt=1.0, n_steps=200, saveat=aj.SaveAt(every=200)).ys
    return jnp.concatenate([traj.omega[-1], traj.q[-1]])


def test_gradient_in_tensor_components_matches_central_differences():
    J = jnp.asarray(TENSOR.matrix)
    s = body_state()
    jac = jax.jacfwd(_final)(J, s)  # (7, 3, 3)
    h = 1e-6
    for i, j in ((0, 0), (1, 2), (0, 1)):
        E = np.zeros((3, 3))
        E[i, j] = E[j, i] = 1.0  # a symmetric perturbation
        fd = (_final(J + h * E, s) - _final(J - h * E, s)) / (2 * h)
        # truncation h^2 |f'''| and rounding eps/h: 1e-10 relative
        np.testing.assert_allclose(jac[:, i, j] + (jac[:, j, i] if i != j else 0), fd, rtol=1e-6, atol=1e-10)
    # reverse mode agrees
    grad = jax.grad(lambda J: _final(J, s)[0])(J)
    np.testing.assert_allclose(grad, jac[0], rtol=1e-10, atol=1e-16)


def test_principal_axes_gradient_where_moments_are_distinct():
    J = jnp.asarray(TENSOR.matrix)

    def moment_and_axis(J):
        I, q = aj.principal_axes(aj.InertiaTensor(J))
        return jnp.concatenate([I.moments, q])

    jac = jax.jacfwd(moment_and_axis)(J)
    h = 1e-6
    E = np.zeros((3, 3))
    E[0, 1] = E[1, 0] = 1.0
    fd = (moment_and_axis(J + h * E) - moment_and_axis(J - h * E)) / (2 * h)
    np.testing.assert_allclose(jac[:, 0, 1] + jac[:, 1, 0], fd, rtol=1e-6, atol=1e-9)


def test_float32_tensor_keeps_its_dtype():
    J32 = aj.InertiaTensor(jnp.asarray(TENSOR.matrix, jnp.float32))
    s = body_state()
    s32 = aj.QuaternionState(jnp.asarray(s.omega, jnp.float32), jnp.asarray(s.q, jnp.float32))
    n = 1000
    traj32 = aj.propagate(s32, J32, dt=1.0, n_steps=n, saveat=aj.SaveAt(every=n)).ys
    traj64 = aj.propagate(s, TENSOR, dt=1.0, n_steps=n, saveat=aj.SaveAt(every=n)).ys
    assert traj32.q.dtype == jnp.float32
    eps32 = float(np.finfo(np.float32).eps)
    # rounding grows at most linearly over n steps (RK4's own error, 1e-9, is smaller)
    np.testing.assert_allclose(traj32.q, traj64.q, atol=n * eps32)
    np.testing.assert_allclose(traj32.omega, traj64.omega, atol=n * eps32 * np.abs(s.omega).max())
