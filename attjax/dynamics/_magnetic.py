"""Magnetic torques: a dipole fixed in the body in a geomagnetic field along an orbit."""

from typing import ClassVar

import jax.numpy as jnp

from ..base._checks import check_finite, check_last_axis, concrete
from ..base._pytree import batch_shape_of, pytree_dataclass
from ._rotations import components, cross_components, rotate_components
from ._torques import AbstractTorque, _unit


class _MagneticDipoleRows:
    """``MagneticDipole`` on component rows: the field along the orbit once per stage time."""

    def __init__(self, model):
        self.field, self.orbit, self.moment = model.field, model.orbit, components(model.moment)

    def __call__(self, t, omega, q):
        B = self.field(t, self.orbit.position(t))
        return cross_components(self.moment, rotate_components(q, components(B)))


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

    field: object
    orbit: object
    moment: object
    event_ndim: ClassVar = {"field": None, "orbit": None, "moment": 1}
    reads_rates: ClassVar[bool] = False

    def __post_init__(self):
        if not callable(self.field):
            raise TypeError(
                f"MagneticDipole.field must be a field model field(t, r), got {type(self.field).__name__}"
            )
        if not callable(getattr(self.orbit, "position", None)):
            raise TypeError(f"MagneticDipole.orbit must have position(t), got {type(self.orbit).__name__}")
        values = concrete(self.moment)
        if values is not None:
            check_last_axis("MagneticDipole.moment", values[0], 3)
            check_finite("MagneticDipole.moment", values[0])
        batch_shape_of(self)

    def rows(self, inertia):
        return _MagneticDipoleRows(self)

    def __call__(self, t, state, args):
        return jnp.stack(self.rows(None)(t, None, _unit(state.q)), -1)
