"""Fixed-step RK4 under ``lax.scan``: ``propagate`` for every state type."""

import functools
import math
import operator

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import broadcast_batch, check_finite, concrete
from ._inertia import validate_inertia
from ._state import from_rows, representation_of, to_rows


def rk4_step(derivative, y, dt, args):
    """One classical RK4 step of ``y' = derivative(y, args)`` on any pytree ``y``."""
    axpy = lambda a, x, y: jax.tree_util.tree_map(lambda xi, yi: yi + a * xi, x, y)  # noqa: E731
    k1 = derivative(y, args)
    k2 = derivative(axpy(dt / 2, k1, y), args)
    k3 = derivative(axpy(dt / 2, k2, y), args)
    k4 = derivative(axpy(dt, k3, y), args)
    return jax.tree_util.tree_map(
        lambda yi, a, b, c, d: yi + (dt / 6) * (a + 2 * (b + c) + d), y, k1, k2, k3, k4
    )


def _float_dtype(*trees):
    leaves = [x for t in trees for x in jax.tree_util.tree_leaves(t)]
    dtype = jnp.result_type(*leaves)
    if not jnp.issubdtype(dtype, jnp.floating):
        if jnp.issubdtype(dtype, jnp.complexfloating):
            raise ValueError(f"states and inertia must be real, got dtype {dtype}")
        dtype = jnp.result_type(float)
    return dtype


def propagate(state0, inertia, *, dt, n_steps, save_every=1):
    """Propagate torque-free rotation with fixed-step RK4.

    ``state0`` is a ``QuaternionState``, ``EulerState`` or ``AndoyerState`` (the
    representation that is integrated); its batch shape broadcasts with ``inertia``'s, so an ``Inertia`` whose
    ``Iy`` is an array sweeps ``Iy/Ix``. Every ``save_every``-th state is saved,
    ``t = 0`` included: ``n_saved = n_steps // save_every + 1`` (steps after the last
    saved sample are not taken). ``save_every=n_steps`` keeps the final state only.

    Returns ``(t, states)``: ``t`` of shape ``(n_saved,)`` and a state of the same type
    with fields of shape ``(*batch, n_saved, ...)``. The float dtype is that of the
    inputs (float64 needs ``jax_enable_x64``). Differentiable with ``jax.grad`` and
    ``jax.jacfwd`` in ``inertia`` and ``state0``; concrete inputs are validated eagerly.

    >>> import jax.numpy as jnp
    >>> from attjax import Inertia, QuaternionState, propagate
    >>> s0 = QuaternionState(jnp.array([0.0246, 0.01, 0.0]), jnp.array([0.0, 0.0, 0.0, 1.0]))
    >>> t, traj = propagate(s0, Inertia(0.39499, 0.39499, 0.10307), dt=1.0, n_steps=100, save_every=10)
    >>> t.shape, traj.q.shape
    ((11,), (11, 4))
    """
    rep = representation_of(state0)
    n_steps = _positive_int("n_steps", n_steps)
    save_every = _positive_int("save_every", save_every)
    if save_every > n_steps:
        raise ValueError(f"save_every must not exceed n_steps, got {save_every=} > {n_steps=}")
    dt_value = concrete(dt)
    if dt_value is not None:
        dt_value = check_step(dt_value[0])
    validate_inertia(inertia)
    if rep.check is not None:
        rep.check(state0, dt_value if dt_value is not None else np.nan)
    batch = broadcast_batch({"state0": state0.batch_shape, "inertia": inertia.batch_shape})

    dtype = _float_dtype(state0, inertia)
    cast = lambda x: jnp.asarray(x, dtype)  # noqa: E731
    state0, inertia = jax.tree_util.tree_map(cast, (state0, inertia))
    t, states, flags = _propagate(
        rep, state0, inertia, cast(dt), n_steps=n_steps, save_every=save_every, batch=batch
    )
    if flags is not None and concrete(flags) is not None:
        rep.warn(flags, t)
    return t, states


def check_step(dt):
    """A concrete step as a numpy scalar, or ``ValueError`` unless it is one finite positive number."""
    dt = np.asarray(dt)
    if dt.shape != ():
        raise ValueError(f"dt must be a scalar, got shape {dt.shape}")
    check_finite("dt", dt)
    if not dt > 0:
        raise ValueError(f"dt must be positive, got dt={dt}")
    return dt


def _positive_int(name, value):
    try:
        value = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an integer, got {value!r}") from None
    if value < 1:
        raise ValueError(f"{name} must be at least 1, got {name}={value}")
    return value


# Tuning of the top-level (untransformed) call, measured on a 2-core AVX-512 CPU with B1/B2
# of scripts/bench.py: letting XLA use 512-bit vectors and unrolling the steps between two
# saved samples take RK4 from 6.3e7 to 1.1e8 body-steps/s; an unroll that divides the loop
# length is best (5 beats 4 for 10 steps) and 8 gains nothing. Unrolling the scan that
# stacks saved samples, or differentiating unrolled loops, multiplies compile time by 30
# (0.3 s -> 9 s), so neither is done: under jit, grad or vmap the plain core runs.
MAX_UNROLL = 5
_CPU_OPTIONS = {"xla_cpu_prefer_vector_width": 512}
_STATIC = ("rep", "n_steps", "save_every", "batch", "unroll")


def _unroll(length):
    return max(d for d in range(1, MAX_UNROLL + 1) if length % d == 0)


@functools.cache
def cpu_compiler_options():
    """``_CPU_OPTIONS`` where the backend is a CPU and this jaxlib accepts them, else ``{}``."""
    if jax.default_backend() == "cpu":
        try:
            jax.jit(lambda x: x + 1, compiler_options=_CPU_OPTIONS).lower(1.0).compile()
            return _CPU_OPTIONS
        except Exception:  # an XLA without the option: plain compilation is correct, only slower
            pass
    return {}


@functools.cache
def _tuned_core():
    """The jitted core with CPU-specific XLA options, where this backend and jaxlib accept them."""
    options = cpu_compiler_options()
    if not options:
        return _plain_core
    return jax.jit(_propagate_core, static_argnames=_STATIC, compiler_options=options)


def _propagate(*args, save_every, **kwargs):
    # XLA accepts compiler options only on a top-level jit: under the caller's jit, grad or
    # vmap (any traced input) the plain core runs, without unrolling.
    if any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(args)):
        return _plain_core(*args, save_every=save_every, unroll=1, **kwargs)
    return _tuned_core()(*args, save_every=save_every, unroll=_unroll(save_every), **kwargs)


def _propagate_core(rep, state0, inertia, dt, *, n_steps, save_every, batch, unroll):
    """The whole propagation, traced once per representation, shapes and step counts."""
    n = math.prod(batch)
    y0 = to_rows(state0, batch, n)
    if inertia.batch_shape != ():
        inertia = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, batch).reshape(n), inertia)
    coefficients = rep.coefficients(inertia)
    flag0 = None if rep.singular is None else jnp.zeros(n, bool)

    def step(_, carry):
        y, flag = carry
        y_next = rk4_step(rep.derivative, y, dt, coefficients)
        if flag is not None:
            flag = flag | rep.singular(y, y_next, dt)
        return y_next, flag

    def advance(carry, _):
        if save_every > 1:
            carry = jax.lax.fori_loop(0, save_every, step, carry, unroll=unroll)
        else:
            carry = step(0, carry)
        return carry, carry

    n_saved = n_steps // save_every + 1
    _, (ys, flags) = jax.lax.scan(advance, (y0, flag0), None, length=n_saved - 1)
    ys = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), y0, ys)
    if flags is not None:
        flags = jnp.concatenate([flag0[None], flags])
        ys = jax.tree_util.tree_map(lambda x: jnp.where(flags, jnp.nan, x), ys)
        flags = jnp.moveaxis(flags, 0, 1).reshape(*batch, n_saved)
    t = jnp.arange(n_saved, dtype=dt.dtype) * (save_every * dt)
    return t, from_rows(ys, batch, time_axis=True), flags


_plain_core = jax.jit(_propagate_core, static_argnames=_STATIC)
