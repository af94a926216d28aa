"""The exact torque-free solution for any inertia (Euler-Poinsot motion in Jacobi functions).

Recipe (the signs follow Principia's ``euler_solver`` and Orekit's ``TorqueFree``, and
were verified here against a fine RK4 and scipy DOP853 in both regimes, with unsorted
inertia, negative components and near the separatrix; see tests/test_exact.py):

1. Relabel the axes so that one formula serves both regimes: with ``I_mid`` the middle
   moment, order ``J1 < J2 < J3`` when ``G^2 > 2E I_mid`` (circulation about the major
   axis), else ``J1 > J2 > J3``; ``P`` is the permutation (middle row negated if needed
   to make it a proper rotation) and ``ms = P m0`` the relabelled body momentum.
2. ``Dj = G^2 - 2E Jj`` without cancellation: ``Dj = sum_{i != j} ms_i^2 (J_i - J_j) / J_i``.
3. ``a = sqrt(J1 (-D3) / (J3 - J1))``, ``b = sqrt(J2 (-D3) / (J3 - J2))``,
   ``c = s3 sqrt(J3 D1 / (J3 - J1))`` with ``s3 = sign(ms_3)``;
   ``k^2 = (J2 - J1)(-D3) / ((J3 - J2) D1)``, ``k'^2 = (J3 - J1) D2 / ((J3 - J2) D1)`` (computed
   directly); ``lambda = s3 sign(J3 - J2) sqrt((J3 - J2) D1 / (J1 J2 J3))``;
   ``u0 = F(atan2(ms_2 / b, ms_1 / a) | k^2)``, ``tau = lambda t + u0``.
4. ``ms(t) = (a cn tau, b sn tau, c dn tau)``, ``omega(t) = P^T (ms(t) / J)``.
5. Attitude from the relabelled body to the invariable frame (Z along the momentum), as
   attjax ZXZ angles: ``theta = atan2(sqrt(m1^2 + m2^2), m3)``,
   ``psi = atan2(sqrt(J1/|J3-J1|) cn tau, sqrt(J2/|J3-J2|) sn tau)`` (regular at pure spin),
   ``phi = G t / J3 + [G (J3 - J1) / (lambda J1 J3)] [Pi(-n; am tau) - Pi(-n; am u0)]`` with
   ``n = J3 (J2 - J1) / (J1 (J3 - J2)) >= 0`` and ``am`` continuous.
6. ``A(t) = P^T Z(t) Z(0)^T P A0`` with ``Z = zxz_to_matrix(phi, theta, psi)``.

Evaluation: everything above that does not depend on ``t`` is computed once per body. Per
time, ``sn, cn, dn`` come from the descending Landen (Gauss) transformation, ascended
rationally from ``sin x, cos x`` with ``x = pi tau / (2K)``, and ``Pi(-n; am tau)`` from
Jacobi's theta form ``(Pi(-n) / K) tau + scale * arg theta_4(x + i y)`` (``elliptic.pi_periodic``):
elementary operations only, no iteration. Bodies within ``k'^2 < elliptic.M1_MIN`` (1e-18)
of the separatrix take the AGM and Carlson's ``RJ`` per time instead (a chunk at a time).
The attitude is assembled from half-angle cosines and sines, with no inverse trigonometry.
Derivatives (both modes) take the per-time functions' derivative rule of
``attjax.analytic._exact_forms``, and the per-body integrals' rules of ``elliptic`` (``RF`` and the
complete ``Pi(-n | m)``), so no iteration is differentiated; the assembly (omega, the
quaternion) is differentiated automatically.

Special cases: axisymmetric bodies need none (``k^2 = n = 0``; the relabelling always puts
the equal pair first; spinning in the equal-moment plane gives ``D1 = lambda = 0``, where the
precession term takes its limit ``t / (1 + n sn^2 u0)``); a spherical body, and any body
spinning about a single principal axis (including the intermediate one, an equilibrium on
the separatrix at ``tau = infinity``), rotates uniformly about ``omega0``; ``a = b = 0``
takes ``u0 = 0`` with a double ``where``, so gradients stay finite.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..base._checks import broadcast_batch, check_finite, concrete
from ..base._compile import at_top_level, bucket, jit
from ..base._numerics import safe_div, safe_sqrt
from ..dynamics._inertia import validate_inertia
from ..dynamics._quaternion import QuaternionState, validate_quaternion_state
from ..dynamics._rotations import (
    components,
    matrix_to_quaternion,
    multiply_components,
    quaternion_to_matrix,
    zxz_to_matrix,
)
from ..dynamics._state import insert_time_axes, unchecked
from ..dynamics._tensor import InertiaTensor, principal_axes, to_body, to_principal
from ..elliptic import M1_MIN, ellipf, ellipk, ellippi_minus
from ..typing import Times
from ._exact_forms import carlson_forms, forms_tangent, materialise, theta_forms

SPHERICAL_TOLERANCE = 1e-12  # relative spread of the moments treated as a sphere


def _relabel(moments, m0):
    """Permutation ``P`` (proper), relabelled moments ``J`` and momentum ``ms``."""
    order = jnp.argsort(moments, axis=-1)
    sorted_moments = jnp.take_along_axis(moments, order, -1)
    sorted_m = jnp.take_along_axis(m0, order, -1)
    # G^2 - 2E I_mid without cancellation (D2 of the sorted labels)
    d_mid = sum(
        sorted_m[..., i] ** 2 * (sorted_moments[..., i] - sorted_moments[..., 1]) / sorted_moments[..., i]
        for i in (0, 2)
    )
    low_gap = sorted_moments[..., 1] - sorted_moments[..., 0]
    high_gap = sorted_moments[..., 2] - sorted_moments[..., 1]
    # at d_mid == 0 (an axisymmetric body spinning in its equal-moment plane, or the
    # separatrix) take the ordering that keeps J2 != J3
    major = (d_mid > 0) | ((d_mid == 0) & (low_gap <= high_gap))
    order = jnp.where(major[..., None], order, order[..., ::-1])
    P = jnp.eye(3, dtype=moments.dtype)[order]  # (P v)_i = v[order[i]]
    flip = jnp.linalg.det(P) < 0
    P = P.at[..., 1, :].multiply(jnp.where(flip, -1.0, 1.0)[..., None])
    J = jnp.take_along_axis(moments, order, -1)
    ms = jnp.einsum("...ij,...j->...i", P, m0)
    return P, J, ms


def _unit_interval(x):
    """``x`` clamped to ``[0, 1]`` (against rounding) with derivative 1 at the ends, where
    ``jnp.clip`` halves it (axisymmetric bodies have ``k^2 = 0`` and ``k'^2 = 1`` exactly)."""
    return jnp.where(x < 0, 0.0, jnp.where(x > 1, 1.0, x))


def exact(state0, inertia, t: Times):
    """The exact torque-free motion of any rigid body at times ``t``: no stepping, O(1) per time.

    Jacobi's elliptic functions give the rates and the precession integral the attitude (the
    formulas and their sources are in this module's notes). The solution is computed in the
    principal frame of an ``InertiaTensor`` and rotated out of it. Differentiable in
    ``inertia`` and ``state0``.

    Arguments:
        state0: a ``QuaternionState``, batch broadcasting against ``inertia``.
        inertia: an ``Inertia`` or ``InertiaTensor``.
        t: times of any shape, s from the initial state.

    Returns:
        A ``QuaternionState`` with fields ``(*batch, *t.shape, ...)``. Its quaternion is the
        canonical one (``q4 >= 0``); a propagated quaternion is continuous in time and may be its
        negative, so compare attitudes through ``attitude_matrix``.

    Raises:
        ValueError: for concrete times that are not finite.

    >>> import jax.numpy as jnp
    >>> from attjax import Inertia, QuaternionState
    >>> s0 = QuaternionState(jnp.array([0.0246, 0.01, 0.003]), jnp.array([0.0, 0.0, 0.0, 1.0]))
    >>> exact(s0, Inertia(0.39499, 0.95 * 0.39499, 0.10307), jnp.linspace(0.0, 1e4, 5)).q.shape
    (5, 4)
    """
    if not isinstance(state0, QuaternionState):
        raise TypeError(f"exact expects a QuaternionState, got {type(state0).__name__}")
    validate_inertia(inertia)
    validate_quaternion_state(state0)
    times = concrete(t)
    if times is not None:
        check_finite("exact's t", times[0])
    if isinstance(inertia, InertiaTensor):
        principal, frame = principal_axes(inertia)
        omega0, q0 = to_principal(frame, jnp.asarray(state0.omega), jnp.asarray(state0.q))
        out = exact(unchecked(QuaternionState, omega=omega0, q=q0), principal, t)
        frame = insert_time_axes(frame, jnp.asarray(t), event_ndim=1)
        omega, q = to_body(frame, out.omega, out.q)
        return unchecked(QuaternionState, omega=omega, q=jnp.where(q[..., 3:] < 0, -q, q))
    batch = broadcast_batch({"state0": state0.batch_shape, "inertia": inertia.batch_shape})
    dtype = jnp.result_type(state0.omega, state0.q, inertia.Ix, inertia.Iy, inertia.Iz, float)
    shape = (*batch, *np.shape(t))
    # concrete inputs are laid out in numpy: each eager jax operation would compile a program
    xp = np if at_top_level((state0, inertia, t)) else jnp
    omega0, q0 = (
        xp.broadcast_to(xp.asarray(getattr(state0, name), dtype), (*batch, size)).reshape(-1, size)
        for name, size in (("omega", 3), ("q", 4))
    )
    moments = xp.broadcast_arrays(*(xp.asarray(x, dtype) for x in (inertia.Ix, inertia.Iy, inertia.Iz)))
    moments = xp.broadcast_to(xp.stack(moments, -1), (*batch, 3)).reshape(-1, 3)
    omega, q = _padded((omega0, q0, moments), xp.asarray(t, dtype).ravel())
    reshape = lambda x, size: jnp.asarray(x.reshape(*shape, size))  # noqa: E731
    return unchecked(QuaternionState, omega=reshape(omega, 3), q=reshape(q, 4))


MIN_STATES = 4096  # an eager evaluation is padded to at least this many states (under 1 ms)
# and only up to this many: the padded output is copied when it is cut (10,000 bodies x 1,000
# times padded to 10,240 x 1,024 ran at 0.65x the unpadded rate, measured), and a larger
# evaluation does work enough (over 5 ms) that its own compilation is less out of proportion.
# A larger one is compiled with XLA's default (fusion) emitters: at 10,000 x 1,000 the
# elemental ones ran a few per cent slower there
MAX_PADDED_STATES = 65_536


def _padded(bodies, t):
    """``_exact(*bodies, t)`` for bodies ``(B, ...)`` and times ``(T,)``, padded to buckets at
    top level, up to ``MAX_PADDED_STATES`` (``bucket(B)`` bodies, ``bucket(T)`` times and at least
    ``MIN_STATES`` states: the last body and time repeated), so that other counts within the
    buckets run the same compiled programs. Each state is computed alone, so the padding changes
    no value but for XLA compiling each shape on its own (tested: within 2 ulp; measured bit for
    bit at 100 and 200 times)."""
    n_bodies, n_times = len(bodies[0]), len(t)
    if n_bodies * n_times == 0:  # no state to evaluate (the evaluation itself needs one)
        return tuple(np.zeros((n_bodies, n_times, size), t.dtype) for size in (3, 4))
    if not at_top_level((bodies, t)):
        return _exact(*bodies, t)
    if n_bodies * n_times > MAX_PADDED_STATES:  # XLA's default emitters: faster for large evaluations
        return _exact_at_top_level(*bodies, t, default_options=True)
    padded_bodies = bucket(n_bodies)
    padded_times = bucket(max(n_times, -(-MIN_STATES // padded_bodies)))
    if (padded_bodies, padded_times) == (n_bodies, n_times):
        return _exact_at_top_level(*bodies, t)
    bodies = [np.pad(np.asarray(x), ((0, padded_bodies - n_bodies), (0, 0)), mode="edge") for x in bodies]
    t = np.pad(np.asarray(t), (0, padded_times - n_times), mode="edge")
    # cut in numpy (at most MAX_PADDED_STATES states: a few MB), where jax would compile a slice
    return tuple(np.asarray(x)[:n_bodies, :n_times] for x in _exact_at_top_level(*bodies, t))


def _exact_at_top_level(omega0, q0, moments, t, default_options=False):
    """``_exact`` as two programs: the per-body constants, then the states at ``t`` from them by
    the elementary forms alone where every body allows them (the usual case), else with both
    forms under ``lax.cond``: the Carlson forms are then not compiled, which shortens a first
    call, and the elementary forms alone run faster. With ``default_options`` (XLA's fusion
    emitters, for large evaluations) the conditional is kept: those emitters run the
    elementary forms alone at about half its rate."""
    constants, evaluate = _constants, _evaluate_times
    if default_options:
        constants, evaluate = _constants.plain, _evaluate_times.plain
    body = constants(omega0, q0, moments)
    # XLA's default emitters fuse the elementary forms alone badly: half the rate of the conditional
    elementary = not default_options and np.all(np.asarray(body["fast"]))
    return evaluate(body, t, forms="theta" if elementary else "any")


def clear_caches():
    """Drop the compiled programs of ``exact`` (for tests that patch its constants)."""
    _constants.clear_cache()
    _evaluate_times.clear_cache()


def _exact(omega0, q0, moments, t):
    """The states ``(B, T, 3)`` and ``(B, T, 4)`` of bodies ``(B, ...)`` at times ``(T,)``."""
    return _evaluate_times(_constants(omega0, q0, moments), t, forms="any")


@functools.partial(jit, static_argnames="forms")
def _evaluate_times(body, t, forms):
    """The states at times ``t`` from the per-body constants, by the elementary forms
    (``forms="theta"``, where every body allows them) or by either, per chunk (``"any"``)."""
    evaluate = _evaluate_any if forms == "any" else functools.partial(_evaluate, forms=theta_forms)
    return _in_chunks(evaluate, jax.tree.map(lambda x: x[:, None], body), t)


@jit
def _constants(omega0, q0, moments):
    """Everything in the solution that does not depend on time, per body."""
    m0 = moments * omega0
    P, J, ms = _relabel(moments, m0)
    J1, J2, J3 = J[..., 0], J[..., 1], J[..., 2]
    m1, m2, m3 = ms[..., 0], ms[..., 1], ms[..., 2]
    D1 = m2**2 * (J2 - J1) / J2 + m3**2 * (J3 - J1) / J3
    D2 = m1**2 * (J1 - J2) / J1 + m3**2 * (J3 - J2) / J3
    D3 = m1**2 * (J1 - J3) / J1 + m2**2 * (J2 - J3) / J2
    G = jnp.sqrt(jnp.sum(ms * ms, -1))
    spherical = jnp.abs(J3 - J1) <= SPHERICAL_TOLERANCE * jnp.abs(J3)
    J31 = jnp.where(spherical, 1.0, J3 - J1)  # placeholders keep the spherical branch finite
    J32 = jnp.where(spherical, 1.0, J3 - J2)
    s3 = jnp.where(m3 < 0, -1.0, 1.0)
    a = safe_sqrt(J1 * -D3 / J31)
    b = safe_sqrt(J2 * -D3 / J32)
    c = s3 * safe_sqrt(J3 * D1 / J31)
    # D1 = 0 only for an axisymmetric body spinning in its equal-moment plane (J1 = J2):
    # then k^2 = 0, k'^2 = 1, lambda = 0 and omega is constant. (D1 < 0 in the minor regime.)
    flat = D1 == 0
    D1s = jnp.where(flat, 1.0, D1)
    k2 = _unit_interval((J2 - J1) * -D3 / (J32 * D1s))
    kp2 = jnp.where(flat, 1.0, _unit_interval(J31 * D2 / (J32 * D1s)))
    lam = s3 * jnp.sign(J32) * safe_sqrt(J32 * D1 / (J1 * J2 * J3))
    spin = (a == 0) | (b == 0)  # pure spin about the major or minor axis
    phi0 = jnp.where(spin, 0.0, jnp.arctan2(safe_div(m2, b), safe_div(m1, a)))
    n = J3 * (J2 - J1) / (J1 * J32)
    K, Pi_complete = ellipk(k2, kp2), ellippi_minus(n, k2, kp2)  # once per body
    u0 = ellipf(phi0, k2, kp2)
    # A sphere, and any body spinning about one principal axis (the intermediate one too:
    # that equilibrium sits on the separatrix, at tau = infinity), rotates uniformly about
    # the fixed omega0: q(t) = q_w(|w| t) * q0.
    uniform = spherical | (jnp.sum(omega0 != 0, axis=-1) <= 1)
    rate = jnp.linalg.norm(omega0, axis=-1)
    theta0 = jnp.arctan2(jnp.hypot(m1, m2), m3)
    alpha, beta = jnp.sqrt(J1 / jnp.abs(J31)), jnp.sqrt(J2 / jnp.abs(J32))
    psi0 = jnp.arctan2(alpha * jnp.cos(phi0), beta * jnp.sin(phi0))
    Z_0 = zxz_to_matrix(jnp.stack([jnp.zeros_like(theta0), theta0, psi0], -1))
    body = dict(
        k2=k2,
        kp2=kp2,
        K=K,
        Pi_complete=Pi_complete,
        n=n,
        lam=lam,
        u0=u0,
        phi0=phi0,
        uniform=uniform,
        a=a,
        b=b,
        c=c,
        alpha=alpha,
        beta=beta,
        precession=(G / J3, G * J31 / (J1 * J3)),
        # omega = P^T (ms(t) / J), as nine per-body coefficients
        to_omega=[components(P[..., k, :] / J[..., k, None]) for k in range(3)],
        # A(t) = P^T Z(t) [Z(0)^T P A0]: two constant quaternions per body
        left=components(matrix_to_quaternion(jnp.swapaxes(P, -1, -2))),
        right=components(matrix_to_quaternion(jnp.swapaxes(Z_0, -1, -2) @ P @ quaternion_to_matrix(q0))),
        # a uniform rotation, q(t) = (sin(|w| t / 2) w / |w|, cos(|w| t / 2)) * q0
        half_rate=rate / 2,
        axis=components(omega0 / jnp.where(rate > 0, rate, 1.0)[..., None]),
        q0=components(q0),
        omega0=components(omega0),
    )
    body["fast"] = uniform | (kp2 >= M1_MIN)
    return body


def free_flow(omega, q, moments, h):
    """The exact torque-free map over a time ``h`` (a scalar, of either sign) of ``n`` bodies in
    their principal frames: ``omega (n, 3)``, ``q (n, 4)``, ``moments (n, 3)``. The returned
    quaternion keeps the sign nearer ``q``, so a sequence of maps stays continuous."""
    omega_h, q_h = _exact(omega, q, moments, jnp.reshape(h, (1,)))
    q_h = q_h[:, 0]
    return omega_h[:, 0], jnp.where(jnp.sum(q_h * q, -1, keepdims=True) < 0, -q_h, q_h)


CHUNK_STATES = 65_536  # states evaluated per loop step: their intermediates stay in cache


def _in_chunks(evaluate, body, t):
    """``evaluate(body, t)`` for bodies ``(B, 1)`` and times ``(T,)``, in chunks of about
    ``CHUNK_STATES`` states (over bodies, or over times for few bodies).

    Measured on CPU: XLA stores about a dozen intermediate arrays per state, and in
    cache-sized chunks that costs a third less time than over the whole batch at once.
    Chunks divide the batch where a divisor is near, as padding costs a copy of the output.
    """
    n_bodies, n_times = jax.tree.leaves(body)[0].shape[0], t.shape[0]
    if n_bodies * n_times <= 2 * CHUNK_STATES:
        return evaluate(body, t)
    # derivatives recompute each chunk's intermediates instead of storing them all
    evaluate = jax.checkpoint(evaluate)
    by_bodies = n_times <= CHUNK_STATES // 2 or n_bodies >= 2 * n_times
    total = n_bodies if by_bodies else n_times
    size = _chunk_size(total, max(1, CHUNK_STATES // (n_times if by_bodies else n_bodies)))
    count = -(-total // size)
    pad = lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], count * size - total, 0)])  # noqa: E731
    if by_bodies:
        chunks = jax.tree.map(lambda x: pad(x).reshape(count, size, *x.shape[1:]), body)
        out = jax.lax.map(lambda b: evaluate(b, t), chunks)
        return tuple(x.reshape(count * size, *x.shape[2:])[:total] for x in out)
    out = jax.lax.map(lambda tc: evaluate(body, tc), pad(t).reshape(count, size))
    return tuple(jnp.moveaxis(x, 0, 1).reshape(n_bodies, count * size, -1)[:, :total] for x in out)


def _chunk_size(total, target):
    """A divisor of ``total`` in ``(target / 2, target]`` if there is one, else ``target``."""
    target = min(target, total)
    return next((size for size in range(target, target // 2, -1) if total % size == 0), target)


@jax.custom_jvp
def _evaluate_any(body, t):
    """Elementary forms per time where every body allows them, else Carlson's (any ``k'^2``)."""
    return jax.lax.cond(
        jnp.all(body["fast"]),
        functools.partial(_evaluate, forms=theta_forms),
        functools.partial(_evaluate, forms=carlson_forms),
        body,
        t,
    )


@_evaluate_any.defjvp
def _evaluate_any_jvp(primals, tangents):
    """The per-time forms' tangent from their partial derivatives (``attjax.analytic._exact_forms``),
    computed in the same conditional as plain values; the rest by automatic differentiation."""
    (body, t), (body_dot, t_dot) = primals, tangents
    forms, partials = jax.lax.cond(
        jnp.all(body["fast"]),
        functools.partial(theta_forms, partials=True),
        functools.partial(carlson_forms, partials=True),
        body,
        t,
    )
    forms_dot = forms_tangent(forms, partials, body, body_dot, t, t_dot)
    assemble = functools.partial(_assemble, tangents=True)
    return jax.jvp(assemble, (body, t, forms), (body_dot, t_dot, forms_dot))


def _evaluate(body, t, forms):
    """The state at times ``t`` from the per-body constants."""
    return _assemble(body, t, materialise(*forms(body, t)))


def _assemble(body, t, forms, tangents=False):
    """The state from ``sn, cn, dn`` of the phase and the precession integral, one component
    array at a time; ``tangents``: it is differentiated (in forward mode), so the quaternion
    is stored before its last uses (a cost in the plain evaluation)."""
    sn, cn, dn, per_rate = forms
    ms_t = (body["a"] * cn, body["b"] * sn, body["c"] * dn)
    omega = [
        sum(coefficient * m for coefficient, m in zip(row, ms_t, strict=True))
        for row in zip(*body["to_omega"], strict=True)
    ]
    # Attitude of the relabelled body in the invariable frame, Z = R3(psi) R1(theta) R3(phi),
    # from half-angle cosines and sines (no inverse trigonometry; the quaternion's overall
    # sign is fixed at the end): theta from ms(t), psi = atan2(alpha cn, beta sn) (regular at
    # pure spin), phi = G t / J3 + G (J3 - J1) / (J1 J3) per_rate.
    half_theta = _half_angle(ms_t[2], jnp.sqrt(ms_t[0] * ms_t[0] + ms_t[1] * ms_t[1]))
    half_psi = _half_angle(body["beta"] * sn, body["alpha"] * cn)
    uniform = body["uniform"]
    secular, periodic = body["precession"]
    half_phi = jnp.where(uniform, body["half_rate"] * t, 0.5 * (secular * t + periodic * per_rate))
    cf, sf = materialise(jnp.cos(half_phi), jnp.sin(half_phi))
    q = multiply_components(
        multiply_components(body["left"], _zxz_quaternion((cf, sf), half_theta, half_psi)), body["right"]
    )
    if tangents:  # else each component's tangent recomputes the chain (jvp 10x slower)
        q = materialise(*q)
    q_uniform = multiply_components((*(sf * e for e in body["axis"]), cf), body["q0"])
    q = [jnp.where(uniform, u, v) for u, v in zip(q_uniform, q, strict=True)]
    flip = jnp.where(q[3] < 0, -1.0, 1.0)
    omega = [jnp.where(uniform, w0, w) for w0, w in zip(body["omega0"], omega, strict=True)]
    return jnp.stack(omega, -1), jnp.stack([flip * x for x in q], -1)


def _half_angle(x, y):
    """``(cos(a/2), sin(a/2))`` of ``a = atan2(y, x)``, up to a common sign, without cancellation."""
    r = jnp.sqrt(x * x + y * y)
    right = x >= 0
    c, s = jnp.where(right, r + x, y), jnp.where(right, y, r - x)
    norm = jnp.sqrt(c * c + s * s)
    inverse = 1 / jnp.where(norm > 0, norm, 1.0)
    return jnp.where(norm > 0, c * inverse, 1.0), s * inverse  # a = 0 at x = y = 0


def _zxz_quaternion(half_phi, half_theta, half_psi):
    """``q3(psi) * q1(theta) * q3(phi)`` from the half angles' ``(cos, sin)`` pairs."""
    (cf, sf), (ct, st), (cp, sp) = half_phi, half_theta, half_psi
    return (
        st * (cp * cf + sp * sf),
        st * (sf * cp - cf * sp),
        ct * (sf * cp + cf * sp),
        ct * (cf * cp - sf * sp),
    )
