"""The terms a solver works with, each prepared once per run (inside the compiled program,
before the time loop) on the ``n`` bodies' component rows.

A solver declares the terms it needs in ``term_structure`` (as diffrax's solvers do), and the
loop hands it those terms, built from the run's right-hand side:

- ``VectorField``: the whole right-hand side, ``field(t, y) -> dy/dt`` (RK4, and every
  observer);
- ``FreeRigidBody``: the torque-free rigid body, with its exact flow ``flow(omega, q, h)``;
- ``Kick``: the rest, ``omega' = J^-1 (tau - omega x h - h')`` at fixed attitude and time.

A splitting of the two last ones (``attjax.Splitting``) is built from these alone. States on
rows are the state type with each field a tuple of ``(n,)`` arrays, one per component.
"""

import jax
import jax.numpy as jnp

from ..analytic._exact import free_flow
from ..base._pytree import unchecked
from ..dynamics._quaternion import QuaternionState
from ..dynamics._rotations import components, matrix_to_quaternion, multiply_components, quaternion_to_matrix
from ..dynamics._tensor import principal_axes
from ..elliptic import reduce_half_turns, sincos_reduced
from ._free_step import free_step, phase, renormalised
from ._rk4 import rk4_step


class VectorField:
    """The right-hand side of one run, ``field(t, y) -> dy/dt`` on component rows: the term a
    solver gets by default.

    Built once per run by the loop. ``dynamics`` is the bodies' ``Dynamics`` laid out on the
    rows, ``n`` their count, and ``terms`` the representation's prepared terms.

    Arguments:
        derivative: the representation's right-hand side on component tuples.
        terms: its prepared terms.

    >>> import dataclasses, jax, jax.numpy as jnp, attjax as aj
    >>> @dataclasses.dataclass(frozen=True)
    ... class Euler(aj.AbstractSolver):  # explicit Euler, from the field alone
    ...     order = 1
    ...     def step(self, field, t, y, dt, state):
    ...         return jax.tree_util.tree_map(lambda a, k: a + dt * k, y, field(t, y)), state
    >>> s0 = aj.QuaternionState(jnp.array([0.0, 0.0, 0.1]), jnp.array([0.0, 0, 0, 1]))
    >>> aj.propagate(s0, aj.Inertia(1.0, 2.0, 2.5), dt=1.0, n_steps=2, solver=Euler()).ys.omega[-1].tolist()
    [0.0, 0.0, 0.1]
    """

    def __init__(self, derivative, terms):
        self.derivative, self.terms = derivative, terms

    @classmethod
    def of(cls, field):
        return field

    def __call__(self, t, y, args=None):
        return self.derivative(t, y, self.terms)

    @property
    def dynamics(self):
        return self.terms.dynamics

    @property
    def n(self):
        return self.terms.n


class FreeRigidBody:
    """The torque-free rigid body of a ``QuaternionState`` run, and its exact flow: a term that a
    solver declares in its ``term_structure``.

    Built once per run by the loop (``FreeRigidBody.of(field)``): the principal moments in
    ascending order (``moments``, 3 tuples of ``(n,)``), and the rotation from the body frame to
    the frame of those axes and back. Back is the numerical inverse of forth, not the transpose
    or conjugate: rounded, those are not exact inverses, and the error of their round trip, the
    same at every step, would make energy and ``|G|`` drift.

    Arguments:
        inertia: the run's ``Inertia`` or ``InertiaTensor``, laid out on the rows.
        n: the number of bodies.

    ``flow(omega, q, h, method="exact") -> (omega, q, fits)`` maps body rates and attitude
    (component tuples) over ``h``:

    - ``"exact"``: the exact flow, by the elliptic functions' addition theorems where the
      batch's phase is within their series' reach, else by ``attjax.analytic``'s map;
    - ``"series"``: the addition theorems alone (a smaller program), with ``fits`` telling
      whether every body was within reach;
    - ``"rotations"``: the flow split into exact rotations about the principal axes (order 2).

    >>> import dataclasses, jax.numpy as jnp, attjax as aj
    >>> @dataclasses.dataclass(frozen=True)
    ... class LieTrotter(aj.AbstractSolver):  # a kick over the step, then the exact free flow
    ...     order = 1
    ...     term_structure = (aj.FreeRigidBody, aj.Kick)
    ...     def step(self, terms, t, y, dt, state):
    ...         free, kick = terms
    ...         omega, q, _ = free.flow(kick.apply(t, y.omega, y.q, dt), y.q, dt)
    ...         return y.replace(omega=omega, q=q), state
    >>> s0 = aj.QuaternionState(jnp.array([0.002, 0.01, 0.004]), jnp.array([0.0, 0, 0, 1]))
    >>> sol = aj.propagate(s0, aj.Inertia(1.0, 1.5, 2.0), dt=10.0, n_steps=5, solver=LieTrotter())
    >>> sol.ys.omega.shape
    (6, 3)
    """

    def __init__(self, inertia, n):
        principal, frame = principal_axes(inertia)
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
        self.moments = components(jnp.take_along_axis(moments, order, -1))
        self.to_principal = (components(rotation), rows(R))
        self.to_body = (components(inverse), rows(jnp.linalg.inv(R)))

    @classmethod
    def of(cls, field):
        return cls(field.dynamics.inertia, field.n)

    def flow(self, omega, q, h, method="exact"):
        """``(omega, q, fits)`` after the free flow over ``h`` (body frame in and out)."""
        omega_p, q_p = _rotate(self.to_principal, omega, q)
        omega_h, q_h, fits = _FLOWS[method](omega_p, q_p, self.moments, h)
        # back in the body frame, the rates by their change: the round trip's rounding (the same
        # rotation at every step) then scales only the change, which is periodic, and so cannot
        # drift; |q| = 1 is restored after the rotation back
        change, q = _rotate(self.to_body, tuple(b - a for a, b in zip(omega_p, omega_h, strict=True)), q_h)
        return tuple(w + d for w, d in zip(omega, change, strict=True)), renormalised(q), fits


class Kick:
    """All of a ``QuaternionState`` run's right-hand side but the free rigid body:
    ``omega' = J^-1 (tau - omega x h - h')`` at fixed attitude and time; a term that a solver
    declares in its ``term_structure``.

    Built once per run by the loop (``Kick.of(field)``). ``rate(t, omega, q)`` is ``omega'``;
    ``apply(t, omega, q, s)`` the kick over ``s`` (exact when no torque reads the rates, one RK4
    step otherwise); ``zero`` says it is the identity (torque-free and rotor-free), and
    ``reads_rates`` whether the rate depends on ``omega`` (a rotor's ``omega x h``, or a torque
    that declares it).

    Arguments:
        terms: the run's prepared terms.

    >>> import dataclasses, jax.numpy as jnp, attjax as aj
    >>> @dataclasses.dataclass(frozen=True)
    ... class KickOnly(aj.AbstractSolver):  # the torque's change of the rates alone, attitude held
    ...     order = 1
    ...     term_structure = (aj.Kick,)
    ...     def step(self, terms, t, y, dt, state):
    ...         (kick,) = terms
    ...         return y.replace(omega=kick.apply(t, y.omega, y.q, dt)), state
    >>> s0 = aj.QuaternionState(jnp.array([0.0, 0.0, 0.01]), jnp.array([0.0, 0, 0, 1]))
    >>> torque = aj.ConstantTorque(body=jnp.array([0.0, 0.0, 1e-3]))  # about the principal z axis
    >>> body = aj.Inertia(1.0, 1.5, 2.0)
    >>> sol = aj.propagate(s0, body, dt=10.0, n_steps=5, solver=KickOnly(), torque=torque)
    >>> round(float(sol.ys.omega[-1, 2] - sol.ys.omega[0, 2]), 12)  # tau / Iz over 50 s
    0.025
    """

    def __init__(self, terms):
        self.terms = terms
        self.zero = terms.free
        self.reads_rates = terms.kick_uses_rates

    @classmethod
    def of(cls, field):
        return cls(field.terms)

    def rate(self, t, omega, q):
        """``omega'`` as a component tuple (``q`` the attitude's), or ``None`` when ``zero``."""

        def body_state():
            return unchecked(QuaternionState, omega=jnp.stack(omega, -1), q=jnp.stack(q, -1))

        return self.terms.kick_rate(t, omega, lambda: q, body_state)

    def apply(self, t, omega, q, s):
        """``omega`` after the kick over ``s``: exact when its rate does not read ``omega``,
        else one RK4 step."""
        if self.zero:
            return omega
        if self.reads_rates:
            return rk4_step(lambda _, w, __: self.rate(t, w, q), t, omega, s)
        return tuple(w + s * k for w, k in zip(omega, self.rate(t, omega, q), strict=True))


def terms_for(structure, field):
    """The terms of ``structure`` (a term type, or a tuple of them) for the run of ``field``."""
    if isinstance(structure, tuple):
        return tuple(terms_for(s, field) for s in structure)
    return structure.of(field)


def _elliptic_flow(omega, q, moments, h):
    """The exact free flow: the free step of ``attjax.solvers._free_step`` where it reaches, else
    ``attjax.analytic``'s map (which makes most of the program: measured, the torqued Blanes-Moan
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
# relative to the best of the six orders: 1.0 on a fast tumbler and 2.1 on a gravity-gradient libration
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


_FLOWS = {"exact": _elliptic_flow, "series": _series_flow, "rotations": _rotation_flow}
