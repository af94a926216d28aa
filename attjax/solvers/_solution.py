"""What ``propagate`` keeps (``SaveAt``) and what it returns (``Solution``)."""

import dataclasses
import warnings

from ..base._checks import check_times, positive_int
from ..base._pytree import pytree_dataclass
from ._status import Status


@dataclasses.dataclass(frozen=True, eq=False)
class SaveAt:
    """The states a ``propagate`` keeps: give exactly one of

    - ``every=k``: every ``k``-th step's state, the start included (``n_steps // k + 1``
      states; steps after the last one are not taken). ``SaveAt(every=1)`` is the default;
    - ``times=ts``: the states at these increasing times, at any spacing and with gaps
      (``ts[0]`` is the start, so ``propagate`` then takes neither ``n_steps`` nor ``t0``).
      Each interval is taken in equal steps of at most ``dt``;
    - ``final=True``: the state after the last step only.

    Arguments:
        every: a positive integer, the steps between two saved states.
        times: a 1-D array of at least two finite, strictly increasing times (s).
        final: whether to keep the final state only.

    Raises:
        ValueError: for none or several of them, a non-positive ``every`` or bad ``times``.

    >>> import attjax as aj
    >>> aj.SaveAt(every=10)
    SaveAt(every=10)
    >>> aj.SaveAt(times=[0.0, 17.0, 30.0]).times.tolist()
    [0.0, 17.0, 30.0]
    """

    every: int | None = None
    times: object = None
    final: bool = False

    def __post_init__(self):
        given = [name for name in ("every", "times", "final") if getattr(self, name) is not None]
        given = [name for name in given if name != "final" or self.final is not False]
        if len(given) != 1:
            raise ValueError(
                "SaveAt takes exactly one of every=k, times=ts or final=True, got "
                + (", ".join(given) if given else "none")
            )
        if self.every is not None:
            object.__setattr__(self, "every", positive_int("SaveAt.every", self.every))
        if self.times is not None:
            object.__setattr__(self, "times", check_times(self.times))
        if self.final is not False and self.final is not True:
            raise ValueError(f"SaveAt.final must be True or False, got {self.final!r}")

    def __repr__(self):
        if self.every is not None:
            return f"SaveAt(every={self.every})"
        if self.times is not None:
            return f"SaveAt(times=<{len(self.times)} times>)"
        return "SaveAt(final=True)"


@pytree_dataclass
class Solution:
    """The result of ``propagate``, a pytree (returned from ``jit`` and ``vmap`` too).

    Attributes:
        ts: the saved times ``(n_saved,)``; ``None`` when an observer of one's own chose what
            to keep.
        ys: the saved states, of ``state0``'s type with fields ``(*batch, n_saved, ...)``, or
            the result of one's own observer (``saveat=observer``).
        status: a ``Status`` per body: the first saved state that is not finite, the first
            flagged at the ZXZ singularity (``-1`` for none), ``ok``. With one's own observer
            it describes the final state (index 0).
        n_steps: the steps taken (an integer).

    >>> import jax.numpy as jnp, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.0246, 0.01, 0.0]), jnp.array([0.0, 0.0, 0.0, 1.0]))
    >>> sol = aj.propagate(s0, aj.Inertia(0.39499, 0.39499, 0.10307), dt=1.0, n_steps=100)
    >>> sol.ts.shape, sol.ys.q.shape, bool(sol.status.ok), sol.n_steps
    ((101,), (101, 4), True, 100)
    """

    ts: object
    ys: object
    status: Status
    n_steps: object

    def __iter__(self):
        """``t, states = propagate(...)``, as before the ``Solution``: deprecated."""
        warnings.warn(
            "unpacking propagate's result as (t, states) is deprecated: it returns a Solution; read "
            "solution.ts and solution.ys (and solution.status)",
            DeprecationWarning,
            stacklevel=2,
        )
        return iter((self.ts, self.ys))
