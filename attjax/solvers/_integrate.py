"""The one integration loop (a pluggable solver step, pluggable observers) and ``propagate``.

``integrate`` advances component rows (see ``_state``) by ``observer.every`` solver steps
between two samples (unrolled, see ``_compile``) inside one ``lax.scan`` over the samples,
and hands each sample to the observer: ``propagate`` keeps every k-th state
(``SaveEvery``), ``sweep`` accumulates its summaries (``SweepSummaries``), ``fit``
calls ``propagate``. Between steps the state is carried as ``_compile.carry_layout`` packs
it. Right-hand sides are ``field(t, y, args)``; the loop-invariant terms
(inertia coefficients, the laid-out torques) are prepared once, before the loop.
"""

import dataclasses
import functools
import math
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from ..base._checks import broadcast_batch, check_finite, concrete, positive_int
from ..base._compile import LoopCompiler, at_top_level, bucket, carry_layout, is_traced
from ..dynamics._state import from_rows, representation_of, to_rows
from ..dynamics._vector_field import as_dynamics, unchecked_dynamics, unroll_cap
from ..typing import Scalar, Times
from ._observers import AbstractObserver, SaveEvery
from ._solution import SaveAt, Solution
from ._solvers import RK4, AbstractSolver
from ._status import CHECKS, check_step_size, report, trajectory_status
from ._terms import VectorField, terms_for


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
    extra forward pass."""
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
    n_steps: int | None = None,
    t0: Scalar | None = None,
    saveat=None,
    torque=None,
    rotor_momentum=None,
    solver=None,
    checkpoint=True,
    check="warn",
    save_every=None,
    times: Times | None = None,
    status=None,
):
    """Propagate the rotation of a rigid body (or gyrostat) with a fixed-step solver.

    Euler's equations are ``J omega' = tau - omega x (J omega + h) - h'``, with the kinematics
    of the representation that ``state0`` is. Batch shapes of ``state0``, ``inertia``, the
    torques' fields and ``rotor_momentum`` broadcast, so an ``Inertia`` whose ``Iy`` is an
    array sweeps ``Iy/Ix``. Differentiable with ``jax.grad`` and ``jax.jacfwd`` in every array
    input (``SaveAt.times`` excepted), and usable under ``jit`` and ``vmap``; concrete inputs
    are validated eagerly. The float dtype is that of the inputs (float64 needs
    ``jax_enable_x64``).

    Arguments:
        state0: the initial state: a ``QuaternionState``, ``EulerState`` or ``AndoyerState``
            (the representation that is integrated).
        inertia: an ``Inertia`` (principal moments) or an ``InertiaTensor``, or a ``Dynamics``
            (then without ``torque`` and ``rotor_momentum``).
        dt: the step (s), a positive scalar; with ``SaveAt(times=...)``, the largest step.
        n_steps: the number of steps (not with ``SaveAt(times=...)``).
        t0: the start time (default 0; not with ``SaveAt(times=...)``).
        saveat: which states to keep, a ``SaveAt`` (default ``SaveAt(every=1)``), or an
            ``AbstractObserver`` of one's own, whose result becomes ``Solution.ys``.
        torque: ``None``, a torque (``GravityGradient``, ``ConstantTorque``, an
            ``AbstractTorque`` or a function ``torque(t, state, args) -> (3,)``) or a list.
        rotor_momentum: ``None``, the wheels' momentum ``h`` in body axes ``(..., 3)``, or a
            function ``h(t)`` (its ``h'`` is taken by autodiff).
        solver: ``RK4()`` (the default), ``Splitting(scheme)`` (the exact free flow composed
            with torque kicks, for long horizons) or an ``AbstractSolver`` of one's own.
        checkpoint: reverse mode only: recompute the steps between stored checkpoints in the
            reverse pass, ``O(sqrt(n_steps))`` memory for about one extra forward pass;
            ``False`` stores every step's intermediates (faster while they fit in memory).
        check: ``"warn"`` (the default) warns when an eager call's states are not finite
            (``NonFiniteWarning``), ``"raise"`` raises instead, also from inside ``jit`` (a
            ``JaxRuntimeError`` carrying the message), ``None`` does neither.
        save_every, times, status: deprecated (``saveat=SaveAt(every=k)``,
            ``SaveAt(times=ts)`` and ``Solution.status``): they return the former tuple
            ``(t, states)`` or ``(t, states, status)``, with a ``DeprecationWarning``.

    Returns:
        A ``Solution``: ``ts`` ``(n_saved,)``, ``ys`` a state of ``state0``'s type with fields
        ``(*batch, n_saved, ...)``, ``status`` (per body, under ``jit`` and ``vmap`` too) and
        ``n_steps``.

    Raises:
        ValueError: for a bad step, count or start, bad times, a state or inertia that is not
            physical or finite (naming the value), or ``check="raise"`` and a non-finite run.
        TypeError: for a state, solver or torque of the wrong kind.

    Warns:
        StepSizeWarning: when a concrete ``dt |omega|`` is above the solver's
            ``max_step_angle`` (``RK4_MAX_STEP_ANGLE`` for RK4).

    >>> import jax.numpy as jnp
    >>> from attjax import Inertia, QuaternionState, SaveAt, propagate
    >>> s0 = QuaternionState(jnp.array([0.0246, 0.01, 0.0]), jnp.array([0.0, 0.0, 0.0, 1.0]))
    >>> inertia = Inertia(0.39499, 0.39499, 0.10307)
    >>> sol = propagate(s0, inertia, dt=1.0, n_steps=100, saveat=SaveAt(every=10))
    >>> sol.ts.shape, sol.ys.q.shape
    ((11,), (11, 4))
    >>> sol = propagate(s0, inertia, dt=1.0, saveat=SaveAt(times=[0.0, 17.0, 60.0]))
    >>> sol.ys.omega.shape
    (3, 3)
    """
    legacy = {"save_every": save_every, "times": times, "status": status}
    legacy = {name: value for name, value in legacy.items() if value is not None}
    if legacy:
        if saveat is not None:
            raise ValueError(f"give saveat=SaveAt(...), not also the deprecated {', '.join(legacy)}")
        warnings.warn(
            f"propagate's {', '.join(legacy)} are deprecated: give saveat=SaveAt(every=k) or "
            "SaveAt(times=ts); propagate then returns a Solution, with the status in Solution.status",
            DeprecationWarning,
            stacklevel=2,
        )
        if times is not None:
            given = [
                name
                for name, value in (("n_steps", n_steps), ("save_every", save_every))
                if value is not None
            ]
            if given or t0 is not None:
                given += ["t0"] if t0 is not None else []
                raise ValueError(f"give times or {', '.join(given)}, not both (times[0] is the start)")
        saveat = (
            SaveAt(times=times)
            if times is not None
            else SaveAt(every=1 if save_every is None else save_every)
        )
    solution = _propagate_to(
        state0, inertia, dt, n_steps, t0, saveat, torque, rotor_momentum, solver, checkpoint, check
    )
    if not legacy:
        return solution
    return (solution.ts, solution.ys, solution.status) if status else (solution.ts, solution.ys)


@dataclasses.dataclass(frozen=True)
class WithFinal(AbstractObserver):
    """An observer's result, and the final state and flag: ``(result, y, flag)``."""

    observer: AbstractObserver

    @property
    def every(self):
        return self.observer.every

    @property
    def partial_block(self):
        return self.observer.partial_block

    @property
    def max_unroll(self):
        return self.observer.max_unroll

    @property
    def materialize(self):
        return self.observer.materialize

    def init(self, t0, y0, field):
        return self.observer.init(t0, y0, field)

    def update(self, carry, t, h, y, flag, field):
        return self.observer.update(carry, t, h, y, flag, field)

    def finish(self, carry, outputs, y0, y, flag, field):
        return self.observer.finish(carry, outputs, y0, y, flag, field), y, flag


def _propagate_to(
    state0, inertia, dt, n_steps, t0, saveat, torque, rotor_momentum, solver, checkpoint, check
):
    """``propagate`` with its options checked: a ``Solution``."""
    rep = representation_of(state0)
    if check not in CHECKS:
        raise ValueError(f"check must be one of {CHECKS}, got {check!r}")
    saveat = SaveAt(every=1) if saveat is None else saveat
    if not isinstance(saveat, SaveAt | AbstractObserver):
        raise TypeError(f"saveat must be an attjax.SaveAt or an attjax.AbstractObserver, got {saveat!r}")
    times = saveat.times if isinstance(saveat, SaveAt) else None
    if times is None:
        if n_steps is None:
            raise ValueError("propagate needs n_steps (and t0, default 0), or saveat=SaveAt(times=...)")
        n_steps = positive_int("n_steps", n_steps)
        every = saveat.every if isinstance(saveat, AbstractObserver) else saveat.every or n_steps
        if every > n_steps:
            raise ValueError(
                f"the steps between saved states must not exceed n_steps, got {every} > {n_steps=}"
            )
        t0 = 0.0 if t0 is None else t0
        check_time("t0", t0)
    else:
        given = [name for name, value in (("n_steps", n_steps), ("t0", t0)) if value is not None]
        if given:
            raise ValueError(
                f"give SaveAt(times=...) or {', '.join(given)}, not both (times[0] is the start)"
            )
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
    if isinstance(saveat, AbstractObserver):
        dt, t0 = jnp.asarray(dt, dtype), jnp.asarray(t0, dtype)
        ys, final, flag = run(
            state0, dynamics, t0, dt, observer=WithFinal(saveat), n_steps=n_steps, batch=batch,
            solver=solver, checkpoint=bool(checkpoint),
        )  # fmt: skip
        final = from_rows(jax.tree_util.tree_map(lambda x: x[None], final), batch, time_axis=True)
        flag = None if flag is None else flag.reshape(*batch, 1)
        outcome = trajectory_status(final, flag, len(batch))
        report(outcome, jnp.asarray(t0 + n_steps * dt)[None], check, explained=False)
        taken = n_steps if saveat.partial_block else n_steps // saveat.every * saveat.every
        return Solution(None, ys, outcome, taken)
    if times is None:
        dt, t0 = jnp.asarray(dt, dtype), jnp.asarray(t0, dtype)
        n_blocks = n_steps // every
        n_saved, live, keep = n_blocks + 1, None, None
        if _padded_blocks(state0, dynamics, n_blocks, every, batch) > n_blocks:
            # the blocks after the last sample take steps of zero length; their samples are cut off
            live, n_steps = np.asarray(n_blocks, dtype), bucket(n_blocks) * every
            keep = np.arange(n_saved)
        ys, flags = _propagate(
            state0, dynamics, t0, dt, None, n_steps=n_steps, every=every, batch=batch, solver=solver,
            checkpoint=bool(checkpoint), live=live,
        )  # fmt: skip
        if keep is None:
            t = t0 + jnp.arange(n_saved, dtype=dtype) * (every * dt)
        else:  # the same arithmetic in numpy, which compiles nothing for a new count
            t = jnp.asarray(np.asarray(t0) + np.arange(n_saved, dtype=dtype) * (every * np.asarray(dt)))
        taken = n_blocks * every
        if saveat.final:  # the start is not kept
            keep = np.arange(1, n_saved)
            t = t[1:] if is_traced(t) else jnp.asarray(np.asarray(t)[1:])
    else:
        if dt_value is None:
            raise ValueError(
                "with SaveAt(times=...), dt (the largest step) must be concrete: it lays out the steps"
            )
        every, starts, ends, index = time_blocks(times, float(dt_value))
        taken = every * len(starts)
        extra = _padded_blocks(state0, dynamics, len(starts), every, batch) - len(starts)
        starts, ends = (np.append(x, np.full(extra, times[-1])) for x in (starts, ends))  # empty blocks
        grid = (jnp.asarray(starts, dtype), jnp.asarray(ends, dtype))
        keep = None if extra == 0 else np.asarray(index)
        ys, flags = on_grid(
            state0, dynamics, grid, every, index if keep is None else False, batch, solver, bool(checkpoint)
        )
        t = jnp.asarray(times, dtype)
    states = from_rows(ys, batch, time_axis=True)
    if flags is not None:
        flags = jnp.moveaxis(flags, 0, 1).reshape(*batch, -1)
    if keep is not None:  # a padded run's samples, taken in numpy: no program compiles per count
        axis = len(batch)
        if is_traced((states, flags)):
            take = lambda x: jnp.take(x, keep, axis=axis)  # noqa: E731
        else:
            take = lambda x: jnp.asarray(np.take(np.asarray(x), keep, axis=axis))  # noqa: E731
        states, flags = jax.tree_util.tree_map(take, (states, flags))
    outcome = trajectory_status(states, flags, len(batch))
    warned = flags is not None and check == "warn" and concrete(flags) is not None
    if warned:
        rep.warn(flags, t)
    report(outcome, t, check, explained=warned)
    return Solution(t, states, outcome, taken)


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
