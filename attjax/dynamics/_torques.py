"""External torques: the torque protocol, gravity gradient, constant torques, torque histories.

A torque is any callable ``torque(t, state, args) -> (3,)``, body-frame components, written
for one body: ``state`` is the body's ``QuaternionState`` (``omega`` ``(3,)``, ``q`` ``(4,)``)
whatever representation is integrated, ``t`` the time (s) and ``args`` the body's
``Dynamics`` (``args.inertia`` and so on). attjax batches it with ``jax.vmap``.

- A plain function is static: it is part of the compiled program (a new function
  compiles anew) and cannot be differentiated with respect to anything it closes over.
- A pytree object with ``__call__`` (the built-ins here, a ``functools.partial`` of arrays,
  an ``equinox.Module``) is traced: its arrays can be batched by ``vmap`` and
  differentiated. The built-ins' fields may also carry the ensemble's batch axes.
- A torque that derives from a potential ``V(t, attitude)`` (``tau = -dV/dtheta``) may
  offer ``potential(t, state, args) -> ()``: the Andoyer representation then adds ``V`` to
  its Hamiltonian. Others enter Andoyer's equations through the momentum (see
  ``AndoyerState``).

Speed: a torque model derives from ``AbstractTorque``. Its optional ``rows(inertia)`` gives
its formula on the component rows the propagator keeps (each component its own ``(n,)``
array), which XLA compiles into the step's loops; the built-ins all have one. A torque
without it (a plain function, or a model that does not offer ``rows``) is ``vmap``-ed
instead: measured, about ten times slower per step and several seconds longer to compile,
so the loop around it is not unrolled. ``reads_rates`` declares whether the torque depends
on ``omega``: the splittings' kick is exact (and symplectic) only for torques that do not.

A measured torque (thrusters, magnetorquers) given as samples is a ``TorqueHistory``.
Torques add: ``GravityGradient(orbit) + ConstantTorque(body=...) + my_function``, or a
list. Gravity gradient takes any orbit (``attjax.environment``): circular, Keplerian (with
J2's drift), or one of your own with ``position(t)`` and ``mu``.
"""

import abc
from collections.abc import Callable, Sequence
from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from ..base._checks import (
    broadcast_batch,
    check_finite,
    check_increasing,
    check_last_axis,
    concrete,
)
from ..base._pytree import (
    batch_shape_of,
    flatten_batch,
    is_pytree,
    pytree_dataclass,
    static_functions,
    unchecked,
)
from ..base._spline import CubicSpline, spline_second_derivatives
from ..environment._orbits import CircularOrbit
from ..typing import FloatArray, Times, Vector3
from ._rotations import components, rotate_components
from ._state import attitude_matrix, body_rates
from ._tensor import InertiaTerms


class AbstractTorque(abc.ABC):
    """Base of torque models: ``torque(t, state, args) -> (3,)`` for one body.

    ``state`` is the body's ``QuaternionState`` (``omega`` ``(3,)``, ``q`` ``(4,)``) whatever
    representation is integrated, ``t`` the time (s) and ``args`` the body's ``Dynamics``
    (``args.inertia`` and so on); the torque is in body components, N m. Adding torques makes
    a ``TorqueSum``. A model that is a pytree (``attjax.pytree_dataclass``) has its arrays
    traced, batched and differentiated; one that is not is part of the compiled program.

    Declared by a subclass:

    - ``reads_rates`` (class attribute, default ``True``): whether the torque depends on
      ``omega``. ``False`` lets a splitting kick it exactly.
    - ``rows(inertia)`` (optional): the fast path, ``f(t, omega, q) -> (tau_x, tau_y, tau_z)``
      on component tuples of ``(n,)`` rows (``q`` unit, ``inertia`` offering ``times(v)``,
      ``J v``, and ``cross_times(v)``, ``v x J v``, on component tuples). Without it the
      torque is ``vmap``-ed over the bodies.
    - ``potential(t, state, args) -> ()`` (optional): for a conservative torque, ``V`` with
      ``tau = -dV/dtheta``, which the Andoyer representation adds to its Hamiltonian.
    - ``max_unroll`` (class attribute, default ``None``: the representation's choice): the most
      steps the loop may unroll with this torque. A torque that costs more than the step
      itself (a field model along an orbit) sets 1: unrolling then doubles the compilation
      and gains nothing.

    >>> import jax.numpy as jnp, attjax as aj
    >>> class Damper(aj.AbstractTorque):
    ...     def __call__(self, t, state, args):
    ...         return -1e-3 * state.omega
    >>> s0 = aj.QuaternionState(jnp.array([0.1, 0.0, 0.0]), jnp.array([0.0, 0, 0, 1]))
    >>> sol = aj.propagate(s0, aj.Inertia(1.0, 2.0, 2.5), dt=1.0, n_steps=100, torque=Damper())
    >>> round(float(sol.ys.omega[-1, 0]), 6)  # exp(-0.1) of the rate
    0.090484
    """

    reads_rates: ClassVar[bool] = True
    max_unroll: ClassVar[int | None] = None

    @abc.abstractmethod
    def __call__(self, t, state, args):
        """The torque on one body at ``t``, ``(3,)`` body components."""

    def rows(self, inertia):
        """The torque on component rows, or ``None`` (the default: ``vmap``-ed)."""
        return None

    def __add__(self, other):
        return TorqueSum((self, other))

    def __radd__(self, other):
        return TorqueSum((other, self))


def _name(term):
    return getattr(term, "__name__", None) or type(term).__name__


@pytree_dataclass
class TorqueSum(AbstractTorque):
    """The sum of several torques (models or plain functions), itself a torque.

    ``a + b`` of two torque models makes one; ``propagate(..., torque=[a, b])`` too.

    Arguments:
        terms: the torques, each ``torque(t, state, args) -> (3,)``.

    >>> total = ConstantTorque(body=[0.0, 0.0, 1e-6]) + ConstantTorque(body=[1e-6, 0.0, 0.0])
    >>> len(total.terms)
    2
    """

    terms: Sequence[Callable] = static_functions(
        ()
    )  # plain functions static, models traced; a tuple once built

    def __post_init__(self):
        flat = []
        for term in self.terms:
            if isinstance(term, TorqueSum):
                flat.extend(term.terms)
            elif term is not None:
                if not callable(term):
                    raise TypeError(f"a torque must be callable as torque(t, state, args), got {term!r}")
                flat.append(term)
        object.__setattr__(self, "terms", tuple(flat))

    @property
    def reads_rates(self):
        return any(reads_rates(term) for term in self.terms)

    def __call__(self, t, state, args):
        return sum(term(t, state, args) for term in self.terms)

    @property
    def batch_shape(self):
        return broadcast_batch({_name(term): batch_shape_of(term) for term in self.terms})

    def flatten_batch(self, batch, n):
        """``(rows, axes)`` (see ``_pytree.flatten_batch``); a static term stands for itself in both."""
        pairs = [flatten_batch(term, batch, n) if is_pytree(term) else (term, term) for term in self.terms]
        return sum_of(p[0] for p in pairs), sum_of(p[1] for p in pairs)


def sum_of(terms):
    """A ``TorqueSum`` of ``terms`` as they are (no checks: the axes trees of ``flatten_batch``)."""
    return unchecked(TorqueSum, terms=tuple(terms))


def reads_rates(term):
    """Whether a torque may depend on ``omega``: as declared by a model, always for a function."""
    return not isinstance(term, AbstractTorque) or term.reads_rates


def has_rows(term):
    """Whether a torque offers the fast path on component rows (overrides ``rows``)."""
    return isinstance(term, AbstractTorque) and type(term).rows is not AbstractTorque.rows


def as_torque(torque):
    """``None``, or the torque(s) given as one ``TorqueSum``."""
    if torque is None:
        return None
    terms = torque if isinstance(torque, list | tuple) else (torque,)
    total = TorqueSum(terms)
    return total if total.terms else None


def _orbit_plane(orbit):
    """The inertial unit vectors ``P`` (``u = 0``, the ascending node) and ``Q`` (``u = 90 deg``),
    as component tuples: ``r_hat(t) = cos u P + sin u Q``."""
    co, so = jnp.cos(orbit.raan), jnp.sin(orbit.raan)
    ci, si = jnp.cos(orbit.inclination), jnp.sin(orbit.inclination)
    return (co, so, jnp.zeros_like(co)), (-so * ci, co * ci, si)


class _GravityGradientRows:
    """``GravityGradient`` on component rows: ``direction(t, q)`` gives ``c = A r_hat`` and the
    scale ``3 mu / |r|^3``. On a circular orbit from its argument of latitude, with the constant
    scale ``3 n^2`` (the orbit's constants computed once per run); on any other from its
    position, with the actual ``|r|`` at each ``t``."""

    def __init__(self, model, inertia):
        orbit = model.orbit
        self.inertia, self.orbit = inertia, orbit
        self.circular = isinstance(orbit, CircularOrbit)
        if self.circular:
            self.n, self.u0 = orbit.mean_motion, jnp.asarray(orbit.arg_lat0)
            self.scale = 3 * self.n**2
            self.P, self.Q = _orbit_plane(orbit)

    def direction(self, t, q):
        """``(c, scale)``: the body components of the direction from the Earth's centre, and the
        torque's scale ``3 mu / |r|^3``."""
        if self.circular:
            u = self.u0 + self.n * t
            cu, su = jnp.cos(u), jnp.sin(u)
            r = tuple(cu * p + su * x for p, x in zip(self.P, self.Q, strict=True))
            return rotate_components(q, r), self.scale
        r = self.orbit.position(t)
        r = tuple(r[..., k] for k in range(3))
        inverse = 1 / jnp.sqrt(sum(x * x for x in r))
        return rotate_components(q, tuple(x * inverse for x in r)), 3 * self.orbit.mu * inverse**3

    def __call__(self, t, omega, q):
        c, scale = self.direction(t, q)
        return tuple(scale * x for x in self.inertia.cross_times(c))

    def potential(self, t, q):
        c, scale = self.direction(t, q)
        return 0.5 * scale * sum(a * b for a, b in zip(c, self.inertia.times(c), strict=True))


@pytree_dataclass
class GravityGradient(AbstractTorque):
    """The gravity-gradient torque of a point-mass central body, on any orbit.

    ``tau = 3 mu / |r|^3 c x (J c)``, with ``c = A r_hat`` the body components of the direction
    from the centre, ``|r|`` the orbit's actual radius at ``t`` and ``J`` the body's inertia
    (from ``args``); on a ``CircularOrbit`` the scale is ``3 n^2``. Conservative at each ``t``:
    its potential is ``V = 3/2 mu / |r|^3 c . J c``, and on a circular orbit ``jacobi_integral``
    is conserved.

    Arguments:
        orbit: a ``CircularOrbit``, a ``KeplerOrbit``, or any pytree with ``position(t)`` (m,
            inertial, ``(..., 3)``) and ``mu``. Its elements may be batched, one orbit per body.

    >>> import jax.numpy as jnp, attjax as aj
    >>> gg = GravityGradient(CircularOrbit(7.0e6))
    >>> s = aj.QuaternionState(jnp.zeros(3), jnp.array([0.0, 0.0, 0.3826834, 0.9238795]))  # 45 deg about z
    >>> tau = gg(0.0, s, aj.Dynamics(aj.Inertia(1.0, 2.0, 2.5)))  # 3 n^2 (Iy - Ix) c_x c_y about z
    >>> f"{float(tau[2]):.4e}", bool((tau[:2] == 0).all())
    ('-1.7432e-06', True)
    """

    orbit: object
    event_ndim: ClassVar = {"orbit": None}
    reads_rates: ClassVar[bool] = False

    def __post_init__(self):
        if not (callable(getattr(self.orbit, "position", None)) and hasattr(self.orbit, "mu")):
            raise TypeError(
                "GravityGradient needs an orbit (CircularOrbit, KeplerOrbit, or one with position(t) "
                f"and mu), got {type(self.orbit).__name__}"
            )

    def rows(self, inertia):
        return _GravityGradientRows(self, inertia)

    def __call__(self, t, state, args):
        fast = self.rows(InertiaTerms(args.inertia))
        return jnp.stack(fast(t, None, _unit(state.q)), -1)

    def potential(self, t, state, args):
        return self.rows(InertiaTerms(args.inertia)).potential(t, _unit(state.q))


def _unit(q):
    q = jnp.asarray(q)
    return components(q / jnp.linalg.norm(q, axis=-1, keepdims=True))


class _ConstantTorqueRows:
    def __init__(self, model):
        self.body = None if model.body is None else components(model.body)
        self.inertial = None if model.inertial is None else components(model.inertial)

    def __call__(self, t, omega, q):
        total = (0.0, 0.0, 0.0)
        if self.body is not None:
            total = self.body
        if self.inertial is not None:
            total = tuple(a + b for a, b in zip(total, rotate_components(q, self.inertial), strict=True))
        return total


@pytree_dataclass
class ConstantTorque(AbstractTorque):
    """A constant torque, fixed in the body, fixed in inertial space, or both (they add).

    Arguments:
        body: ``(..., 3)``, body components, N m; leading axes are the ensemble's batch.
        inertial: ``(..., 3)``, inertial components, rotated into the body at each instant.

    Raises:
        ValueError: for neither given, values that are not finite, or a last axis other than 3.

    >>> import jax.numpy as jnp, attjax as aj
    >>> s = aj.QuaternionState(jnp.zeros(3), jnp.array([0.0, 0.0, 1.0, 0.0]))  # 180 deg about z
    >>> ConstantTorque(inertial=[1.0, 0.0, 0.0])(0.0, s, None).tolist()
    [-1.0, 0.0, 0.0]
    """

    body: object = None
    inertial: object = None
    event_ndim: ClassVar = {"body": 1, "inertial": 1}
    reads_rates: ClassVar[bool] = False

    def __post_init__(self):
        if self.body is None and self.inertial is None:
            raise ValueError("ConstantTorque needs body=... or inertial=... components")
        for field in ("body", "inertial"):
            value = getattr(self, field)
            if value is None:
                continue
            if isinstance(value, list | tuple):
                value = jnp.asarray(value)
                object.__setattr__(self, field, value)
            check_last_axis(f"ConstantTorque.{field}", value, 3)
            values = concrete(value)
            if values is not None:
                check_finite(f"ConstantTorque.{field}", values[0])
        batch_shape_of(self)

    def rows(self, inertia):
        return _ConstantTorqueRows(self)

    def __call__(self, t, state, args):
        tau = self.rows(None)(t, None, _unit(state.q))
        return jnp.stack(jnp.broadcast_arrays(*tau), -1) * jnp.ones_like(jnp.asarray(state.omega))


class _TorqueHistoryRows:
    def __init__(self, model):
        self.spline = CubicSpline(model.t, model.values, model.second_derivatives)

    def __call__(self, t, omega, q):
        return components(self.spline(t))


@pytree_dataclass
class TorqueHistory(AbstractTorque):
    """A body torque known as samples, interpolated by the not-a-knot cubic spline.

    The spline is twice continuously differentiable, so RK4 keeps its order; it is exact for
    cubics, and holds the end values outside the samples.

    Arguments:
        t: ``(n,)`` increasing sample times, s.
        values: ``(..., n, 3)``, body components, N m; leading axes are the ensemble's batch.
        second_derivatives: the spline's, computed from the samples when not given.

    Raises:
        ValueError: for traced samples (the spline is set from concrete ones), fewer than 2
            times, times that are not finite or do not increase, values that are not finite,
            or values whose shape is not ``(..., n, 3)``.

    >>> import jax.numpy as jnp, attjax as aj
    >>> t = jnp.array([0.0, 10.0, 20.0, 40.0])
    >>> tau = TorqueHistory(t, jnp.stack([1e-6 * t, 0 * t, 0 * t], -1))
    >>> s = aj.QuaternionState(jnp.zeros(3), jnp.array([0.0, 0, 0, 1]))
    >>> [round(float(x), 12) for x in tau(15.0, s, None)]
    [1.5e-05, 0.0, 0.0]
    """

    t: object
    values: object
    second_derivatives: object = None
    event_ndim: ClassVar = {"t": None, "values": 2, "second_derivatives": 2}
    reads_rates: ClassVar[bool] = False

    def __post_init__(self):
        t, values = concrete(self.t), concrete(self.values)
        if t is None or values is None:
            raise ValueError("TorqueHistory needs concrete samples (its spline is set from them), not traced")
        t, values = np.asarray(t[0], float), np.asarray(values[0], float)
        if t.ndim != 1 or len(t) < 2:
            raise ValueError(f"TorqueHistory.t must be 1-D with at least 2 samples, got shape {t.shape}")
        check_finite("TorqueHistory.t", t)
        check_increasing("TorqueHistory.t", "t", t)
        if values.shape[-2:] != (len(t), 3):
            raise ValueError(
                f"TorqueHistory.values must have shape (..., {len(t)}, 3), one torque per time, "
                f"got {values.shape}"
            )
        check_finite("TorqueHistory.values", values)
        object.__setattr__(self, "t", jnp.asarray(t))
        object.__setattr__(self, "values", jnp.asarray(values))
        if self.second_derivatives is None:
            object.__setattr__(self, "second_derivatives", jnp.asarray(spline_second_derivatives(t, values)))

    def rows(self, inertia):
        return _TorqueHistoryRows(self)

    def __call__(self, t, state, args):
        return CubicSpline(self.t, self.values, self.second_derivatives)(t) * jnp.ones_like(
            jnp.asarray(state.omega)
        )


def jacobi_integral(state, inertia, orbit, t: Times, rotor_momentum: Vector3 | None = None) -> FloatArray:
    """The Jacobi integral of attitude motion under gravity gradient on a circular orbit.

    ``E = 1/2 w_r . J w_r + 3/2 n^2 c3 . J c3 - 1/2 n^2 c2 . J c2``, with ``w_r = omega - n c2``,
    ``c2 = A h_hat`` and ``c3 = A r_hat``: conserved (where ``T + V`` is not) because the problem
    is autonomous in the rotating orbit frame.

    Arguments:
        state: any state, batch axes first, then time axes matching ``t``.
        inertia: an ``Inertia`` or ``InertiaTensor``.
        orbit: the ``CircularOrbit`` of the ``GravityGradient``.
        t: the states' times, s.
        rotor_momentum: must be None: the integral is a rigid body's.

    Returns:
        ``(*batch,)``, in energy units (J with kg m^2).

    Raises:
        TypeError: for an orbit that is not circular (the integral is not conserved on others).
        ValueError: for a rotor momentum, which changes the integral.

    >>> import jax.numpy as jnp, attjax as aj
    >>> orbit = CircularOrbit(7.0e6)
    >>> s = aj.QuaternionState(jnp.array([0.0, -float(orbit.mean_motion), 0.0]), jnp.array([0.0, 0, 0, 1]))
    >>> float(jacobi_integral(s, aj.Inertia(1.0, 2.0, 2.5), orbit, 0.0)) > 0
    True
    """

    if not isinstance(orbit, CircularOrbit):
        raise TypeError(f"jacobi_integral is conserved on a CircularOrbit only, got {type(orbit).__name__}")
    if rotor_momentum is not None:
        raise ValueError("jacobi_integral is for rigid bodies; a rotor momentum changes the integral")
    A = attitude_matrix(state, inertia)
    omega = body_rates(state, inertia)
    n = orbit.mean_motion[..., None]
    c2 = jnp.einsum("...ij,...j->...i", A, orbit.normal())
    c3 = jnp.einsum("...ij,...j->...i", A, orbit.radial(t))
    quad = lambda v: jnp.sum(v * inertia.angular_momentum(v), axis=-1)  # noqa: E731
    return 0.5 * quad(omega - n * c2) + 1.5 * n[..., 0] ** 2 * quad(c3) - 0.5 * n[..., 0] ** 2 * quad(c2)


def check_torque_output(term, tau, n):
    """``ValueError`` naming the torque when its (vmapped) output is not ``(n, 3)``."""
    shape = np.shape(tau)
    if shape != (n, 3):
        raise ValueError(
            f"torque {_name(term)} must return body-frame components of shape (3,) per body, "
            f"got shape {shape[1:] if len(shape) and shape[0] == n else shape}"
        )
