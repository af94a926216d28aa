"""The one integration loop (a pluggable solver step, pluggable observers) and ``propagate``.

``integrate`` advances component rows (see ``_state``) by ``observer.every`` solver steps
between two samples (unrolled, see ``_compile``) inside one ``lax.scan`` over the samples,
and hands each sample to the observer: ``propagate`` keeps every k-th state
(``SaveEvery``), ``sweep`` accumulates its summaries (``SweepSummaries``), ``fit_inertia``
calls ``propagate``. Between steps the state is carried as ``_compile.carry_layout`` packs
it. Right-hand sides are ``field(t, y, args)``; the loop-invariant terms
(inertia coefficients, the laid-out torques) are prepared once, before the loop.
"""

import functools
import math
import operator

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import broadcast_batch, check_finite, check_increasing, concrete
from ._compile import LoopCompiler, at_top_level, bucket, carry_layout, is_traced
from ._observers import SaveEvery
from ._solvers import RK4, AbstractSolver
from ._state import from_rows, representation_of, to_rows
from ._status import CHECKS, check_step_size, report, trajectory_status
from ._terms import VectorField, terms_for
from ._typing import Scalar, Times
from ._vector_field import as_dynamics, unchecked_dynamics, unroll_cap


def integrate(
    field,
    solver,
    observer,
    y0,
    t0,
    dt,
    *,
    n_steps,
    monitor=None,
    unroll=1,
    checkpoint=False,
    grid=None,
    live=None,
):
    """Advance ``y0`` by ``n_steps`` steps of ``solver``, sampling every ``observer.every``.

    ``monitor(before, after, dt)``, if given, flags bodies per step (the flags are or-ed and
    handed to the observer). Step ``i`` starts at ``t0 + i dt``; sample ``k`` (from 1) is at
    ``t0 + k h``, ``h = every dt``.

    Returns ``(observer.finish(...), solver.failed(final solver state))``.

    ``live``, if given (a traced count), takes the steps of the first ``live`` blocks only: the
    others (padding the blocks to a bucket, after the last sample) take steps of zero length.

    ``grid``, if given, is a pair ``(starts, ends)`` of ``(n_blocks,)`` times in place of the
    uniform blocks (``t0``, ``dt`` and ``n_steps`` are then unused): block ``k`` takes
    ``every`` equal steps from ``starts[k]`` to ``ends[k]`` and is sampled at ``ends[k]``.

    ``checkpoint`` changes only reverse-mode derivatives: each sample's block of steps, and
    within a long block each segment of about ``sqrt(every)`` steps, is recomputed in the
    reverse pass instead of having its intermediates stored (see ``segment_length``).
    """
    every = observer.every
    if grid is not None:
        starts, ends = grid
        t0, dt = starts[0], (ends[0] - starts[0]) / every
        n_steps = every * len(starts)
    n_blocks, rest = divmod(n_steps, every)
    rest = rest if observer.partial_block else 0
    h = every * dt
    terms = terms_for(solver.term_structure, field)
    state0 = solver.init(terms, t0, y0, dt)
    flag0 = None if monitor is None else jnp.zeros(jnp.shape(jax.tree_util.tree_leaves(y0)[0]), bool)
    carry0 = observer.init(t0, y0, field)
    pack, unpack = carry_layout(y0)

    def steps(start, dt, first, count, state, unroll):
        def one(i, state):
            packed, solver_state, flag = state
            y = unpack(packed)
            y_next, solver_state = solver.step(terms, start + (first + i) * dt, y, dt, solver_state)
            if flag is not None:
                flag = flag | monitor(y, y_next, dt)
            return pack(y_next), solver_state, flag

        if count == 1:
            return one(0, state)
        size = segment_length(count) if checkpoint else count
        if size == count:
            return jax.lax.fori_loop(0, count, one, state, unroll=unroll)

        @functools.partial(jax.checkpoint, prevent_cse=False)
        def segment(j, state):
            return jax.lax.fori_loop(0, size, lambda i, s: one(j * size + i, s), state)

        n_segments = count // size
        state = jax.lax.fori_loop(0, n_segments, segment, state)
        return jax.lax.fori_loop(n_segments * size, count, one, state)

    def materialized(state):
        return jax.lax.optimization_barrier(state) if observer.materialize else state

    def block(carry, k):
        state, observed = carry
        # a block past the live ones takes steps of zero length: it leaves the state as it is,
        # and the live blocks' arithmetic is the same as without them
        step = dt if live is None else jnp.where(k < live, dt, jnp.zeros_like(dt))
        state = materialized(steps(t0, step, k * every, every, state, unroll))
        observed, out = observer.update(observed, t0 + (k + 1) * h, h, unpack(state[0]), state[2], field)
        return (state, observed), out

    def grid_block(carry, interval):
        (state, observed), (start, end) = carry, interval
        state = materialized(steps(start, (end - start) / every, 0, every, state, unroll))
        observed, out = observer.update(observed, end, end - start, unpack(state[0]), state[2], field)
        return (state, observed), out

    body, xs = (block, jnp.arange(n_blocks, dtype=dt.dtype)) if grid is None else (grid_block, grid)
    if checkpoint:
        body = jax.checkpoint(body, prevent_cse=False)
    (state, observed), outputs = jax.lax.scan(body, ((pack(y0), state0, flag0), carry0), xs)
    if rest:
        state = steps(t0, dt, n_blocks * every, rest, state, math.gcd(rest, unroll))
        observed, _ = observer.update(
            observed, t0 + n_steps * dt, rest * dt, unpack(state[0]), state[2], field
        )
    finished = observer.finish(observed, outputs, y0, unpack(state[0]), state[2], field)
    return finished, solver.failed(state[1])


SEGMENT_MIN = 16  # blocks of more steps than this are checkpointed in segments


def segment_length(count):
    """Steps per checkpointed segment of a block of ``count`` steps: ``ceil(sqrt(count))``
    above ``SEGMENT_MIN`` steps (else the whole block). Reverse mode then stores one carry per
    segment and one segment's intermediates at a time, ``O(sqrt(count))`` in all, for one
    extra forward pass (measured in scripts/bench.py, B9)."""
    return count if count <= SEGMENT_MIN else math.isqrt(count - 1) + 1


def _loop(state0, dynamics, t0, dt, grid, live, *, rep, solver, observer, n_steps, batch, unroll, checkpoint):
    """One run on the broadcast batch ``batch``, traced once per static configuration."""
    n = math.prod(batch)
    rows, axes = dynamics.flatten_batch(batch, n)
    field = VectorField(rep.derivative, rep.prepare(rows, axes, batch, n))
    return integrate(
        field, solver, observer, to_rows(state0, batch, n), t0, dt,
        n_steps=n_steps, monitor=rep.singular, unroll=unroll, checkpoint=checkpoint, grid=grid, live=live,
    )  # fmt: skip


LOOP = LoopCompiler(
    _loop,
    ("rep", "solver", "observer", "n_steps", "batch", "unroll", "checkpoint"),
    untraced={"checkpoint": False},  # only differentiation, always traced, sees checkpoints
)


def run(
    state0, dynamics, t0, dt, *, observer, n_steps, batch, solver=None, checkpoint=True, grid=None, live=None
):
    """The compiled loop on ``state0`` (any state type) and a ``Dynamics``, cast and laid out
    (on the blocks ``grid``, if given, and with steps in the first ``live`` blocks only, if
    given: see ``integrate``). At top level, the solver's ``first_try`` runs first, if it has one, and
    the solver itself only if that run failed."""
    rep = representation_of(state0)
    solver = solver or RK4()
    arguments = (state0, dynamics, t0, dt, grid, live)
    first = solver.first_try(state0, dynamics.inertia, dt) if at_top_level(arguments) else None
    for attempt in (first, solver):
        if attempt is None:
            continue
        caps = [c for c in (unroll_cap(dynamics, rep), attempt.max_unroll) if c is not None]
        most = min([observer.max_unroll, *caps])
        out, failed = LOOP(
            *arguments, every=observer.every, most=most, rep=rep, solver=attempt, observer=observer,
            n_steps=n_steps, batch=batch, checkpoint=checkpoint,
        )  # fmt: skip
        if attempt is solver or not bool(failed):
            return out


def propagate(
    state0,
    inertia,
    *,
    dt: Scalar,
    n_steps=None,
    save_every=None,
    t0: Scalar | None = None,
    times: Times | None = None,
    torque=None,
    rotor_momentum=None,
    solver=None,
    checkpoint=True,
    status=False,
    check="warn",
):
    """Propagate the rotation of a rigid body (or gyrostat) with a fixed-step solver (RK4).

    ``state0`` is a ``QuaternionState``, ``EulerState`` or ``AndoyerState`` (the
    representation that is integrated); ``inertia`` an ``Inertia`` (principal moments) or an
    ``InertiaTensor``. ``torque``: ``None``, one torque ``torque(t, state, args) -> (3,)``
    (``GravityGradient``, ``ConstantTorque`` or a function of your own) or a list of them;
    ``rotor_momentum``: ``None``, the wheels' momentum ``h`` in body axes ``(..., 3)`` or a
    function ``h(t)``. Euler's equations are ``J omega' = tau - omega x (J omega + h) - h'``.
    Batch shapes of ``state0``, ``inertia``, the torques' fields and ``rotor_momentum``
    broadcast, so an ``Inertia`` whose ``Iy`` is an array sweeps ``Iy/Ix``.

    Steps run from ``t0`` (default 0); every ``save_every``-th state (default 1) is saved,
    ``t0`` included: ``n_saved = n_steps // save_every + 1`` (steps after the last saved
    sample are not taken). ``save_every=n_steps`` keeps the final state only. Or give
    ``times`` instead of ``n_steps``, ``save_every`` and ``t0``: the states at these times
    (increasing, at any spacing and with gaps, ``times[0]`` the start), each interval taken
    in equal steps of at most ``dt`` (see ``time_blocks``). ``solver`` is ``RK4()`` (the
    default) or ``Splitting(scheme)``, the exact free flow composed with torque kicks, for
    long horizons. ``checkpoint`` (reverse mode only): recompute the steps between stored
    checkpoints in the reverse pass, ``O(sqrt(n_steps))`` memory for about one extra forward
    pass; ``False`` stores every step's intermediates (faster while they fit in memory).

    Returns ``(t, states)``: ``t`` of shape ``(n_saved,)`` and a state of the same type
    with fields of shape ``(*batch, n_saved, ...)``; with ``status=True``, ``(t, states,
    status)``, the ``Status`` of each body (which ones became non-finite or singular, and
    where), under ``jit`` and ``vmap`` too. ``check``: ``"warn"`` (the default) warns when an
    eager call's states are not finite (``NonFiniteWarning``), ``"raise"`` raises instead,
    also from inside ``jit`` (a ``JaxRuntimeError`` carrying the message), ``None`` does
    neither. A concrete ``dt |omega|`` above ``RK4_MAX_STEP_ANGLE`` warns before the run
    (``StepSizeWarning``). The float dtype is that of the
    inputs (float64 needs ``jax_enable_x64``). Differentiable with ``jax.grad`` and
    ``jax.jacfwd`` in every array input (``times`` excepted); concrete inputs are validated
    eagerly.

    >>> import jax.numpy as jnp
    >>> from attjax import Inertia, QuaternionState, propagate
    >>> s0 = QuaternionState(jnp.array([0.0246, 0.01, 0.0]), jnp.array([0.0, 0.0, 0.0, 1.0]))
    >>> t, traj = propagate(s0, Inertia(0.39499, 0.39499, 0.10307), dt=1.0, n_steps=100, save_every=10)
    >>> t.shape, traj.q.shape
    ((11,), (11, 4))
    >>> t, traj = propagate(s0, Inertia(0.39499, 0.39499, 0.10307), dt=1.0, times=[0.0, 17.0, 30.0, 60.0])
    >>> traj.omega.shape
    (4, 3)
    """
    rep = representation_of(state0)
    if check not in CHECKS:
        raise ValueError(f"check must be one of {CHECKS}, got {check!r}")
    if times is None:
        if n_steps is None:
            raise ValueError("propagate needs n_steps (with save_every and t0), or times")
        n_steps = positive_int("n_steps", n_steps)
        save_every = 1 if save_every is None else positive_int("save_every", save_every)
        if save_every > n_steps:
            raise ValueError(f"save_every must not exceed n_steps, got {save_every=} > {n_steps=}")
        t0 = 0.0 if t0 is None else t0
        check_time("t0", t0)
    else:
        uniform = {"n_steps": n_steps, "save_every": save_every, "t0": t0}
        given = [name for name, value in uniform.items() if value is not None]
        if given:
            raise ValueError(f"give times or {', '.join(given)}, not both (times[0] is the start)")
    dt_value = concrete(dt)
    if dt_value is not None:
        dt_value = check_step(dt_value[0])
    if solver is not None:
        if not isinstance(solver, AbstractSolver):
            raise TypeError(f"solver must be an attjax solver such as attjax.RK4(), got {solver!r}")
        solver.check(state0)
    dynamics = as_dynamics(inertia, torque, rotor_momentum)
    if rep.check is not None:
        rep.check(state0, dt_value if dt_value is not None else np.nan)
    batch = broadcast_batch({"state0": state0.batch_shape, **dynamics.batch_shapes})
    limit = (solver or RK4()).max_step_angle
    if dt_value is not None and limit is not None:
        check_step_size(state0, dynamics.inertia, dt_value, limit, type(solver or RK4()).__name__)
    dtype = float_dtype(state0, dynamics)
    state0, dynamics = cast_inputs(dtype, state0, dynamics)
    if times is None:
        dt, t0 = jnp.asarray(dt, dtype), jnp.asarray(t0, dtype)
        n_saved, live, keep = n_steps // save_every + 1, None, None
        if _padded_blocks(state0, dynamics, n_saved - 1, save_every, batch) > n_saved - 1:
            # the blocks after the last sample take steps of zero length; their samples are cut off
            live, n_steps = np.asarray(n_saved - 1, dtype), bucket(n_saved - 1) * save_every
            keep = np.arange(n_saved)
        ys, flags = _propagate(
            state0, dynamics, t0, dt, None, n_steps=n_steps, every=save_every, batch=batch, solver=solver,
            checkpoint=bool(checkpoint), live=live,
        )  # fmt: skip
        if keep is None:
            t = t0 + jnp.arange(n_saved, dtype=dtype) * (save_every * dt)
        else:  # the same arithmetic in numpy, which compiles nothing for a new count
            t = jnp.asarray(np.asarray(t0) + np.arange(n_saved, dtype=dtype) * (save_every * np.asarray(dt)))
    else:
        if dt_value is None:
            raise ValueError("with times, dt (the largest step) must be concrete: it lays out the steps")
        t = check_times(times)
        every, starts, ends, index = time_blocks(t, float(dt_value))
        extra = _padded_blocks(state0, dynamics, len(starts), every, batch) - len(starts)
        starts, ends = (np.append(x, np.full(extra, t[-1])) for x in (starts, ends))  # empty blocks
        grid = (jnp.asarray(starts, dtype), jnp.asarray(ends, dtype))
        keep = None if extra == 0 else np.asarray(index)
        ys, flags = on_grid(
            state0, dynamics, grid, every, index if keep is None else False, batch, solver, bool(checkpoint)
        )
        t, n_saved = jnp.asarray(t, dtype), len(t)
    states = from_rows(ys, batch, time_axis=True)
    if flags is not None:
        flags = jnp.moveaxis(flags, 0, 1).reshape(*batch, -1)
    if keep is not None:  # a padded run's samples, taken in numpy: no program compiles per count
        take = lambda x: jnp.asarray(np.take(np.asarray(x), keep, axis=len(batch)))  # noqa: E731
        states, flags = jax.tree_util.tree_map(take, (states, flags))
    outcome = trajectory_status(states, flags, len(batch))
    warned = flags is not None and check == "warn" and concrete(flags) is not None
    if warned:
        rep.warn(flags, t)
    report(outcome, t, check, explained=warned)
    return (t, states, outcome) if status else (t, states)


MAX_PADDED_BODY_STEPS = 2**20  # runs of up to this many body-steps are padded (some 10-20 ms)


def _padded_blocks(state0, dynamics, n_blocks, every, batch):
    """The count of blocks a run of ``n_blocks`` blocks of ``every`` steps takes: at top level, for
    a run of up to ``MAX_PADDED_BODY_STEPS`` body-steps, its bucket, so that other counts in the
    bucket run the same compiled program. The padding's blocks take steps of zero length after
    the last sample (up to 25% more steps: a few ms, where compiling again takes a second or
    more), and change no sample (tested: bit for bit). A larger run is not padded: its work
    would grow by as much, and its compilation is a smaller part of it."""
    if not at_top_level((state0, dynamics)) or math.prod(batch) * n_blocks * every > MAX_PADDED_BODY_STEPS:
        return n_blocks
    return bucket(n_blocks)


def _propagate(state0, dynamics, t0, dt, grid, *, n_steps, every, batch, solver, checkpoint, live=None):
    return run(
        state0, dynamics, t0, dt, observer=SaveEvery(every), n_steps=n_steps, batch=batch,
        solver=solver, checkpoint=checkpoint, grid=grid, live=live,
    )  # fmt: skip


def on_grid(state0, dynamics, grid, every, index, batch, solver=None, checkpoint=True):
    """``(ys, flags)`` of ``propagate``'s loop on the blocks ``grid = (starts, ends)`` (traced or
    not) of ``every`` steps, at the block ends ``index`` (see ``time_blocks``; every sample, the
    start and each block's end, if ``index`` is ``False``), for inputs already validated, cast
    and broadcast to ``batch``. ``index`` may be traced."""
    starts, ends = grid
    ys, flags = _propagate(
        state0, dynamics, starts[0], ends[0] - starts[0], grid, n_steps=every * len(starts), every=every,
        batch=batch, solver=solver, checkpoint=checkpoint,
    )  # fmt: skip
    if index is False:
        return ys, flags
    index = index if is_traced(index) else np.asarray(index)  # data (a fit's) or a layout
    return jax.tree_util.tree_map(lambda x: x[index], ys), None if flags is None else flags[index]


def check_times(times):
    """Concrete sample times as a float64 numpy array, or ``ValueError`` naming the bad value:
    1-D, at least two, finite and strictly increasing."""
    values = concrete(times)
    if values is None:
        raise ValueError("times must be concrete (the steps are laid out from them), not traced")
    t = np.asarray(values[0], float)
    if t.ndim != 1 or len(t) < 2:
        raise ValueError(f"times must be a 1-D array of at least 2 times, got shape {t.shape}")
    check_finite("times", t)
    check_increasing("times", "times", t)
    return t


def time_blocks(t, dt):
    """``(every, starts, ends, index)``: the blocks of ``every`` equal steps of at most ``dt``
    that cover the intervals of the increasing times ``t``, and the block after which each
    sample falls (``index[0] = 0``: the start).

    ``every`` takes the median interval in steps of ``dt``; an interval that is longer (a
    gap) is split into as many equal blocks as it needs, a shorter one takes shorter steps.

    >>> every, starts, ends, index = time_blocks(np.array([0.0, 17.0, 30.0, 60.0]), 1.0)
    >>> every, ends.tolist(), index.tolist()
    (17, [17.0, 30.0, 45.0, 60.0], [0, 1, 2, 4])
    """
    gaps = np.diff(t)
    slack = 1 - 1e-12  # an interval a rounding error over a whole number of steps needs no more
    every = max(1, math.ceil(float(np.median(gaps)) / dt * slack))
    parts = np.maximum(1, np.ceil(gaps / (every * dt) * slack)).astype(int)
    interval = np.repeat(np.arange(len(gaps)), parts)
    within = np.arange(len(interval)) - np.repeat(np.cumsum(parts) - parts, parts)
    starts = t[interval] + gaps[interval] * within / parts[interval]
    return every, starts, np.append(starts[1:], t[-1]), np.concatenate([[0], np.cumsum(parts)])


def float_dtype(*trees):
    """The floating dtype of the inputs' array leaves (the default float for integers)."""
    leaves = [x for t in trees for x in jax.tree_util.tree_leaves(t)]
    dtype = jnp.result_type(*leaves)
    if not jnp.issubdtype(dtype, jnp.floating):
        if jnp.issubdtype(dtype, jnp.complexfloating):
            raise ValueError(f"states and inertia must be real, got dtype {dtype}")
        dtype = jnp.result_type(float)
    return dtype


def cast_inputs(dtype, state, dynamics):
    """State, inertia and rotor momentum as ``dtype``; the torques' floating leaves too (their
    integer leaves, if any, stay)."""
    cast = lambda x: jnp.asarray(x, dtype)  # noqa: E731
    inexact = lambda x: cast(x) if jnp.issubdtype(jnp.result_type(x), jnp.inexact) else x  # noqa: E731
    torque = None if dynamics.torque is None else jax.tree_util.tree_map(inexact, dynamics.torque)
    rotor = dynamics.rotor_momentum
    rotor = rotor if rotor is None or callable(rotor) else cast(rotor)
    return jax.tree_util.tree_map(cast, state), unchecked_dynamics(
        jax.tree_util.tree_map(cast, dynamics.inertia), torque, rotor
    )


def check_step(dt):
    """A concrete step as a numpy scalar, or ``ValueError`` unless it is one finite positive number."""
    dt = check_scalar("dt", np.asarray(dt))
    if not dt > 0:
        raise ValueError(f"dt must be positive, got dt={dt}")
    return dt


def check_time(name, value):
    """``ValueError`` unless a concrete ``value`` is one finite number (traced ones pass)."""
    values = concrete(value)
    if values is not None:
        check_scalar(name, values[0])


def check_scalar(name, value):
    if value.shape != ():
        raise ValueError(f"{name} must be a scalar, got shape {value.shape}")
    check_finite(name, value)
    return value


def positive_int(name, value):
    try:
        value = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an integer, got {value!r}") from None
    if value < 1:
        raise ValueError(f"{name} must be at least 1, got {name}={value}")
    return value
