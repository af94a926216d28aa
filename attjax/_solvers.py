"""Fixed-step solvers of the one integration loop, each a pair of pure functions.

A solver is a frozen (hashable) dataclass with ``init(field, t0, y0, args, dt) -> state``
and ``step(field, t, y, args, dt, state) -> (y_next, state)``, where ``field(t, y, args)``
is the right-hand side on any pytree ``y``; ``state`` carries whatever the method keeps
between steps (``None`` for RK4). Adding a method is adding a class here. A solver may also
offer a cheaper program to try first at top level (``first_try``, ``failed``).
"""

import dataclasses
from typing import ClassVar

import jax


class AbstractSolver:
    """Base of the solvers: ``order`` (of the global error), ``init`` and ``step``."""

    order: ClassVar[int]
    max_unroll: ClassVar[int | None] = None  # the most steps the loop may unroll (None: no cap)

    def check(self, state0):
        """Raise if this solver cannot propagate ``state0`` (a concrete or traced state)."""

    def init(self, field, t0, y0, args, dt):
        return None

    def first_try(self, state0, inertia, dt):
        """A solver to try first on these concrete, validated inputs (``inertia`` an ``Inertia``
        or ``InertiaTensor`` broadcasting with ``state0``), or ``None`` (the default). Its program
        must compile faster, and its ``failed(state)`` must flag a run whose result it did not
        compute right: that run is then repeated with this solver."""
        return None

    def failed(self, state):
        """Whether a run that ended in the solver state ``state`` must be repeated (a boolean
        scalar), or ``None`` (the default: never)."""
        return None

    def step(self, field, t, y, args, dt, state):
        raise NotImplementedError


def rk4_step(field, t, y, dt, args):
    """One classical RK4 step of ``y' = field(t, y, args)`` on any pytree ``y``.

    >>> import jax.numpy as jnp
    >>> float(rk4_step(lambda t, y, a: a * y, 0.0, jnp.array(1.0), 0.1, -1.0))  # exp(-0.1)
    0.9048375
    """
    axpy = lambda a, x, y: jax.tree_util.tree_map(lambda xi, yi: yi + a * xi, x, y)  # noqa: E731
    half = t + dt / 2
    k1 = field(t, y, args)
    k2 = field(half, axpy(dt / 2, k1, y), args)
    k3 = field(half, axpy(dt / 2, k2, y), args)
    k4 = field(t + dt, axpy(dt, k3, y), args)
    return jax.tree_util.tree_map(
        lambda yi, a, b, c, d: yi + (dt / 6) * (a + 2 * (b + c) + d), y, k1, k2, k3, k4
    )


@dataclasses.dataclass(frozen=True)
class RK4(AbstractSolver):
    """The classical fourth-order Runge-Kutta method (global error ``O(dt^4)``)."""

    order: ClassVar[int] = 4

    def step(self, field, t, y, args, dt, state):
        return rk4_step(field, t, y, dt, args), state
