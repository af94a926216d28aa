"""What drives a body (``Dynamics``), Euler's equations with torques and rotors, and
``vector_field``: the right-hand side ``f(t, y, args)`` of any representation.

Euler's equations of a gyrostat under an external torque, in body axes:

    J omega' = tau - omega x (J omega + h) - h'

with ``J`` the inertia (``Inertia``: principal moments, or ``InertiaTensor``), ``h`` the rotor
momentum (a constant or a function of time, whose ``h'`` comes from ``jax.jvp``) and
``tau`` the sum of the torques. The torque-free, rotor-free principal case is exactly the
classical ``omega' = ((Iy - Iz)/Ix q r, ...)``, with its coefficients computed once per run.
"""

from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ..base._checks import broadcast_batch, check_finite, check_last_axis, concrete
from ..base._pytree import flatten_batch, pytree_dataclass, static_functions, unchecked
from ..typing import Vector3
from ._inertia import Inertia, euler_coefficients, euler_equations, validate_inertia
from ._rotations import components, cross_components
from ._state import from_rows, representation_of, to_rows
from ._tensor import InertiaTensor, InertiaTerms
from ._torques import as_torque, check_torque_output, has_rows


@pytree_dataclass
class Dynamics:
    """What drives the rotation of a body: a pytree, the ``args`` of every right-hand side.

    Array fields may carry the ensemble's batch axes; they broadcast with the state's.

    Arguments:
        inertia: an ``Inertia`` (principal moments) or an ``InertiaTensor``.
        torque: None, one torque (``torque(t, state, args) -> (3,)``: a built-in model such as
            ``GravityGradient`` or a function of your own) or a list of them.
        rotor_momentum: None, the internal angular momentum ``h`` of the wheels in body
            components (``(..., 3)``, constant), or a function ``h(t) -> (..., 3)`` (its
            derivative ``h'`` is taken by autodiff).

    Raises:
        TypeError: for an inertia of another type, or a torque that is not callable.
        ValueError: for a rotor momentum of the wrong shape.

    >>> import attjax as aj
    >>> args = aj.Dynamics(aj.Inertia(1.0, 2.0, 2.5), rotor_momentum=[0.0, 0.0, 0.1])
    >>> args.batch_shape
    ()
    """

    inertia: Inertia | InertiaTensor
    torque: Callable | Sequence[Callable] | None = None  # a TorqueSum once built
    rotor_momentum: Vector3 | Callable | None = static_functions()  # a function of t is static

    def __post_init__(self):
        validate_inertia(self.inertia)
        object.__setattr__(self, "torque", as_torque(self.torque))
        object.__setattr__(self, "rotor_momentum", _rotor(self.rotor_momentum))
        broadcast_batch(self.batch_shapes)  # the parts' batch shapes must broadcast

    @property
    def batch_shapes(self):
        """``{"inertia": ..., "torque": ..., "rotor_momentum": ...}``: the batch shape of each part given."""
        shapes = {"inertia": self.inertia.batch_shape}
        if self.torque is not None:
            shapes["torque"] = self.torque.batch_shape
        if self.rotor_momentum is not None and not callable(self.rotor_momentum):
            shapes["rotor_momentum"] = np.shape(self.rotor_momentum)[:-1]
        return shapes

    @property
    def batch_shape(self):
        return broadcast_batch(self.batch_shapes)

    def flatten_batch(self, batch, n):
        """``(rows, axes)``: this ``Dynamics`` laid out for ``n`` bodies (see ``_pytree``)."""
        inertia, inertia_axes = flatten_batch(self.inertia, batch, n)
        torque, torque_axes = (None, None) if self.torque is None else self.torque.flatten_batch(batch, n)
        h, h_axes = self.rotor_momentum, None
        if h is not None and not callable(h):
            h = jnp.asarray(h)
            if h.shape[:-1] != ():
                h, h_axes = jnp.broadcast_to(h, (*batch, 3)).reshape(n, 3), 0
        if callable(h):
            h_axes = h  # static: the axes tree must carry it too
        return unchecked_dynamics(inertia, torque, h), unchecked_dynamics(inertia_axes, torque_axes, h_axes)


def unchecked_dynamics(inertia, torque, rotor_momentum):
    """A ``Dynamics`` built without validation (the torque already a ``TorqueSum`` or ``None``)."""
    return unchecked(Dynamics, inertia=inertia, torque=torque, rotor_momentum=rotor_momentum)


def as_dynamics(args, torque=None, rotor_momentum=None):
    """A ``Dynamics`` from a ``Dynamics`` or an inertia (plus the torque and rotor momentum)."""
    if isinstance(args, Dynamics):
        if torque is not None or rotor_momentum is not None:
            raise ValueError("give torque and rotor_momentum inside the Dynamics, or an inertia with them")
        return args
    return Dynamics(args, torque=torque, rotor_momentum=rotor_momentum)


def _rotor(h):
    if h is None or callable(h):
        return h
    if isinstance(h, list | tuple):
        h = jnp.asarray(h)
    check_last_axis("rotor_momentum", h, 3)
    values = concrete(h)
    if values is not None:
        check_finite("rotor_momentum", values[0])
    return h


def _rows(x, batch, n):
    """Components of ``x`` ``(..., 3)`` (a rotor function's value): scalars when unbatched,
    else broadcast to ``batch`` and flattened to ``(n,)`` rows."""
    x = jnp.asarray(x)
    if x.shape[:-1] != ():
        x = jnp.broadcast_to(x, (*batch, 3)).reshape(n, 3)
    return components(x)


class EulerTerms:
    """Euler's equations for one run on ``n`` bodies in component rows, everything that
    does not change in the loop computed once (built inside the compiled program).

    ``omega_dot(t, omega, quaternion, body_state)``: ``omega`` a ``(p, q, r)`` tuple of
    ``(n,)`` arrays; ``quaternion()`` the attitude as a component tuple and ``body_state()``
    the body's ``QuaternionState`` with stacked ``(n, 3)``, ``(n, 4)`` fields, called only
    when a torque needs them (the built-ins' ``rows`` and the ``vmap``-ed others).
    """

    def __init__(self, dynamics, axes, batch, n):
        self.dynamics, self.axes, self.batch, self.n = dynamics, axes, batch, n
        self.inertia = InertiaTerms(dynamics.inertia)
        self.free = dynamics.torque is None and dynamics.rotor_momentum is None
        if self.inertia.principal:
            self.coefficients = euler_coefficients(dynamics.inertia)
        self.torques = TorqueTerms.of(dynamics, axes, n, self.inertia)

    def rotor(self, t):
        """``(h, h')`` at ``t`` as component tuples, or ``(None, None)``."""
        h = self.dynamics.rotor_momentum
        if h is None:
            return None, None
        if not callable(h):
            return components(h), None  # already laid out by Dynamics.flatten_batch
        t = jnp.asarray(t)
        value, rate = jax.jvp(h, (t,), (jnp.ones_like(t),))
        if np.shape(value)[-1:] != (3,):
            raise ValueError(f"rotor_momentum(t) must return shape (..., 3), got shape {np.shape(value)}")
        return _rows(value, self.batch, self.n), _rows(rate, self.batch, self.n)

    @property
    def kick_uses_rates(self):
        """Whether ``kick_rate`` depends on ``omega``: a rotor's ``omega x h`` does, and so does a
        torque that declares ``reads_rates`` (a function of one's own may); the built-in torques
        depend on the attitude and time only."""
        torque = self.dynamics.torque
        return self.dynamics.rotor_momentum is not None or (torque is not None and torque.reads_rates)

    def kick_rate(self, t, omega, quaternion, body_state):
        """``J^-1 (tau - omega x h - h')``: ``omega'`` from all but the free rigid body (the
        splittings' kick), as a component tuple, or ``None`` when torque-free and rotor-free."""
        drive = self.drive(t, omega, quaternion, body_state)
        return None if drive is None else self.inertia.inverse_times(drive)

    def drive(self, t, omega, quaternion, body_state):
        """``tau - omega x h - h'`` as a component tuple, or ``None`` when there is none."""
        tau = self.torques.torque(t, omega, quaternion, body_state) if self.torques else None
        h, h_rate = self.rotor(t)
        parts = [] if tau is None else [tau]
        if h is not None:
            parts.append(tuple(-x for x in cross_components(omega, h)))
        if h_rate is not None:
            parts.append(tuple(-x for x in h_rate))
        return tuple(sum(p) for p in zip(*parts, strict=True)) if parts else None

    def omega_dot(self, t, omega, quaternion, body_state):
        if self.free and self.inertia.principal:
            return euler_equations(omega, self.coefficients)
        drive = self.drive(t, omega, quaternion, body_state)
        if self.inertia.principal:
            # the rigid body's part as in the torque-free case, then (tau - omega x h - h') / I
            base = euler_equations(omega, self.coefficients)
            return tuple(b + c * k for b, c, k in zip(base, drive, self.inertia.inverse, strict=True))
        rhs = tuple(-x for x in self.inertia.cross_times(omega))
        if drive is not None:
            rhs = tuple(a + b for a, b in zip(rhs, drive, strict=True))
        return self.inertia.inverse_times(rhs)


class TorqueTerms:
    """Torques of one run on ``n`` bodies: the built-ins on component rows (their ``rows``),
    the others ``vmap``-ed over the bodies with each body's own ``Dynamics`` as ``args``."""

    def __init__(self, pairs, inertia, dynamics, axes, n):
        self.fast = [term.rows(inertia) for term, _ in pairs if has_rows(term)]
        self.vmapped = [(term, a) for term, a in pairs if not has_rows(term)]
        self.dynamics, self.axes, self.n = dynamics, axes, n

    @classmethod
    def of(cls, dynamics, axes, n, inertia, keep=lambda term: True):
        """The ``keep``-ing terms of ``dynamics.torque``, or ``None`` when there are none."""
        if dynamics.torque is None:
            return None
        pairs = [
            (term, a) for term, a in zip(dynamics.torque.terms, axes.torque.terms, strict=True) if keep(term)
        ]
        return cls(pairs, inertia, dynamics, axes, n) if pairs else None

    def torque(self, t, omega, quaternion, body_state):
        """The total torque as a component tuple; ``quaternion()`` and ``body_state()`` give the
        attitude as components and the stacked ``QuaternionState``, each made only if needed."""
        q = quaternion() if self.fast else None
        parts = [term(t, omega, q) for term in self.fast]
        if self.vmapped:
            parts.append(sum_torques(self.vmapped, t, body_state(), self.dynamics, self.axes, self.n))
        return tuple(sum(c) for c in zip(*parts, strict=True))

    def potential(self, t, quaternion, body_state):
        """The total potential ``(n,)`` of terms that have one."""
        q = quaternion() if self.fast else None
        total = sum(term.potential(t, q) for term in self.fast)
        if self.vmapped:
            total = total + sum_potentials(self.vmapped, t, body_state(), self.dynamics, self.axes)
        return total


def unroll_cap(dynamics, representation):
    """The most steps the loop may unroll for these dynamics: no cap torque-free and rotor-free
    with principal moments; else the representation's ``driven_unroll`` (2 for quaternions and
    ZXZ angles, 10-20% faster than 1 on torqued tensors at twice the compile time, while 5 gains
    1% more and 10 takes minutes to compile); 1 with a ``vmap``-ed torque; at most each
    torque's ``max_unroll``."""
    if dynamics.torque is None and dynamics.rotor_momentum is None and isinstance(dynamics.inertia, Inertia):
        return None
    if dynamics.torque is not None and not all(has_rows(term) for term in dynamics.torque.terms):
        return 1
    caps = [getattr(term, "max_unroll", None) for term in (dynamics.torque.terms if dynamics.torque else ())]
    return min([representation.driven_unroll, *(cap for cap in caps if cap is not None)])


def _per_body(method, terms, t, state, dynamics, axes):
    """Each ``(term, axes)``'s ``method`` (``None``: the call itself) vmapped over the bodies,
    with the body's own ``Dynamics`` as ``args``; the list of ``(term, result)``."""
    out = []
    for term, term_axes in terms:

        def one(s, dynamics, term):
            return (getattr(term, method) if method else term)(t, s, dynamics)

        if term_axes is term:  # a static function: closed over, not traced
            result = jax.vmap(lambda s, d, term=term: one(s, d, term), in_axes=(0, axes))(state, dynamics)
        else:
            result = jax.vmap(one, in_axes=(0, axes, term_axes))(state, dynamics, term)
        out.append((term, result))
    return out


def sum_torques(terms, t, state, dynamics, axes, n):
    """The total torque of ``(term, axes)`` pairs on ``n`` bodies (``state`` stacked), as a
    component tuple; each output is checked (at trace time) to be ``(3,)`` per body."""
    total = 0.0
    for term, tau in _per_body(None, terms, t, state, dynamics, axes):
        check_torque_output(term, tau, n)
        total = total + tau
    return tuple(total[:, i] for i in range(3))


def sum_potentials(terms, t, state, dynamics, axes):
    """The total potential ``(n,)`` of the ``(term, axes)`` pairs that have one."""
    return sum(v for _, v in _per_body("potential", terms, t, state, dynamics, axes))


def field_function(representation):
    """``vector_field``'s right-hand side ``f(t, y, args)`` of a state type (see ``_rhs``)."""
    rep = representation_of(unchecked_type(representation))

    def field(t, y, args):
        dynamics = as_dynamics(args)
        batch = broadcast_batch({"y": y.batch_shape, **dynamics.batch_shapes})
        n = int(np.prod(batch))
        dtype = jnp.result_type(*jax.tree_util.tree_leaves((y, dynamics)), float)
        y, dynamics = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), (y, dynamics))
        rows, axes = dynamics.flatten_batch(batch, n)
        terms = rep.prepare(rows, axes, batch, n)
        derivative = rep.derivative(jnp.asarray(t, dtype), to_rows(y, batch, n), terms)
        return from_rows(derivative, batch, time_axis=False)

    return field


def unchecked_type(cls):
    """A placeholder instance of a state type, for looking up its representation."""
    return object.__new__(cls)


def evaluate_rhs(state, args, t=0.0):
    """``dy/dt`` of ``state`` (any batch shape) as a state of the same type."""
    return field_function(type(state))(t, state, args)
