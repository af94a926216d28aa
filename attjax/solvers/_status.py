"""What became of each body of a propagation, as data, and the checks that report it.

``propagate`` computes a ``Status`` for every run, traced or not: per body, the first saved
sample whose state is not finite and the first one flagged at the ZXZ singularity. Eager calls
warn about non-finite results (``NonFiniteWarning``) or, with ``check="raise"``, raise; under
``jit``, ``vmap`` or ``grad`` the checks cannot see values, so the ``Solution`` carries the
``Status`` as data (as diffrax's ``Solution.result``), and ``check="raise"`` raises from inside
the compiled code through a host callback (``jax.debug.callback``; jax reports it as a
``JaxRuntimeError`` that carries the message). Before the run, ``check_step_size`` warns when
``dt |omega|`` is beyond what RK4 follows accurately (``StepSizeWarning``).
"""

import warnings
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from ..base._checks import concrete, first_bad, where_text
from ..base._compile import jit
from ..base._pytree import pytree_dataclass
from ..typing import SampleIndex

RK4_MAX_STEP_ANGLE = 1.0
"""The largest ``dt |omega|`` (rad per step) ``propagate`` takes without a ``StepSizeWarning``:
RK4's phase error ``(dt |omega|)^5 / 3840`` is 2.6e-4 rad per step there."""
RK4_STABILITY_ANGLE = 4 * np.sqrt(2)  # rad per step: the kinematics' eigenvalues i |omega| / 2 leave it
CHECKS = ("warn", "raise", None)


class NonFiniteWarning(RuntimeWarning):
    """An eager propagation returned states that are not finite (an unstable step, or bad inputs).

    The message names the number of bodies, the first one, and its first sample and time; the
    states still come back, and ``Solution.status`` says the same as data.

    >>> import warnings, jax.numpy as jnp, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.3, 0.02, 0.1]), jnp.array([0.0, 0, 0, 1]))
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = aj.propagate(s0, aj.Inertia(1.0, 2.0, 2.5), dt=20.0, n_steps=50)
    >>> sorted({w.category.__name__ for w in caught})
    ['NonFiniteWarning', 'StepSizeWarning']
    """


class StepSizeWarning(RuntimeWarning):
    """The step is longer than RK4 follows accurately at the body's rates: ``dt |omega|`` above
    ``RK4_MAX_STEP_ANGLE`` (1 rad), warned before the run. ``check="raise"`` raises instead.

    >>> import warnings, jax.numpy as jnp, attjax as aj
    >>> s0 = aj.QuaternionState(jnp.array([0.0, 0.0, 0.2]), jnp.array([0.0, 0, 0, 1]))
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     _ = aj.propagate(s0, aj.Inertia(1.0, 2.0, 2.5), dt=10.0, n_steps=3)
    >>> [w.category.__name__ for w in caught]
    ['StepSizeWarning']
    """


@pytree_dataclass
class Status:
    """What became of each body of a propagation: a pytree, ``Solution.status`` of ``propagate``,
    under ``jit`` and ``vmap`` too.

    Attributes:
        first_non_finite: ``(*batch,)``, the first saved sample whose state is not finite, or -1.
        first_singular: ``(*batch,)``, the first sample flagged at the ZXZ singularity (an
            ``EulerState``'s; its states are NaN from there on), or -1.

    Its property ``ok`` is where both are -1.

    >>> import jax, jax.numpy as jnp
    >>> from attjax import Inertia, QuaternionState, propagate
    >>> s0 = QuaternionState(jnp.array([[0.3, 0.02, 0.1], [0.01, 0.0, 0.02]]), jnp.array([0, 0, 0, 1.0]))
    >>> run = jax.jit(lambda s: propagate(s, Inertia(1.0, 2.0, 2.5), dt=20.0, n_steps=50))
    >>> status = run(s0).status  # the first body turns 6.3 rad per step: RK4 is unstable there
    >>> status.first_non_finite.tolist(), status.ok.tolist()
    ([4, -1], [False, True])
    """

    first_non_finite: SampleIndex
    first_singular: SampleIndex
    event_ndim: ClassVar = {"first_non_finite": 0, "first_singular": 0}

    @property
    def ok(self):
        """Where the body's whole run is finite and regular, ``(*batch,)``."""
        return (self.first_non_finite < 0) & (self.first_singular < 0)


def _first(flags):
    """The index of the first ``True`` along the last axis, ``-1`` where there is none."""
    return jnp.where(flags.any(axis=-1), jnp.argmax(flags, axis=-1), -1)


@jit(static_argnums=2)
def trajectory_status(states, flags, n_batch):
    """The ``Status`` of saved ``states`` (fields ``(*batch, n_saved, ...)``, ``n_batch`` batch
    axes) and the representation's singularity ``flags`` ``(*batch, n_saved)`` (or ``None``)."""
    bad = None
    for x in jax.tree_util.tree_leaves(states):
        x = ~jnp.isfinite(x)
        x = x.any(axis=tuple(range(n_batch + 1, x.ndim))) if x.ndim > n_batch + 1 else x
        bad = x if bad is None else bad | x
    first_non_finite = _first(bad)
    singular = jnp.full_like(first_non_finite, -1) if flags is None else _first(flags)
    return Status(first_non_finite, singular)


def report(status, t, check, explained):
    """Warn (``check="warn"``) or raise (``"raise"``) about a concrete ``status`` at the saved
    times ``t``; a traced one raises from inside the compiled code with ``"raise"`` and is
    left to the caller otherwise. ``explained``: whether the singular bodies were already
    warned about (their NaN states are then not reported again as non-finite)."""
    if check is None:
        return
    values = concrete(status.first_non_finite, status.first_singular)
    if values is None:
        if check == "raise":
            jax.debug.callback(_raise, status.first_non_finite, status.first_singular, t)
        return
    first_non_finite, first_singular = values
    (t,) = concrete(t)
    if check == "raise":
        _raise(first_non_finite, first_singular, t)
        return
    if explained:
        first_non_finite = np.where(first_singular >= 0, -1, first_non_finite)
    if (first_non_finite >= 0).any():
        warnings.warn(_non_finite_message(first_non_finite, t), NonFiniteWarning, stacklevel=3)


def _raise(first_non_finite, first_singular, t):
    first_non_finite, first_singular, t = (np.asarray(x) for x in (first_non_finite, first_singular, t))
    if (first_singular >= 0).any():
        i = first_bad(first_singular >= 0)
        raise ValueError(
            f"{int((first_singular >= 0).sum())} of {first_singular.size} bodies passed the ZXZ "
            f"singularity (first body{where_text(i)}, at t = {t[first_singular[i]]}); propagate a "
            "QuaternionState instead"
        )
    if (first_non_finite >= 0).any():
        raise ValueError(_non_finite_message(first_non_finite, t))


def _non_finite_message(first_non_finite, t):
    i = first_bad(first_non_finite >= 0)
    k = int(first_non_finite[i])
    return (
        f"{int((first_non_finite >= 0).sum())} of {first_non_finite.size} bodies have states that "
        f"are not finite (first body{where_text(i)}, from sample {k}, t = {t[k]}): a step too long "
        "for the body's rates, or torques or inputs that are not finite"
    )


def fastest_rate(state, inertia):
    """A concrete bound on the body rates ``|omega|`` ``(*batch,)`` of ``state`` (Andoyer
    variables: ``G`` over the smallest principal moment), or ``None`` when traced."""
    omega = getattr(state, "omega", None)
    if omega is not None:
        values = concrete(omega)
        return None if values is None else np.linalg.norm(values[0], axis=-1)
    values = concrete(state.G, inertia.principal_moments)
    return None if values is None else np.abs(values[0]) / values[1].min(axis=-1)


def check_step_size(state, inertia, dt, limit=RK4_MAX_STEP_ANGLE, solver="RK4"):
    """Warn (``StepSizeWarning``) where ``dt |omega|`` of a concrete ``state`` is above the
    ``solver``'s ``limit`` (rad per step), naming the first such body (nothing to check when
    traced)."""
    rate = fastest_rate(state, inertia)
    if rate is None:
        return
    angle = np.abs(dt) * rate
    too_long = angle > limit
    if not too_long.any():
        return
    i = first_bad(too_long)
    if solver == "RK4":
        state = "unstable" if angle[i] > RK4_STABILITY_ANGLE else "inaccurate"
        why = (
            f"RK4 is {state} there (it follows about {limit:g} rad per step, with a phase error of about "
            f"(dt |omega|)^5 / 3840 rad per step, and is unstable above {RK4_STABILITY_ANGLE:.2f})"
        )
    else:
        why = f"{solver} follows about {limit:g} rad per step"
    warnings.warn(
        f"dt * |omega| = {angle[i]:.3g} rad per step (first body{where_text(i)}, |omega| = "
        f"{rate[i]:.3g} rad/s, dt = {dt}): {why}: take dt below "
        f"{limit / angle[i] * abs(dt):.3g} s, or the Splitting solver, exact in the free motion",
        StepSizeWarning,
        stacklevel=3,
    )
