"""Full inertia tensors (products of inertia in the body frame) and their principal axes."""

import itertools
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from ..base._checks import check_finite, concrete, first_bad, where_text
from ..base._compile import jit
from ..base._pytree import pytree_dataclass, unchecked
from ..typing import Matrix3
from ._inertia import BodyInertia, Inertia
from ._rotations import components, matrix_to_quaternion, multiply_components, quaternion_to_matrix

SYMMETRY_TOLERANCE = 1e-12  # |J - J^T| relative to the largest component


@pytree_dataclass
class InertiaTensor(BodyInertia):
    """The inertia tensor ``J`` of a rigid body in its body axes, products of inertia included.

    Accepted wherever an ``Inertia`` is. RK4 integrates its Euler equations in the body frame;
    ``exact`` and the Andoyer variables work in its principal frame (``principal_axes``).

    Arguments:
        matrix: ``(*batch, 3, 3)``, symmetric, with ``J_xy = -integral(x y dm)`` off the
            diagonal (so that ``J omega`` is the angular momentum).

    Raises:
        ValueError: for concrete values that are not finite or real, not symmetric to 1e-12 of
            the largest component, not positive definite, or whose principal moments violate the
            triangle inequality; the message names the value and the batch index.

    >>> J = InertiaTensor([[1.0, 0.1, 0.0], [0.1, 2.0, 0.0], [0.0, 0.0, 2.5]])
    >>> J.batch_shape
    ()
    >>> InertiaTensor([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
    Traceback (most recent call last):
    ...
    ValueError: InertiaTensor is not positive definite: principal moments [-1.  1.  1.]
    """

    matrix: Matrix3
    event_ndim: ClassVar = {"matrix": 2}

    def validate(self):
        if isinstance(self.matrix, list | tuple):
            object.__setattr__(self, "matrix", jnp.asarray(self.matrix))
        validate_tensor(self)

    @property
    def batch_shape(self):
        return np.shape(self.matrix)[:-2]

    @property
    def principal_moments(self):
        """The principal moments, ``(*batch, 3)``, in the order of ``principal_axes``."""
        return principal_axes(self)[0].moments

    def expand_dims(self, axis=-1):
        """The same tensor with a new batch axis (``axis`` counts batch axes only)."""
        axis = axis if axis >= 0 else jnp.ndim(self.matrix) - 2 + axis + 1
        return unchecked(InertiaTensor, matrix=jnp.expand_dims(jnp.asarray(self.matrix), axis))


def validate_tensor(tensor):
    """Raise ``ValueError`` for a concrete tensor that is no physical body; skip traced ones."""
    shape = np.shape(tensor.matrix)
    if len(shape) < 2 or shape[-2:] != (3, 3):
        raise ValueError(f"InertiaTensor.matrix must have shape (..., 3, 3), got shape {shape}")
    values = concrete(tensor.matrix)
    if values is None:
        return
    (J,) = values
    check_finite("InertiaTensor.matrix", J)
    J = J.astype(np.result_type(J, np.float32))
    asymmetry = np.abs(J - np.swapaxes(J, -1, -2)).max(axis=(-2, -1))
    bad = asymmetry > SYMMETRY_TOLERANCE * np.abs(J).max(axis=(-2, -1))
    if bad.any():
        i = first_bad(bad)
        a, b = np.unravel_index(np.argmax(np.abs(J[i] - J[i].T)), (3, 3))
        raise ValueError(
            f"InertiaTensor is not symmetric: J[{a}, {b}] = {J[i][a, b]} but J[{b}, {a}] = {J[i][b, a]}"
            f"{where_text(i)} (tolerance {SYMMETRY_TOLERANCE:g} of the largest component)"
        )
    moments = np.linalg.eigvalsh(0.5 * (J + np.swapaxes(J, -1, -2)))  # ascending
    bad = ~(moments[..., 0] > 0)
    if bad.any():
        i = first_bad(bad)
        raise ValueError(
            f"InertiaTensor is not positive definite: principal moments {moments[i]}{where_text(i)}"
        )
    eps = 8 * np.finfo(J.dtype).eps
    bad = moments[..., 0] + moments[..., 1] < moments[..., 2] * (1 - eps)
    if bad.any():
        i = first_bad(bad)
        raise ValueError(
            f"InertiaTensor violates the triangle inequality of its principal moments {moments[i]}: "
            f"{moments[i][0]} + {moments[i][1]} < {moments[i][2]}{where_text(i)}"
        )


def symmetric_components(matrix):
    """``(xx, yy, zz, xy, xz, yz)`` of the symmetric part of ``matrix`` ``(..., 3, 3)``."""
    J = jnp.asarray(matrix)
    off = lambda i, j: 0.5 * (J[..., i, j] + J[..., j, i])  # noqa: E731
    return J[..., 0, 0], J[..., 1, 1], J[..., 2, 2], off(0, 1), off(0, 2), off(1, 2)


def _symmetric_times(S, v):
    xx, yy, zz, xy, xz, yz = S
    x, y, z = v
    return (xx * x + xy * y + xz * z, xy * x + yy * y + yz * z, xz * x + yz * y + zz * z)


class InertiaTerms:
    """An inertia's terms on component tuples (each component an array of any common shape),
    computed once: ``times(v) = J v``, ``cross_times(v) = v x J v``, ``inverse_times(v) = J^-1 v``.

    >>> InertiaTerms(Inertia(1.0, 2.0, 3.0)).cross_times((1.0, 1.0, 1.0))
    (1.0, -2.0, 1.0)
    """

    def __init__(self, inertia):
        self.principal = isinstance(inertia, Inertia)
        if self.principal:
            self.moments = (inertia.Ix, inertia.Iy, inertia.Iz)
            Ix, Iy, Iz = self.moments
            self.differences = (Iz - Iy, Ix - Iz, Iy - Ix)
        else:
            self.tensor = symmetric_components(inertia.matrix)
        # computed here, not on first use: a first use inside a loop or a checkpointed
        # segment would cache that trace's values (XLA drops what goes unused)
        self.inverse = self._inverse()

    def times(self, v):
        if self.principal:
            return tuple(m * x for m, x in zip(self.moments, v, strict=True))
        return _symmetric_times(self.tensor, v)

    def cross_times(self, v):
        if self.principal:  # v x (I v) = ((Iz - Iy) y z, (Ix - Iz) z x, (Iy - Ix) x y)
            x, y, z = v
            a, b, c = self.differences
            return (a * y * z, b * z * x, c * x * y)
        Jv = self.times(v)
        return (v[1] * Jv[2] - v[2] * Jv[1], v[2] * Jv[0] - v[0] * Jv[2], v[0] * Jv[1] - v[1] * Jv[0])

    def _inverse(self):
        """``J^-1``: the inverse moments, or the six components of the inverse tensor (adjugate)."""
        if self.principal:
            return tuple(1 / m for m in self.moments)
        xx, yy, zz, xy, xz, yz = self.tensor
        a = (yy * zz - yz * yz, xx * zz - xz * xz, xx * yy - xy * xy, xz * yz - xy * zz, xy * yz - xz * yy,
             xy * xz - xx * yz)  # fmt: skip
        det = xx * a[0] + xy * a[3] + xz * a[4]
        return tuple(c / det for c in a)

    def inverse_times(self, v):
        if self.principal:
            return tuple(k * x for k, x in zip(self.inverse, v, strict=True))
        return _symmetric_times(self.inverse, v)


# The six relabellings of the eigenvectors, tried for the one nearest the body axes.
_PERMUTATIONS = np.array(list(itertools.permutations(range(3))))


@jit
def principal_axes(inertia):
    """``(Inertia, q)``: the principal moments and the rotation from the body frame to the
    principal frame, as a quaternion in the attitude's convention (``A(q)`` maps body
    components to principal ones, so ``J = A(q)^T diag(I) A(q)``).

    Of the labellings and signs of the eigenvectors, the one whose rotation is nearest the
    identity is taken, so a diagonal tensor keeps its axes (``q = (0, 0, 0, 1)``) and a
    tensor with small products of inertia keeps its labels. For an ``Inertia`` the answer is
    itself and the identity. Differentiable where the principal moments are distinct; at
    repeated moments the principal frame is not unique and its derivative is singular.

    >>> import jax.numpy as jnp
    >>> I, q = principal_axes(InertiaTensor(jnp.diag(jnp.array([2.0, 1.0, 3.0]))))
    >>> I.moments.tolist(), q.tolist()
    ([2.0, 1.0, 3.0], [0.0, 0.0, 0.0, 1.0])
    """
    if isinstance(inertia, Inertia):
        moments = inertia.moments
        identity = jnp.zeros((*moments.shape[:-1], 4), moments.dtype).at[..., 3].set(1)
        return inertia, identity
    if not isinstance(inertia, InertiaTensor):
        raise TypeError(f"expected an attjax.Inertia or attjax.InertiaTensor, got {type(inertia).__name__}")
    xx, yy, zz, xy, xz, yz = symmetric_components(inertia.matrix)
    J = jnp.stack([jnp.stack(r, -1) for r in ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))], -2)
    w, V = jnp.linalg.eigh(J)  # J = V diag(w) V^T; columns are the principal axes
    # the labelling and signs: a discrete choice, made on V without derivatives (so that
    # differentiating traces only the chosen columns, not the six candidates)
    candidates = jax.lax.stop_gradient(V)[..., :, _PERMUTATIONS]  # (..., 3, 6, 3): column k of candidate c
    candidates = jnp.moveaxis(candidates, -2, -3)  # (..., 6, 3, 3)
    diagonal = jnp.diagonal(candidates, axis1=-2, axis2=-1)  # (..., 6, 3)
    signs = jnp.where(diagonal < 0, -1.0, 1.0).astype(V.dtype)
    # a reflection becomes a rotation by flipping the axis that is least aligned
    det = jnp.linalg.det(candidates * signs[..., None, :])
    weakest = jnp.argmin(jnp.abs(diagonal), axis=-1)
    flip = jnp.where(det < 0, -1.0, 1.0).astype(V.dtype)
    signs = signs * jnp.where(jnp.arange(3) == weakest[..., None], flip[..., None], 1.0)
    score = jnp.sum(diagonal * signs, axis=-1)  # the trace of each signed candidate
    best = jnp.argmax(score, axis=-1)
    order = jnp.asarray(_PERMUTATIONS)[best]  # (..., 3)
    chosen = jnp.take_along_axis(signs, best[..., None, None], axis=-2)[..., 0, :]  # (..., 3)
    # rows of R: the principal axes in body components
    R = jnp.swapaxes(jnp.take_along_axis(V, order[..., None, :], axis=-1) * chosen[..., None, :], -1, -2)
    moments = jnp.take_along_axis(w, order, axis=-1)
    return unchecked(
        Inertia, Ix=moments[..., 0], Iy=moments[..., 1], Iz=moments[..., 2]
    ), matrix_to_quaternion(R)


@jit
def to_principal(frame, omega, q):
    """Body-frame ``(omega, q)`` in the principal frame of ``principal_axes``' ``frame``:
    ``omega_P = A(frame) omega``, ``q_P = frame * q`` (any batch; either may be ``None``)."""
    if omega is not None:
        omega = jnp.einsum("...ij,...j->...i", quaternion_to_matrix(frame), omega)
    if q is not None:
        q = jnp.stack(multiply_components(components(frame), components(q)), -1)
    return omega, q


@jit
def to_body(frame, omega, q):
    """The inverse of ``to_principal``: ``omega_B = A(frame)^T omega_P``, ``q_B = conj(frame) * q_P``."""
    if omega is not None:
        omega = jnp.einsum("...ji,...j->...i", quaternion_to_matrix(frame), omega)
    if q is not None:
        conj = frame * jnp.array([-1.0, -1.0, -1.0, 1.0], frame.dtype)
        q = jnp.stack(multiply_components(components(conj), components(q)), -1)
    return omega, q
