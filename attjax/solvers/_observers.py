"""What a run keeps: observers of the one integration loop.

An observer (``AbstractObserver``) is a frozen (hashable) dataclass, part of the compiled
program's static configuration. The loop samples the state every ``every`` steps and folds
each sample into the observer's carry; ``finish`` turns the carry and the stacked per-sample
outputs into the run's result.

- ``SaveEvery(k)``: every ``k``-th state, ``t0`` included (``propagate``).
- ``SweepSummaries(k)`` (``attjax.sweeps``): per-body summaries accumulated on the fly.
"""

import abc
import dataclasses
from typing import ClassVar

import jax
import jax.numpy as jnp


class AbstractObserver(abc.ABC):
    """What a run keeps: the state sampled every ``every`` steps, folded into a carry.

    A subclass is a frozen dataclass (hashable: it is static configuration of the compiled
    loop) with an ``every: int`` field and three methods, all traced inside the loop. Their
    states ``y`` are component rows: the state's type (``QuaternionState``, ...) with each
    field a tuple of ``(n,)`` arrays, one per component, for the ``n`` bodies of the run.
    ``field`` is the run's ``VectorField``: ``field(t, y)`` is ``dy/dt`` in the same layout,
    and ``field.dynamics`` the bodies' ``Dynamics`` laid out on the rows.

    - ``init(t0, y0, field) -> carry``: the carry before the first sample.
    - ``update(carry, t, h, y, flag, field) -> (carry, out)``: fold the sample ``y`` at ``t``
      (``h`` after the previous one) in. ``flag`` is ``None``, or per body whether a step since
      the last sample was singular (ZXZ angles). The ``out`` of every sample are stacked along
      a leading axis (``None`` keeps nothing).
    - ``finish(carry, outputs, y0, y, flag, field) -> result``: the run's result, from the
      last carry, the stacked outputs, the initial and final states and the final flag.

    Class attributes a subclass may set: ``partial_block`` (take the steps after the last
    full block too, and sample at the end; default ``False``: they are not taken),
    ``max_unroll`` (the most steps the compiled loop unrolls between two samples) and
    ``materialize`` (store each sampled state before ``update`` reads it: worth it when many
    outputs derive from the state, each of which XLA would otherwise recompute it for).

    >>> import dataclasses, jax.numpy as jnp, attjax as aj
    >>> @dataclasses.dataclass(frozen=True)
    ... class LargestRate(aj.AbstractObserver):
    ...     every: int = 1
    ...     def init(self, t0, y0, field):
    ...         return jnp.zeros_like(y0.omega[0])
    ...     def update(self, carry, t, h, y, flag, field):
    ...         return jnp.maximum(carry, jnp.sqrt(sum(w * w for w in y.omega))), None
    ...     def finish(self, carry, outputs, y0, y, flag, field):
    ...         return carry
    >>> s0 = aj.QuaternionState(jnp.array([0.1, 0.0, 0.2]), jnp.array([0.0, 0, 0, 1]))
    >>> sol = aj.propagate(s0, aj.Inertia(1.0, 2.0, 2.5), dt=0.1, n_steps=50, saveat=LargestRate())
    >>> sol.ys.shape, bool(sol.ys[0] >= 0.2), sol.ts is None
    ((1,), True, True)
    """

    every: int
    partial_block: ClassVar[bool] = False
    max_unroll: ClassVar[int] = 10
    materialize: ClassVar[bool] = False

    @abc.abstractmethod
    def init(self, t0, y0, field):
        """The carry before the first sample."""

    @abc.abstractmethod
    def update(self, carry, t, h, y, flag, field):
        """``(carry, out)`` after the sample ``y`` at ``t``."""

    @abc.abstractmethod
    def finish(self, carry, outputs, y0, y, flag, field):
        """The run's result."""


@dataclasses.dataclass(frozen=True)
class SaveEvery(AbstractObserver):
    """Keep every ``every``-th state; steps after the last saved sample are not taken.

    ``finish`` gives ``(ys, flags)``: component rows ``(n_saved, n)`` (NaN from the first
    flagged sample of a body on) and the flags ``(n_saved, n)`` (or ``None``)."""

    every: int
    max_unroll: ClassVar[int] = 5  # 5 runs as fast as 10, at half the compile time

    def init(self, t0, y0, field):
        return ()

    def update(self, carry, t, h, y, flag, field):
        return carry, (y, flag)

    def finish(self, carry, outputs, y0, y, flag, field):
        ys, flags = outputs
        ys = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), y0, ys)
        if flags is not None:
            flags = jnp.concatenate([jnp.zeros_like(flags[:1]), flags])
            ys = jax.tree_util.tree_map(lambda x: jnp.where(flags, jnp.nan, x), ys)
        return ys, flags
