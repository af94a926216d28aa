"""Magnetic torques along an orbit: a dipole fixed in the body, and eddy-current damping."""

from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from ..base._checks import check_finite, check_last_axis, concrete
from ..base._pytree import batch_shape_of, pytree_dataclass, static_functions
from ._rotations import components, cross_components, rotate_components
from ._torques import AbstractTorque, _unit


def _body_field(field, orbit, t, q):
    """The field at the orbit's position at ``t``, in body components (a tuple) for ``q``. On
    component rows ``q`` is the integrator's, as gravity gradient's is: off the unit sphere
    ``A(q) B`` scales with ``|q|^2`` (dividing it out cost 10-30% of B13's rate, measured)."""
    return rotate_components(q, components(field(t, orbit.position(t))))


def _check_field_and_orbit(model):
    """``TypeError`` naming a magnetic torque's field that is not a model ``field(t, r)`` or its
    orbit without ``position(t)``."""
    name = type(model).__name__
    if not callable(model.field):
        raise TypeError(f"{name}.field must be a field model field(t, r), got {type(model.field).__name__}")
    if not callable(getattr(model.orbit, "position", None)):
        raise TypeError(f"{name}.orbit must have position(t), got {type(model.orbit).__name__}")


class _MagneticDipoleRows:
    """``MagneticDipole`` on component rows: the field along the orbit once per stage time."""

    def __init__(self, model):
        self.field, self.orbit, self.moment = model.field, model.orbit, components(model.moment)

    def __call__(self, t, omega, q):
        return cross_components(self.moment, _body_field(self.field, self.orbit, t, q))


@pytree_dataclass
class MagneticDipole(AbstractTorque):
    """The torque on a magnetic dipole fixed in the body: ``tau = m x B_body``, with ``B_body =
    A(q) B(t, r(t))`` the field at the orbit's position in body components.

    Arguments:
        field: a field model, ``field(t, r) -> (..., 3)`` tesla at inertial positions (``IGRF``,
            ``DipoleField``, or one of your own).
        orbit: the spacecraft's orbit (``CircularOrbit``, ``KeplerOrbit``, ``EphemerisOrbit``):
            its ``position(t)``.
        moment: the dipole ``(..., 3)``, A m^2, body components (a residual dipole, or a
            commanded one held constant); may carry the ensemble's batch axes.

    Raises:
        ValueError: for a moment that is not finite or not 3-vectors.

    >>> import jax.numpy as jnp, attjax as aj
    >>> field, orbit = aj.DipoleField("2025-01-01"), aj.CircularOrbit(6.9e6)
    >>> torque = MagneticDipole(field, orbit, jnp.array([0.0, 0.0, 0.01]))
    >>> s = aj.QuaternionState(jnp.zeros(3), jnp.array([0.0, 0.0, 0.0, 1.0]))
    >>> tau = torque(0.0, s, aj.Dynamics(aj.Inertia(0.03, 0.03, 0.01)))
    >>> bool(1e-8 < float(jnp.linalg.norm(tau)) < 1e-6), float(tau[2])  # N m; none about the dipole
    (True, 0.0)
    """

    field: object = static_functions()
    orbit: object = None
    moment: object = None
    event_ndim: ClassVar = {"field": None, "orbit": None, "moment": 1}
    reads_rates: ClassVar[bool] = False
    # the field costs more than the step: with IGRF at degree 13, 10,000 bodies x 600 steps,
    # 1 compiles in 6.4 s and runs at 3.3e7 body-steps/s, 2 in 9.7 s at 3.0e7 (measured)
    max_unroll: ClassVar[int] = 1

    def __post_init__(self):
        _check_field_and_orbit(self)
        values = concrete(self.moment)
        if values is not None:
            check_last_axis("MagneticDipole.moment", values[0], 3)
            check_finite("MagneticDipole.moment", values[0])
        batch_shape_of(self)

    def body_field(self, t, q):
        """The field ``B_body`` ``(..., 3)``, T, in body components at the times ``t`` ``(...)``
        and unit attitudes ``q`` ``(..., 4)``."""
        return jnp.stack(_body_field(self.field, self.orbit, t, components(q)), -1)

    def rows(self, inertia):
        return _MagneticDipoleRows(self)

    def __call__(self, t, state, args):
        return jnp.stack(self.rows(None)(t, None, _unit(state.q)), -1)


def conducting_sphere(radius, conductivity):
    """The magnetic tensor ``M`` ``(3, 3)`` (A m^2 per rad/s per T) of a solid conducting sphere
    of ``radius`` (m) and ``conductivity`` (S/m), rotating slowly in a uniform field:
    ``(2 pi / 15) sigma R^5 I``.

    The low-frequency limit (the induced field neglected). The motional field of a sphere
    spinning at ``omega`` across ``B`` is ``(omega x r) x B``; with the charge that keeps the
    current inside the sphere, the current is ``sigma omega B / 2 (z, 0, -x)`` (``omega`` along
    ``z``, ``B`` along ``x``). It dissipates ``P = (2 pi / 15) sigma omega^2 B^2 R^5``, which
    is ``omega . tau`` for the model's torque ``tau = -M B^2 omega``. (Hertz, 1880; the same
    derivation for a hollow sphere is in Youngquist et al., *Am. J. Phys.* 84, 181, 2016.)

    Arguments:
        radius: m.
        conductivity: S/m (aluminium: about 3.5e7).

    Returns:
        ``M``, ``(3, 3)``.

    >>> float(conducting_sphere(1.0, 15 / (2 * np.pi))[0, 0])
    1.0
    """
    return (2 * np.pi / 15) * conductivity * radius**5 * np.eye(3)


class _EddyCurrentRows:
    """``EddyCurrentDamping`` on component rows."""

    def __init__(self, model):
        self.field, self.orbit = model.field, model.orbit
        self.tensor = jnp.asarray(model.tensor)

    def __call__(self, t, omega, q):
        B = _body_field(self.field, self.orbit, t, q)
        u = cross_components(omega, B)  # omega x B
        M = self.tensor
        m = tuple(sum(M[..., i, j] * u[j] for j in range(3)) for i in range(3))
        return cross_components(m, B)


@pytree_dataclass
class EddyCurrentDamping(AbstractTorque):
    """The eddy-current torque on a conducting body spinning in a magnetic field: the induced
    moment ``m = M (omega x B)`` and the torque ``tau = m x B`` (body components), with ``M`` the
    body's magnetic tensor (Ortiz Gomez and Walker, "Eddy currents applied to de-tumbling of
    space debris", *Acta Astronautica* 114, 34-53, 2015; ``conducting_sphere`` gives a solid
    sphere's).

    ``omega`` is the body's inertial rate: the field's own change along the orbit (a rotation
    at about the orbital rate) is neglected against the body's spin. For a positive
    semi-definite ``M`` in a uniform field the torque only removes kinetic energy:
    ``omega . tau = -(omega x B) . M (omega x B) <= 0``. It reads the rates, so the splittings
    kick with it to first order only.

    Arguments:
        field: a field model ``field(t, r) -> (..., 3)`` T (``IGRF``, ``DipoleField``, or a
            function of your own).
        orbit: the spacecraft's orbit (its ``position(t)``).
        tensor: ``M`` ``(..., 3, 3)``, A m^2 s / T, symmetric positive semi-definite; may carry
            the ensemble's batch axes.

    Raises:
        ValueError: for a tensor that is not finite, not ``(..., 3, 3)``, not symmetric, or not
            positive semi-definite.

    >>> import jax.numpy as jnp, attjax as aj
    >>> uniform = lambda t, r: jnp.array([3e-5, 0.0, 0.0])  # T
    >>> damping = EddyCurrentDamping(uniform, aj.CircularOrbit(7e6), conducting_sphere(0.5, 3.5e7))
    >>> s = aj.QuaternionState(jnp.array([0.0, 0.0, 0.1]), jnp.array([0.0, 0.0, 0.0, 1.0]))
    >>> tau = damping(0.0, s, aj.Dynamics(aj.Inertia(141.0, 141.0, 141.0)))
    >>> f"{float(tau[2]):.3e}", float(tau[0])  # -M B^2 omega, about the spin axis only
    ('-4.123e-05', 0.0)
    """

    field: object = static_functions()
    orbit: object = None
    tensor: object = None
    event_ndim: ClassVar = {"field": None, "orbit": None, "tensor": 2}
    reads_rates: ClassVar[bool] = True
    max_unroll: ClassVar[int] = 1  # as MagneticDipole's

    def __post_init__(self):
        _check_field_and_orbit(self)
        values = concrete(self.tensor)
        if values is None:
            return
        M = values[0]
        if M.ndim < 2 or M.shape[-2:] != (3, 3):
            raise ValueError(f"EddyCurrentDamping.tensor must have shape (..., 3, 3), got {M.shape}")
        check_finite("EddyCurrentDamping.tensor", M)
        if not np.allclose(M, np.swapaxes(M, -1, -2), rtol=1e-12, atol=1e-12 * np.abs(M).max()):
            raise ValueError(f"EddyCurrentDamping.tensor must be symmetric, got {M.tolist()}")
        lowest = np.linalg.eigvalsh(M).min()
        if lowest < -1e-12 * max(np.abs(M).max(), 1e-300):
            raise ValueError(
                "EddyCurrentDamping.tensor must be positive semi-definite (it dissipates), got an "
                f"eigenvalue {lowest:g}"
            )
        batch_shape_of(self)

    def rows(self, inertia):
        return _EddyCurrentRows(self)

    def __call__(self, t, state, args):
        omega = components(jnp.asarray(state.omega))
        return jnp.stack(self.rows(None)(t, omega, _unit(state.q)), -1)
