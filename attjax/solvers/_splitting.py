"""Splitting solvers: the exact free rigid-body flow composed with torque kicks.

The body's equations split into two exactly solvable parts (Celledoni, Fassò, Säfström and
Zanna, SIAM J. Sci. Comput. 30(4), 2008):

- the free flow, ``J omega' = -omega x J omega`` with ``q' = Omega(omega) q / 2``, solved
  exactly in Jacobi elliptic functions, in the principal frame with the moments sorted: by
  the addition theorems from the current state (``attjax.solvers._free_step``: no per-body
  constants, 8-10x the cost of an RK4 step), or by ``attjax.analytic``'s map for a step beyond
  that series' reach (an elliptic phase over ``4 / sqrt(1 + n + k^2)`` rad, several tumbling
  periods). The time ``t`` advances with it, as nothing in it depends on ``t``;
- the kick, ``omega' = J^-1 (tau(t, q) - omega x h - h'(t))`` at fixed attitude and fixed
  ``t``. For the built-in torques (gravity gradient, constant torques) with no rotor the
  right-hand side does not depend on ``omega``, so the kick ``omega += s J^-1 tau`` is exact
  and the method is symplectic: energy and the Jacobi integral stay bounded, with no drift.
  A rotor momentum (``omega x h``) or a torque of one's own (which may read ``omega``) is
  kicked by one RK4 step over the sub-step instead: the scheme keeps its order, not its
  symplecticity.

Schemes (``A`` the kick, ``B`` the free flow; each symmetric):

- ``"strang"``: ``A(1/2) B(1) A(1/2)``, order 2, one free flow per step;
- ``"yoshida"``: Yoshida's triple jump of Strang steps, order 4, three free flows per step;
- ``"blanes-moan"``: Blanes and Moan's ``S6`` (J. Comput. Appl. Math. 142, 2002), order 4 with
  an error constant hundreds of times smaller than Yoshida's, six free flows per step.

Torque-free and rotor-free, every scheme is one exact free flow per step: it equals
``attjax.analytic`` to rounding at any step size.

A first call at top level runs a smaller program first (``Splitting.first_try``): the
addition-theorem series alone, without ``attjax.analytic``'s map, where every body's first step is
within half of the series' reach. A step beyond it after all is flagged, and the run repeated
with the full program (tested). A first torqued ``propagate`` then compiles about half as
much, and runs at the same speed.

``free_flow="rotations"`` replaces the exact free flow by its splitting into rotations about
the principal axes (McLachlan 1993; Touma and Wisdom 1994), ``R_a(h/2) R_b(h/2) R_c(h)
R_b(h/2) R_a(h/2)``: each exact, together a Poisson map of order 2, which keeps ``|G|`` and
a bounded energy error, at 1.4-3 RK4 steps per free flow. Strang and Yoshida keep their
orders with it; Blanes-Moan's coefficients assume the exact flow and refuse it.
"""

import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp

from ..base._compile import jit
from ..dynamics._quaternion import QuaternionState
from ..dynamics._rotations import components
from ..dynamics._tensor import principal_axes, to_principal
from ._free_step import DOUBLINGS, phase
from ._solvers import AbstractSolver
from ._terms import FreeRigidBody, Kick


def _yoshida():
    w1 = 1 / (2 - 2 ** (1 / 3))
    w0 = 1 - 2 * w1
    return 4, (w1 / 2, (w1 + w0) / 2, (w1 + w0) / 2, w1 / 2), (w1, w0, w1)


def _blanes_moan():
    a1, a2, a3 = 0.0792036964311957, 0.353172906049774, -0.0420650803577195
    b1, b2 = 0.209515106613362, -0.143851773179818
    a4, b3 = 1 - 2 * (a1 + a2 + a3), 0.5 - (b1 + b2)
    return 4, (a1, a2, a3, a4, a3, a2, a1), (b1, b2, b3, b3, b2, b1)


# scheme: (order, kicks, free flows), the step being kick(a_0) [free(b_i) kick(a_i+1)] for
# i = 0 .. m-1; each scheme is symmetric, and both rows of coefficients sum to 1
FREE_FLOWS = ("exact", "rotations")  # FreeRigidBody.flow's methods a Splitting may choose

SCHEMES = {
    "strang": (2, (0.5, 0.5), (1.0,)),
    "yoshida": _yoshida(),
    "blanes-moan": _blanes_moan(),
}


@dataclasses.dataclass(frozen=True)
class Splitting(AbstractSolver):
    """The exact free flow composed with torque kicks (see the module notes): symplectic for the
    built-in torques, with a bounded energy error over long horizons. Propagates a
    ``QuaternionState``.

    Arguments:
        scheme: ``"blanes-moan"`` (order 4, six free flows per step, the default),
            ``"yoshida"`` (order 4, three) or ``"strang"`` (order 2, one).
        free_flow: ``"exact"`` (the default) or ``"rotations"``: the free flow split into
            rotations about the principal axes, with ``"strang"`` or ``"yoshida"`` (cheaper per
            step, with an error of its own; it pays off for a torque-dominated body at coarse
            steps).

    Raises:
        ValueError: for an unknown scheme or free flow, or ``"rotations"`` with Blanes-Moan.
        TypeError: in ``propagate``, for a state that is not a ``QuaternionState``.

    >>> import jax.numpy as jnp, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0.0, 0.0, 1.0]))
    >>> inertia = aj.Inertia(0.39499, 0.95 * 0.39499, 0.10307)
    >>> sol = aj.propagate(s0, inertia, dt=1e3, n_steps=10, solver=aj.Splitting(),
    ...                    saveat=aj.SaveAt(final=True))
    >>> err = jnp.abs(aj.attitude_matrix(sol.ys)[-1] - aj.attitude_matrix(aj.exact(s0, inertia, 1e4)))
    >>> bool(err.max() < 1e-12)  # torque-free: exact at any step
    True
    """

    scheme: str = "blanes-moan"
    free_flow: str = "exact"
    max_unroll: ClassVar[int] = 1  # one step is already a large program
    term_structure: ClassVar = (FreeRigidBody, Kick)

    def __post_init__(self):
        if self.scheme not in SCHEMES:
            known = ", ".join(map(repr, SCHEMES))
            raise ValueError(f"Splitting scheme must be one of {known}, got {self.scheme!r}")
        if self.free_flow not in FREE_FLOWS:
            known = ", ".join(map(repr, FREE_FLOWS))
            raise ValueError(f"Splitting free_flow must be one of {known}, got {self.free_flow!r}")
        if self.free_flow == "rotations" and self.scheme == "blanes-moan":
            raise ValueError(
                "Splitting('blanes-moan') needs the exact free flow (its coefficients assume it); "
                "with free_flow='rotations' use scheme='strang' (order 2) or 'yoshida' (order 4)"
            )

    @property
    def order(self):
        return SCHEMES[self.scheme][0]

    def check(self, state0):
        if not isinstance(state0, QuaternionState):
            raise TypeError(
                f"Splitting propagates a QuaternionState, got {type(state0).__name__}; "
                "convert it with attjax.to_quaternion"
            )

    def step(self, terms, t, y, dt, state):
        omega, q, _ = self._step(terms, t, y, dt, self.free_flow)
        return y.replace(omega=omega, q=q), state

    def _step(self, terms, t, y, dt, method):
        """``(omega, q, fits)`` after one step, ``fits`` whether each free flow's phase was within
        the series' reach (``attjax.solvers._free_step``)."""
        free, kick = terms
        if kick.zero and self.free_flow == "exact":  # the kicks are the identity: one exact flow
            return free.flow(y.omega, y.q, dt, method)
        _, kicks, frees = SCHEMES[self.scheme]
        kicks, frees = (jnp.asarray(c, dt.dtype) * dt for c in (kicks, frees))

        def stage(i, carry):  # free(b_i) kick(a_i+1): one copy of the free flow in the program
            t, omega, q, fits = carry
            omega, q, fitted = free.flow(omega, q, frees[i], method)
            t = t + frees[i]
            return t, kick.apply(t, omega, q, kicks[i + 1]), q, fits & fitted

        carry = (t, kick.apply(t, y.omega, y.q, kicks[0]), y.q, jnp.array(True))
        _, omega, q, fits = (
            jax.lax.fori_loop(0, len(frees), stage, carry) if len(frees) > 1 else stage(0, carry)
        )
        return omega, q, fits

    def first_try(self, state0, inertia, dt):
        """This splitting without ``attjax.analytic``'s map for steps beyond the series' reach (a
        program that compiles in 0.4x the time) where every body's first step needs at most
        half the reach (a margin for the rates that torques add), else ``None``. ``run`` then
        takes the full program only if a step went beyond the reach after all."""
        if self.free_flow != "exact" or not float(_doublings_needed(state0.omega, inertia, dt)) < DOUBLINGS:
            return None
        return WithinReach(self.scheme, self.free_flow)


@dataclasses.dataclass(frozen=True)
class WithinReach(Splitting):
    """``Splitting`` whose free flow is the addition-theorem series alone: a step beyond its
    reach is not computed right, but flagged in the solver's state (see ``failed``)."""

    def init(self, terms, t0, y0, dt):
        return jnp.array(False)

    def step(self, terms, t, y, dt, state):
        omega, q, fits = self._step(terms, t, y, dt, "series")
        return y.replace(omega=omega, q=q), state | ~fits

    def failed(self, state):
        return state


@jit
def _doublings_needed(omega, inertia, dt):
    """The doublings of the free step over ``dt`` that the batch ``omega`` (body frame) needs."""
    principal, frame = principal_axes(inertia)
    omega, _ = to_principal(frame, omega, None)
    omega, moments = jnp.broadcast_arrays(omega, principal.moments)
    order = jnp.argsort(moments, axis=-1)  # the labels of the sorted moments (signs do not matter)
    omega, moments = (components(jnp.take_along_axis(x, order, -1).reshape(-1, 3)) for x in (omega, moments))
    return phase(omega, moments, dt)[0][-1]
