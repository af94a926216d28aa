"""The right-hand side of any representation as a plain function ``f(t, y, args)``, for
diffrax (``vector_field``): above the representations, which the default needs."""

from ._quaternion import QuaternionState
from ._vector_field import field_function


def vector_field(representation=None):
    """The right-hand side ``f(t, y, args)`` of a representation, ready for ``diffrax.ODETerm``.

    ``representation`` is a state type (``QuaternionState`` by default, ``EulerState`` or
    ``AndoyerState``); ``y`` a state of that type (any batch shape) and ``args`` a
    ``Dynamics`` or just an inertia. Returns ``dy/dt`` as a state of the same type. The same
    function ``propagate`` integrates, so adaptive solvers, dense output and events come
    from diffrax.

    Arguments:
        representation: ``QuaternionState``, ``EulerState`` or ``AndoyerState`` (the class);
            ``None`` for ``QuaternionState``.

    Returns:
        ``f(t, y, args) -> dy/dt``, a pure function of a scalar time, a state and its
        ``Dynamics`` (or inertia).

    >>> import jax.numpy as jnp, attjax as aj
    >>> f = aj.vector_field(aj.QuaternionState)
    >>> y = aj.QuaternionState(jnp.array([0.0, 0.0, 1.0]), jnp.array([0.0, 0.0, 0.6, 0.8]))
    >>> f(0.0, y, aj.Inertia(1.0, 2.0, 2.5)).q.tolist()
    [0.0, 0.0, 0.4, -0.3]
    """
    return field_function(representation or QuaternionState)
