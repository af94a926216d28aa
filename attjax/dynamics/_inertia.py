"""Principal moments of inertia, as a pytree that may hold ensembles."""

from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from ..base._checks import check_finite, concrete, first_bad, where_text
from ..base._pytree import pytree_dataclass
from ..typing import BatchScalar


class BodyInertia:
    """What ``Inertia`` (principal moments) and ``InertiaTensor`` (a full tensor) share."""

    def __post_init__(self):
        self.validate()

    def angular_momentum(self, omega):
        """``J omega`` for body rates ``omega`` ``(..., 3)`` (broadcasting with the batch)."""
        return jnp.einsum("...ij,...j->...i", self.matrix, jnp.asarray(omega))


@pytree_dataclass
class Inertia(BodyInertia):
    """The principal moments of inertia ``(Ix, Iy, Iz)`` of a rigid body or an ensemble.

    Each field is a scalar or an array; their shapes broadcast to the ensemble's batch shape,
    so a sweep over ``Iy/Ix`` is one ``Inertia`` whose ``Iy`` is an array. Only the ratios
    ``Iy/Ix`` and ``Iz/Ix`` affect ``omega(t)``; units are free.

    Arguments:
        Ix: ``(*batch,)``, the moment about body x.
        Iy: ``(*batch,)``, about body y.
        Iz: ``(*batch,)``, about body z.

    Raises:
        ValueError: for concrete moments that are not finite or not positive, or that violate
            the triangle inequalities ``Ix + Iy >= Iz`` (and cyclic) of a real body.

    >>> Inertia(0.39499, 0.95 * 0.39499, 0.10307).Iz
    0.10307
    >>> Inertia(1.0, 1.0, 3.0)
    Traceback (most recent call last):
    ...
    ValueError: Inertia violates the triangle inequality Ix + Iy >= Iz: Ix=1.0, Iy=1.0, Iz=3.0
    """

    Ix: BatchScalar
    Iy: BatchScalar
    Iz: BatchScalar
    event_ndim: ClassVar = {"Ix": 0, "Iy": 0, "Iz": 0}

    def validate(self):
        validate_moments(self)

    @property
    def batch_shape(self):
        return np.broadcast_shapes(*(np.shape(x) for x in (self.Ix, self.Iy, self.Iz)))

    @property
    def matrix(self):
        """The diagonal tensor ``diag(Ix, Iy, Iz)``, ``(*batch, 3, 3)``."""
        return self.moments[..., None] * jnp.eye(3, dtype=self.moments.dtype)

    @property
    def principal_moments(self):
        """The moments, ``(*batch, 3)`` (the body axes are the principal ones)."""
        return self.moments

    def angular_momentum(self, omega):
        """``(Ix p, Iy q, Iz r)`` of body rates ``omega`` ``(..., 3)``."""
        return self.moments * jnp.asarray(omega)

    @property
    def moments(self):
        """The moments stacked on a last axis, ``(*batch, 3)``."""
        return jnp.stack(
            jnp.broadcast_arrays(*(jnp.asarray(x) for x in (self.Ix, self.Iy, self.Iz))), axis=-1
        )

    def expand_dims(self, axis=-1):
        """The same moments with a new axis, e.g. to broadcast against a time axis."""
        return Inertia(*(jnp.expand_dims(x, axis) for x in (self.Ix, self.Iy, self.Iz)))


def validate_inertia(inertia):
    """Raise ``ValueError`` for a non-physical concrete inertia (``Inertia`` or
    ``InertiaTensor``); skip traced ones. ``TypeError`` for anything else."""
    if not isinstance(inertia, BodyInertia):
        raise TypeError(f"expected an attjax.Inertia or attjax.InertiaTensor, got {type(inertia).__name__}")
    inertia.validate()


def validate_moments(inertia):
    values = concrete(inertia.Ix, inertia.Iy, inertia.Iz)
    if values is None:
        return
    names = ("Ix", "Iy", "Iz")
    for name, v in zip(names, values, strict=True):
        check_finite(f"Inertia.{name}", v)
        if (v <= 0).any():
            i = first_bad(v <= 0)
            raise ValueError(f"Inertia.{name} must be positive, got {v[i]}{where_text(i)}")
    try:
        values = np.broadcast_arrays(*values)
    except ValueError:
        shapes = ", ".join(f"{n}: {np.shape(v)}" for n, v in zip(names, values, strict=True))
        raise ValueError(f"Inertia fields do not broadcast ({shapes})") from None
    eps = 8 * np.finfo(np.result_type(*values, np.float32)).eps
    for k in range(3):
        a, b, c = values[k], values[(k + 1) % 3], values[(k + 2) % 3]
        bad = a + b < c * (1 - eps)
        if bad.any():
            i = first_bad(bad)
            na, nb, nc = names[k], names[(k + 1) % 3], names[(k + 2) % 3]
            raise ValueError(
                f"Inertia violates the triangle inequality {na} + {nb} >= {nc}: "
                f"{na}={a[i]}, {nb}={b[i]}, {nc}={c[i]}{where_text(i)}"
            )


def euler_coefficients(inertia):
    """``((Iy-Iz)/Ix, (Iz-Ix)/Iy, (Ix-Iy)/Iz)``: the coefficients of Euler's equations."""
    Ix, Iy, Iz = inertia.Ix, inertia.Iy, inertia.Iz
    return ((Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz)


def euler_equations(omega, coefficients):
    """The torque-free Euler equations ``omega' = (k1 q r, k2 p r, k3 p q)``.

    Arguments:
        omega: ``(p, q, r)``: a ``(3,)`` array for one body, or a tuple of batch arrays.
        coefficients: ``(k1, k2, k3) = ((Iy - Iz)/Ix, (Iz - Ix)/Iy, (Ix - Iy)/Iz)``.

    Returns:
        The tuple of the three rates' derivatives.

    >>> Ix, Iy, Iz = 1.0, 2.0, 2.5
    >>> [float(x) for x in euler_equations((1.0, 1.0, 1.0), ((Iy - Iz) / Ix, (Iz - Ix) / Iy, (Ix - Iy) / Iz))]
    [-0.5, 0.75, -0.4]
    """
    p, q, r = omega
    k1, k2, k3 = coefficients
    return (k1 * q * r, k2 * p * r, k3 * p * q)
