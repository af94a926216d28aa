"""Fixed-step solvers of the one integration loop, each a pair of pure functions.

A solver is a frozen (hashable) dataclass deriving from ``AbstractSolver``: it declares the
terms it needs (``term_structure``, see ``attjax.solvers._terms``) and gives
``init(terms, t0, y0, dt) -> state`` and ``step(terms, t, y, dt, state) -> (y_next, state)``,
where ``state`` carries whatever the method keeps between steps (``None`` for RK4). Every
step function takes ``(field or terms, t, y, dt, ...)`` in this order.
"""

import abc
import dataclasses
from typing import ClassVar

from ._rk4 import rk4_step
from ._status import RK4_MAX_STEP_ANGLE
from ._terms import VectorField


class AbstractSolver(abc.ABC):
    """Base of the fixed-step solvers.

    A subclass is a frozen dataclass (static configuration of the compiled loop) with:

    - ``term_structure`` (class attribute): the terms it needs, a term type or a tuple of them:
      ``attjax.VectorField`` (the default: the whole right-hand side ``field(t, y)``) or
      ``(attjax.FreeRigidBody, attjax.Kick)`` for a splitting;
    - ``order`` (of the global error);
    - ``step(terms, t, y, dt, state) -> (y_next, state)`` on component rows (each state field a
      tuple of ``(n,)`` arrays), and optionally ``init(terms, t0, y0, dt) -> state`` (default
      ``None``) and ``check(state0)``, which raises for a state it cannot propagate.

    Class attributes it may set: ``max_unroll`` (the most steps the compiled loop unrolls) and
    ``max_step_angle`` (the ``dt |omega|`` above which ``propagate`` warns, or ``None``).
    A solver may also offer a cheaper program to try first at top level (``first_try``,
    ``failed``).

    >>> import dataclasses, jax, jax.numpy as jnp, attjax as aj
    >>> @dataclasses.dataclass(frozen=True)
    ... class Heun(aj.AbstractSolver):
    ...     order = 2
    ...     def step(self, field, t, y, dt, state):
    ...         k1 = field(t, y)
    ...         k2 = field(t + dt, jax.tree_util.tree_map(lambda a, k: a + dt * k, y, k1))
    ...         step = lambda a, k, l: a + dt / 2 * (k + l)
    ...         return jax.tree_util.tree_map(step, y, k1, k2), state
    >>> s0 = aj.QuaternionState(jnp.array([0.1, 0.0, 0.2]), jnp.array([0.0, 0, 0, 1]))
    >>> sol = aj.propagate(s0, aj.Inertia(1.0, 2.0, 2.5), dt=0.01, n_steps=10, solver=Heun())
    >>> sol.ys.q.shape
    (11, 4)
    """

    order: ClassVar[int]
    term_structure: ClassVar = VectorField
    max_unroll: ClassVar[int | None] = None  # the most steps the loop may unroll (None: no cap)
    max_step_angle: ClassVar[float | None] = None

    def check(self, state0):  # noqa: B027 (optional: the default accepts every state)
        """Raise if this solver cannot propagate ``state0`` (a concrete or traced state)."""

    def init(self, terms, t0, y0, dt):
        """The solver's state before the first step (default ``None``)."""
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

    @abc.abstractmethod
    def step(self, terms, t, y, dt, state):
        """``(y_next, state)`` after one step of ``dt`` from ``y`` at ``t``."""


@dataclasses.dataclass(frozen=True)
class RK4(AbstractSolver):
    """The classical fourth-order Runge-Kutta method (global error ``O(dt^4)``): ``propagate``'s
    default solver, for every representation.

    Before a run it warns (``StepSizeWarning``) where ``dt |omega|`` exceeds
    ``RK4_MAX_STEP_ANGLE`` (1 rad per step).

    >>> import jax.numpy as jnp, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0, 0, 1]))
    >>> inertia = aj.Inertia(0.39499, 0.95 * 0.39499, 0.10307)
    >>> rk4 = aj.propagate(s0, inertia, dt=1.0, n_steps=1000, solver=aj.RK4(), saveat=aj.SaveAt(final=True))
    >>> bool(jnp.abs(rk4.ys.omega[-1] - aj.exact(s0, inertia, 1000.0).omega).max() < 1e-9)
    True
    """

    order: ClassVar[int] = 4
    max_step_angle: ClassVar[float] = RK4_MAX_STEP_ANGLE

    def step(self, field, t, y, dt, state):
        return rk4_step(field, t, y, dt), state
