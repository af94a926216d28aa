"""Splitting solvers: the exact free rigid-body flow composed with torque kicks.

The body's equations split into two exactly solvable parts (Celledoni, Fassò, Säfström and
Zanna, SIAM J. Sci. Comput. 30(4), 2008):

- the free flow, ``J omega' = -omega x J omega`` with ``q' = Omega(omega) q / 2``, solved
  exactly in Jacobi elliptic functions, in the principal frame with the moments sorted: by
  the addition theorems from the current state (``attjax._free_step``: no per-body
  constants, 8-10x the cost of an RK4 step), or by ``attjax.exact``'s map for a step beyond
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
``attjax.exact`` to rounding at any step size.

A first call at top level runs a smaller program first (``Splitting.first_try``): the
addition-theorem series alone, without ``attjax.exact``'s map, where every body's first step is
within half of the series' reach. A step beyond it after all is flagged, and the run repeated
with the full program (tested). Measured: the first torqued Blanes-Moan ``propagate`` of one
body takes 3.2 s instead of 8.4 s, at equal speed (2,000 bodies x 200 steps in 402-414 ms
either way).

``free_flow="rotations"`` replaces the exact free flow by its splitting into rotations about
the principal axes (McLachlan 1993; Touma and Wisdom 1994), ``R_a(h/2) R_b(h/2) R_c(h)
R_b(h/2) R_a(h/2)``: each exact, together a Poisson map of order 2, which keeps ``|G|`` and
a bounded energy error, at 1.4-3 RK4 steps per free flow. Strang and Yoshida keep their
orders with it; Blanes-Moan's coefficients assume the exact flow and refuse it.
"""

import dataclasses
import functools
from typing import ClassVar

import jax
import jax.numpy as jnp

from ._compile import jit
from ._exact import free_flow
from ._free_step import DOUBLINGS, free_step, phase, renormalised
from ._pytree import unchecked
from ._quaternion import QuaternionState
from ._rotations import components, matrix_to_quaternion, multiply_components, quaternion_to_matrix
from ._solvers import AbstractSolver, rk4_step
from ._tensor import principal_axes, to_principal
from .elliptic import reduce_half_turns, sincos_reduced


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
SCHEMES = {
    "strang": (2, (0.5, 0.5), (1.0,)),
    "yoshida": _yoshida(),
    "blanes-moan": _blanes_moan(),
}


@dataclasses.dataclass(frozen=True)
class Splitting(AbstractSolver):
    """The exact free flow composed with torque kicks (see the module docstring): ``scheme``
    is ``"blanes-moan"`` (order 4, the default), ``"yoshida"`` (order 4) or ``"strang"``
    (order 2); ``free_flow`` is ``"exact"`` (the default) or ``"rotations"`` (the free flow
    split into rotations about the axes, with ``"strang"`` or ``"yoshida"``: cheaper, and
    measured to pay off only for a torque-dominated body at coarse steps). Propagates a
    ``QuaternionState``.

    >>> import jax.numpy as jnp, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0.0, 0.0, 1.0]))
    >>> inertia = aj.Inertia(0.39499, 0.95 * 0.39499, 0.10307)
    >>> _, traj = aj.propagate(s0, inertia, dt=1e3, n_steps=10, save_every=10, solver=aj.Splitting())
    >>> err = jnp.abs(aj.attitude_matrix(traj)[-1] - aj.attitude_matrix(aj.exact(s0, inertia, 1e4)))
    >>> bool(err.max() < 1e-12)  # torque-free: exact at any step
    True
    """

    scheme: str = "blanes-moan"
    free_flow: str = "exact"
    max_unroll: ClassVar[int] = 1  # one step is already a large program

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

    def init(self, field, t0, y0, args, dt):
        """The principal moments in ascending order ``(3 x (n,))``, and the rotation from the body
        frame to the frame of those axes and back: quaternions ``(4 x (n,))`` and matrices' rows.

        Back is the numerical inverse of forth, not the transpose or conjugate: rounded, those
        are not exact inverses, and the error of their round trip, the same at every step,
        would make energy and ``|G|`` drift (measured: 4e-16 per step, linearly)."""
        terms = field.terms
        n = terms.n
        principal, frame = principal_axes(terms.dynamics.inertia)
        moments = jnp.broadcast_to(principal.moments, (n, 3))
        frame = jnp.broadcast_to(frame, (n, 4))
        # relabel the principal axes in ascending order (negating the middle one if that
        # would be a reflection): the free step's labels assume J1 <= J2 <= J3
        order = jnp.argsort(moments, axis=-1)
        P = jnp.eye(3, dtype=moments.dtype)[order]
        P = P.at[:, 1, :].multiply(jnp.where(jnp.linalg.det(P) < 0, -1.0, 1.0)[:, None])
        R = P @ quaternion_to_matrix(frame)
        rotation = matrix_to_quaternion(R)
        conjugate = rotation * jnp.array([-1.0, -1.0, -1.0, 1.0], rotation.dtype)
        inverse = conjugate / jnp.sum(rotation * rotation, -1, keepdims=True)
        rows = lambda M: tuple(components(M[:, i, :]) for i in range(3))  # noqa: E731
        to_principal = (components(rotation), rows(R))
        to_body = (components(inverse), rows(jnp.linalg.inv(R)))
        return components(jnp.take_along_axis(moments, order, -1)), to_principal, to_body

    def step(self, field, t, y, args, dt, state):
        omega, q, _ = self._step(field, t, y, dt, state, FREE_FLOWS[self.free_flow])
        return unchecked(QuaternionState, omega=omega, q=q), state

    def _step(self, field, t, y, dt, frame, flow):
        """``(omega, q, fits)`` after one step, ``fits`` whether each free flow's phase was within
        the series' reach (``attjax._free_step``)."""
        terms = field.terms
        if terms.free and self.free_flow == "exact":  # the kicks are the identity: one exact flow
            return _free(y.omega, y.q, frame, dt, flow)
        _, kicks, frees = SCHEMES[self.scheme]
        kicks, frees = (jnp.asarray(c, dt.dtype) * dt for c in (kicks, frees))
        kick = (lambda t, omega, q, s: omega) if terms.free else functools.partial(_kick, terms)

        def stage(i, carry):  # free(b_i) kick(a_i+1): one copy of the free flow in the program
            t, omega, q, fits = carry
            omega, q, fitted = _free(omega, q, frame, frees[i], flow)
            t = t + frees[i]
            return t, kick(t, omega, q, kicks[i + 1]), q, fits & fitted

        carry = (t, kick(t, y.omega, y.q, kicks[0]), y.q, jnp.array(True))
        _, omega, q, fits = (
            jax.lax.fori_loop(0, len(frees), stage, carry) if len(frees) > 1 else stage(0, carry)
        )
        return omega, q, fits

    def first_try(self, state0, inertia, dt):
        """This splitting without ``attjax.exact``'s map for steps beyond the series' reach (a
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

    def init(self, field, t0, y0, args, dt):
        return super().init(field, t0, y0, args, dt), jnp.array(False)

    def step(self, field, t, y, args, dt, state):
        frame, beyond = state
        omega, q, fits = self._step(field, t, y, dt, frame, _series_flow)
        return unchecked(QuaternionState, omega=omega, q=q), (frame, beyond | ~fits)

    def failed(self, state):
        return state[1]


@jit
def _doublings_needed(omega, inertia, dt):
    """The doublings of the free step over ``dt`` that the batch ``omega`` (body frame) needs."""
    principal, frame = principal_axes(inertia)
    omega, _ = to_principal(frame, omega, None)
    omega, moments = jnp.broadcast_arrays(omega, principal.moments)
    order = jnp.argsort(moments, axis=-1)  # the labels of the sorted moments (signs do not matter)
    omega, moments = (components(jnp.take_along_axis(x, order, -1).reshape(-1, 3)) for x in (omega, moments))
    return phase(omega, moments, dt)[0][-1]


def _free(omega, q, frame, h, flow):
    """The free flow over ``h`` on component rows (body frame in and out), ``flow`` computing it
    in the sorted principal frame (``_elliptic_flow``, ``_series_flow`` or ``_rotation_flow``);
    returns ``(omega, q, fits)``."""
    moments, to_principal, to_body = frame
    omega_p, q_p = _rotate(to_principal, omega, q)
    omega_h, q_h, fits = flow(omega_p, q_p, moments, h)
    # back in the body frame, the rates by their change: the round trip's rounding (the same
    # rotation at every step) then scales only the change, which is periodic, and so cannot
    # drift; |q| = 1 is restored after the rotation back
    change, q = _rotate(to_body, tuple(b - a for a, b in zip(omega_p, omega_h, strict=True)), q_h)
    return tuple(w + d for w, d in zip(omega, change, strict=True)), renormalised(q), fits


def _elliptic_flow(omega, q, moments, h):
    """The exact free flow: the free step of ``attjax._free_step`` where it reaches, else
    ``attjax.exact``'s map (which makes most of the program: measured, the torqued Blanes-Moan
    loop compiles in 5.9 s with it and 2.3 s without)."""

    def exact_map(omega, q):
        stack = lambda x: jnp.stack(x, -1)  # noqa: E731
        omega, q = free_flow(stack(omega), stack(q), stack(moments), h)
        return components(omega), components(q)

    coefficients, fits = phase(omega, moments, h)
    flow = lambda w, q: free_step(w, q, moments, h, coefficients)  # noqa: E731
    return *jax.lax.cond(fits, flow, exact_map, omega, q), jnp.array(True)


def _series_flow(omega, q, moments, h):
    """The free step alone, and whether it reached (``WithinReach``)."""
    coefficients, fits = phase(omega, moments, h)
    return *free_step(omega, q, moments, h, coefficients), fits


# The palindrome R_a(h/2) R_b(h/2) R_c(h) R_b(h/2) R_a(h/2) of the rotation splitting, in the
# labels of the sorted moments (J_0 <= J_1 <= J_2). Its error depends on the order (Fassò,
# J. Comput. Phys. 189, 2003). Measured torque-free over 400 steps, as the attitude error
# relative to the best of the six orders: 1.0 on B8's tumbler and 2.1 on its libration body
# for (1, 2, 0); the best on the libration body, (0, 1, 2), is 6.4 times worse on the tumbler.
ROTATION_ORDER = (1, 2, 0)


def _rotation_flow(omega, q, moments, h):
    """The free flow approximated by rotations about the principal axes (McLachlan 1993, Touma
    and Wisdom 1994): ``H = sum_i m_i^2 / (2 J_i)``, each term's flow exact, composed
    symmetrically (order 2)."""
    a, b, c = ROTATION_ORDER
    for axis, s in ((a, h / 2), (b, h / 2), (c, h), (b, h / 2), (a, h / 2)):
        omega, q = _axis_rotation(omega, q, moments, axis, s)
    return omega, q, jnp.array(True)


def _axis_rotation(omega, q, moments, i, s):
    """The flow of ``m_i^2 / (2 J_i)`` over ``s``: the body turns about its axis ``i`` at the
    constant rate ``omega_i``, so ``m`` turns by ``-omega_i s`` in the body frame and
    ``q -> (sin(a/2) e_i, cos(a/2)) * q``, ``a = omega_i s``."""
    j, k = (i + 1) % 3, (i + 2) % 3
    half = 0.5 * s * omega[i]
    reduced, sign = reduce_half_turns(half)
    sh, ch = (sign * x for x in sincos_reduced(reduced))
    cos, sin = 1 - 2 * sh * sh, 2 * sh * ch
    m_j, m_k = moments[j] * omega[j], moments[k] * omega[k]
    out = list(omega)
    out[j] = (cos * m_j + sin * m_k) / moments[j]
    out[k] = (cos * m_k - sin * m_j) / moments[k]
    rotated = [None] * 4
    rotated[i] = ch * q[i] + sh * q[3]
    rotated[j] = ch * q[j] + sh * q[k]
    rotated[k] = ch * q[k] - sh * q[j]
    rotated[3] = ch * q[3] - sh * q[i]
    return tuple(out), tuple(rotated)


def _rotate(rotation, omega, q):
    """``(R omega, r * q)`` for a rotation given as ``(r, rows of R)``."""
    r, rows = rotation
    omega = tuple(sum(a * w for a, w in zip(row, omega, strict=True)) for row in rows)
    return omega, multiply_components(r, q)


def _kick(terms, t, omega, q, s):
    """``omega`` after the kick over ``s`` at fixed attitude ``q`` and time ``t``: exact when its
    rate does not depend on ``omega``, else one RK4 step."""

    def rate(_, w, __):
        def body_state():
            return unchecked(QuaternionState, omega=jnp.stack(w, -1), q=jnp.stack(q, -1))

        return terms.kick_rate(t, w, lambda: q, body_state)

    if terms.kick_uses_rates:
        return rk4_step(rate, t, omega, s, None)
    return tuple(w + s * k for w, k in zip(omega, rate(t, omega, None), strict=True))


FREE_FLOWS = {"exact": _elliptic_flow, "rotations": _rotation_flow}
