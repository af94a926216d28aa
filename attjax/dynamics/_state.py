"""Shared machinery of the state types: shape checks and the component-row layout.

A state's fields have shape ``(*batch, size)``, or ``(*batch,)`` where the size is
``None`` (one number per body, as the Andoyer variables). Right-hand sides are written once, by
unpacking components (``p, q, r = omega``), so that the same code runs on one body
(``(3,)`` arrays) and on the propagator's layout, where every component is its own
``(N,)`` array ("rows"): that layout is several times faster on CPU than a vmapped
stacked state.
"""

import dataclasses
import functools
from collections.abc import Callable
from typing import ClassVar

import jax.numpy as jnp
import numpy as np

from ..base._checks import broadcast_batch, check_finite, check_last_axis, concrete
from ..base._pytree import unchecked
from ..typing import Component, Field, Rows


class State:
    """Base of the state types: fields of shape ``(*batch, size)`` (``(*batch,)`` for size
    ``None``), sizes in ``component_sizes``.

    Construction validates concrete values (``validate``); JAX's unflattening does not.
    """

    component_sizes: ClassVar[dict] = {}

    def __post_init__(self):
        self.validate()

    def validate(self):
        validate_fields(self)

    @property
    def batch_shape(self):
        return batch_shape(self)

    def replace(self, **fields):
        """A copy with these fields replaced, not validated: for component rows (each field a
        tuple of ``(n,)`` arrays) inside a solver or an observer.

        >>> import attjax as aj
        >>> s = aj.QuaternionState([0.1, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
        >>> s.replace(omega=(0.2, 0.0, 0.0)).omega
        (0.2, 0.0, 0.0)
        """
        unknown = set(fields) - set(field_sizes(self))
        if unknown:
            raise TypeError(f"{type(self).__name__} has no field {', '.join(sorted(unknown))}")
        return unchecked(type(self), **{**{f: getattr(self, f) for f in field_sizes(self)}, **fields})


def field_sizes(state):
    """``{field: size of its last axis}`` of a state type."""
    return type(state).component_sizes


def batch_shape(state):
    """The broadcast batch shape of a state's fields (raising on a mismatch)."""
    name = type(state).__name__
    return broadcast_batch(
        {
            f"{name}.{f}": np.shape(getattr(state, f))[: None if size is None else -1]
            for f, size in field_sizes(state).items()
        }
    )


def validate_fields(state):
    """Lists (and numbers, for fields without a component axis) become arrays; shape checks
    always; finiteness checks on concrete values."""
    name = type(state).__name__
    for field, size in field_sizes(state).items():
        value = getattr(state, field)
        if isinstance(value, list | tuple) or (size is None and isinstance(value, int | float)):
            object.__setattr__(state, field, jnp.asarray(value))
    for field, size in field_sizes(state).items():
        if size is not None:
            check_last_axis(f"{name}.{field}", getattr(state, field), size)
    batch_shape(state)
    values = concrete(*(getattr(state, f) for f in field_sizes(state)))
    if values is not None:
        for field, v in zip(field_sizes(state), values, strict=True):
            check_finite(f"{name}.{field}", v)
    return values


def _split(x: Field, size: int | None) -> Rows | Component:
    return x if size is None else tuple(x[..., i] for i in range(size))


def _event(size):
    return () if size is None else (size,)


def broadcast_fields(state, batch, dtype=None):
    """The state's fields (as arrays of ``dtype``) broadcast to the batch shape ``batch``."""
    return [
        jnp.broadcast_to(jnp.asarray(getattr(state, f), dtype), (*batch, *_event(size)))
        for f, size in field_sizes(state).items()
    ]


def insert_time_axes(x, t, event_ndim=0):
    """Insert ``t.ndim`` axes before the last ``event_ndim`` axes of ``x`` (batch, time, event)."""
    x = jnp.asarray(x)
    axis = x.ndim - event_ndim
    return x.reshape(x.shape[:axis] + (1,) * t.ndim + x.shape[axis:])


def as_components(state):
    """Split every field along its last axis into a tuple of component arrays."""
    return unchecked(type(state), **{f: _split(getattr(state, f), n) for f, n in field_sizes(state).items()})


def to_rows(state, batch, n: int):
    """Broadcast to ``batch``, flatten to ``n`` bodies, split every component."""
    return as_components(
        unchecked(
            type(state),
            **{
                f: jnp.broadcast_to(getattr(state, f), (*batch, *_event(size))).reshape(n, *_event(size))
                for f, size in field_sizes(state).items()
            },
        )
    )


def from_rows(rows, batch, time_axis):
    """Inverse of ``to_rows``; rows of shape ``(n_time, n)`` gain the time axis."""
    out = {}
    for field, size in field_sizes(rows).items():
        x = getattr(rows, field)
        x = x if size is None else jnp.stack(x, axis=-1)  # (n_time, n, ...) or (n, ...)
        if time_axis:
            x = jnp.moveaxis(x, 0, 1)
        out[field] = x.reshape(*batch, *x.shape[1:])
    return unchecked(type(rows), **out)


@dataclasses.dataclass(frozen=True, eq=False)
class Representation:
    """How ``propagate`` advances one state type.

    ``prepare(dynamics, axes, batch, n)`` builds, once per run and outside the time loop,
    the terms of the right-hand side from the ``Dynamics`` laid out for ``n`` bodies
    (``Dynamics.flatten_batch``); ``derivative(t, components, terms)`` is the right-hand side
    on component tuples; ``check(state, dt, dynamics)`` validates a concrete initial state
    eagerly; ``singular(before, after, dt)`` flags bodies whose step (from ``before`` to
    ``after``, component tuples) cannot be trusted: their saved states become NaN, and
    ``warn(flags, t)`` reports them (eagerly, on concrete flags). ``driven_unroll`` bounds
    the steps unrolled when torques, a tensor or a rotor make the right-hand side larger.
    """

    prepare: Callable
    derivative: Callable
    check: Callable | None = None
    singular: Callable | None = None
    warn: Callable | None = None
    driven_unroll: int = 2


REPRESENTATIONS: dict[type, Representation] = {}


def register(cls, representation):
    REPRESENTATIONS[cls] = representation
    return representation


def representation_of(state):
    """The ``Representation`` of a state (or of a state type)."""
    cls = state if isinstance(state, type) else type(state)
    try:
        return REPRESENTATIONS[cls]
    except KeyError:
        known = ", ".join(c.__name__ for c in REPRESENTATIONS)
        raise TypeError(f"expected one of {known}; got {cls.__name__}") from None


@functools.singledispatch
def attitude_matrix(state, inertia=None):
    """The attitude matrix ``A`` (inertial to body) of any state.

    Arguments:
        state: a ``QuaternionState``, ``EulerState`` or ``AndoyerState``, batch ``(*batch,)``.
        inertia: only for Andoyer variables, which describe the principal frame: with an
            ``InertiaTensor`` the body frame's attitude comes back instead.

    Returns:
        ``(*batch, 3, 3)``.

    >>> import attjax as aj
    >>> import numpy as np
    >>> A = aj.attitude_matrix(aj.EulerState([0.0, 0.0, 0.1], [0.0, np.pi / 2, 0.0]))  # turned about x
    >>> [round(x, 12) + 0.0 for x in A[1].tolist()]
    [0.0, 0.0, 1.0]
    """
    raise TypeError(f"no attitude matrix for {type(state).__name__}")


@functools.singledispatch
def body_rates(state, inertia=None):
    """The body angular velocity ``omega = (p, q, r)`` of any state.

    Arguments:
        state: a ``QuaternionState``, ``EulerState`` or ``AndoyerState``, batch ``(*batch,)``.
        inertia: needed for Andoyer variables (their rates come from the momentum).

    Returns:
        ``(*batch, 3)``, rad/s.

    >>> import attjax as aj
    >>> aj.body_rates(aj.EulerState([0.0, 0.0, 0.1], [0.0, 0.5, 0.0])).tolist()
    [0.0, 0.0, 0.1]
    """
    if isinstance(getattr(state, "omega", None), jnp.ndarray | np.ndarray):
        return state.omega  # the states that carry their rates
    raise TypeError(f"no body rates for {type(state).__name__}")


@functools.singledispatch
def to_quaternion(state, inertia=None):
    """The quaternion state (rates and a scalar-last quaternion) of any state.

    Arguments:
        state: a ``QuaternionState``, ``EulerState`` or ``AndoyerState``, batch ``(*batch,)``.
        inertia: needed from Andoyer variables.

    Returns:
        A ``QuaternionState`` of batch ``(*batch,)``.

    >>> import attjax as aj
    >>> s = aj.to_quaternion(aj.EulerState([0.0, 0.0, 0.1], [0.0, 0.5, 0.0]))
    >>> [round(x, 6) for x in s.q.tolist()]
    [0.247404, 0.0, 0.0, 0.968912]
    """
    raise TypeError(f"cannot convert {type(state).__name__} to a QuaternionState")


@functools.singledispatch
def to_euler(state, inertia=None):
    """The ZXZ state (rates and angles) of any state.

    Arguments:
        state: a ``QuaternionState``, ``EulerState`` or ``AndoyerState``, batch ``(*batch,)``.
        inertia: needed from Andoyer variables.

    Returns:
        An ``EulerState`` of batch ``(*batch,)``, angles as ``matrix_to_zxz``.

    >>> import numpy as np, jax.numpy as jnp, attjax as aj
    >>> s = aj.QuaternionState(jnp.zeros(3), jnp.array([np.sin(0.25), 0, 0, np.cos(0.25)]))
    >>> [round(x, 12) for x in aj.to_euler(s).angles.tolist()]
    [0.0, 0.5, 0.0]
    """
    raise TypeError(f"cannot convert {type(state).__name__} to an EulerState")


@functools.singledispatch
def to_andoyer(state, inertia):
    """The Andoyer variables of any state.

    Arguments:
        state: a ``QuaternionState``, ``EulerState`` or ``AndoyerState``, batch ``(*batch,)``.
        inertia: an ``Inertia`` or ``InertiaTensor`` (the variables live in its principal frame).

    Returns:
        An ``AndoyerState`` of batch ``(*batch,)``.

    Raises:
        ValueError: for a gyrostat (Andoyer variables need the total momentum: use quaternions
            or ZXZ angles).

    >>> import jax.numpy as jnp, attjax as aj
    >>> s = aj.QuaternionState(jnp.array([0.0, 0.0, 0.1]), jnp.array([0.0, 0, 0, 1]))
    >>> round(float(aj.to_andoyer(s, aj.Inertia(1.0, 2.0, 2.5)).G), 12)
    0.25
    """
    raise TypeError(f"cannot convert {type(state).__name__} to an AndoyerState")
