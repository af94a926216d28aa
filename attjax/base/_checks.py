"""Eager input validation on concrete values (never on tracers).

Every check raises ``ValueError`` naming the field, the offending value and, for
batched inputs, the index of the first offending element.
"""

import operator

import numpy as np
from jax.core import Tracer


def concrete(*values):
    """Return the values as numpy arrays, or ``None`` if any is abstract (a tracer)."""
    out = []
    for v in values:
        if isinstance(v, Tracer) or v is None:
            return None
        try:
            out.append(np.asarray(v))
        except Exception:  # objects that are not array-like (pytree placeholders)
            return None
        if out[-1].dtype == object:
            return None
    return out


def first_bad(mask):
    """Index (tuple) of the first True in ``mask``, for error messages."""
    idx = np.argwhere(np.atleast_1d(mask))[0]
    return tuple(int(i) for i in idx) if np.ndim(mask) else ()


def where_text(index):
    return f" at index {index}" if index else ""


def check_finite(name, value):
    value = np.asarray(value)
    if not (np.issubdtype(value.dtype, np.number) or value.dtype == bool):
        raise ValueError(f"{name} must be numeric, got dtype {value.dtype}")
    if np.iscomplexobj(value):
        bad = value.imag != 0
        i = first_bad(bad) if bad.any() else (() if value.ndim == 0 else (0,) * value.ndim)
        raise ValueError(f"{name} must be real, got {value[i]}{where_text(i)}")
    bad = ~np.isfinite(value)
    if bad.any():
        i = first_bad(bad)
        raise ValueError(f"{name} must be finite, got {value[i]}{where_text(i)}")


def check_last_axis(name, value, size):
    shape = np.shape(value)
    if len(shape) == 0 or shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}), got shape {shape}")


def broadcast_batch(named_shapes):
    """Broadcast batch shapes, raising a ValueError that lists them all on failure."""
    try:
        return np.broadcast_shapes(*named_shapes.values())
    except ValueError:
        listing = ", ".join(f"{k}: {v}" for k, v in named_shapes.items())
        raise ValueError(f"batch shapes do not broadcast ({listing})") from None


def check_increasing(label, name, t):
    """``ValueError`` naming the first sample of the 1-D ``t`` that does not exceed the previous."""
    bad = ~(np.diff(t) > 0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0]) + 1
        previous = f"{name}[{i - 1}] = {t[i - 1]}"
        raise ValueError(f"{label} must increase, but {name}[{i}] = {t[i]} follows {previous}")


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


def positive_int(name, value):
    """``value`` as an ``int``, or ``ValueError`` naming it unless it is an integer of at least 1."""
    try:
        value = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an integer, got {value!r}") from None
    if value < 1:
        raise ValueError(f"{name} must be at least 1, got {name}={value}")
    return value
